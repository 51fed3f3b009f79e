from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class ControlConfig:
    dead_zone_deg: float = setting(15.0, unit="deg", min=0.0, max=45.0, doc="roll/pitch/yaw dead zone")
    saturation_deg: float = setting(30.0, unit="deg", min=1.0, max=90.0, doc="angle giving full command")
