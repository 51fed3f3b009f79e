"""HandPilot control."""
