"""A protocol-faithful PX4 / ArduPilot vehicle simulator speaking real MAVLink 2 over UDP.

`MavlinkSimulator` (server.py) owns the socket and a real-time thread; `SimAutopilot`
(autopilot.py, flavour behaviour in ardupilot.py / px4.py) is the pure, time-injected autopilot
flying the spine's QuadcopterModel; `SimOptions` (options.py) holds the flavour's timings.
See docs/mavlink.md for what is modelled and how it compares with the real SITL logs.
"""

from app.sims.mavlink.options import SimOptions, default_options
from app.sims.mavlink.server import MavlinkSimulator

__all__ = ["MavlinkSimulator", "SimOptions", "default_options"]
