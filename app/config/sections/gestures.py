from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class GesturesConfig:
    min_confidence: float = setting(0.7, min=0.0, max=1.0, doc="reject (NONE) below this top probability")
    min_margin: float = setting(0.2, min=0.0, max=1.0, doc="reject when top-1 minus top-2 probability is smaller")
    hold_s: float = setting(0.3, unit="s", min=0.0, max=5.0, doc="a gesture must be held this long to fire")
