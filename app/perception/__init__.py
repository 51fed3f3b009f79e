"""HandPilot perception."""
