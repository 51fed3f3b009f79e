from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class RecordingConfig:
    directory: str = setting("recordings", doc="where `handpilot record` writes session logs")
    quota_mb: int = setting(2048, unit="MB", min=10, max=10_000_000, doc="oldest sessions are deleted past this")
