"""HandPilot glove."""
