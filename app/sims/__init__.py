"""HandPilot sims."""
