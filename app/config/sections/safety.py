from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class SafetyConfig:
    hover_after_s: float = setting(0.5, unit="s", min=0.05, max=5.0, doc="hand lost / input stale → hover")
    land_after_s: float = setting(10.0, unit="s", min=1.0, max=14.0,
                                  doc="still lost → land (must stay below the Tello's 15 s auto-land)")
