from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class SimVehicleConfig:
    max_speed_m_s: float = setting(2.0, unit="m/s", min=0.1, max=20.0, doc="horizontal speed limit")


@dataclass(frozen=True)
class TelloConfig:
    host: str = setting("192.168.10.1", doc="Tello IP address (dotted)")
    command_port: int = setting(8889, min=1, max=65535, doc="Tello command UDP port")


@dataclass(frozen=True)
class MavlinkConfig:
    connection: str = setting("udpout:127.0.0.1:14550", doc="pymavlink connection string (udp/tcp/serial)")
    flavour: str = setting("ardupilot", choices=("ardupilot", "px4"), doc="autopilot flavour")


@dataclass(frozen=True)
class VehicleConfig:
    kind: str = setting("sim", choices=("sim", "tello", "mavlink"), doc="which vehicle link")
    max_speed_m_s: float = setting(1.0, unit="m/s", min=0.05, max=10.0,
                                   doc="horizontal speed at full stick and speed level 5")
    max_climb_m_s: float = setting(0.5, unit="m/s", min=0.05, max=5.0, doc="vertical speed at full stick, level 5")
    max_yaw_rate_deg_s: float = setting(60.0, unit="deg/s", min=1.0, max=360.0, doc="yaw rate at full stick, level 5")
    takeoff_height_m: float = setting(1.2, unit="m", min=0.3, max=10.0, doc="take-off height")
    sim: SimVehicleConfig = setting(default_factory=SimVehicleConfig)
    tello: TelloConfig = setting(default_factory=TelloConfig)
    mavlink: MavlinkConfig = setting(default_factory=MavlinkConfig)
