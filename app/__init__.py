"""HandPilot: fly a drone with hand gestures."""

__version__ = "0.1.0"
