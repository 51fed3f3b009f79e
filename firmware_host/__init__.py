"""Host side of the HandPilot IMU data-glove protocol."""
