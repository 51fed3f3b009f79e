"""HandPilot gestures."""
