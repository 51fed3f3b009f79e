"""HandPilot modelbuild."""
