"""HandPilot sources."""
