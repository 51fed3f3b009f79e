"""Vehicle links behind one interface: simulated quadcopter, DJI Tello, MAVLink (PX4 / ArduPilot)."""
