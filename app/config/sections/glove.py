from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class GloveConfig:
    port: str = setting("/dev/handpilot-glove", doc="serial port of the glove (udev gives it this name)")
    baud: int = setting(460800, min=9600, max=4000000, doc="serial baud rate")
