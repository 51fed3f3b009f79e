"""HandPilot safety."""
