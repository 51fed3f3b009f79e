"""Keep session recordings under a disk quota: delete the oldest first, never the one being written."""

from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger(__name__)

RECORDING_GLOB = "session-*.mcap"


def rotate_recordings(directory: str | Path, quota_mb: float, keep: Path | None = None) -> list[Path]:
    """Delete the oldest `session-*.mcap` files until the folder is within `quota_mb`. Returns the deleted."""
    d = Path(directory)
    if not d.is_dir():
        return []
    files = sorted((p for p in d.glob(RECORDING_GLOB) if p.is_file()), key=lambda p: (p.stat().st_mtime, p.name))
    total = sum(p.stat().st_size for p in files)
    budget = quota_mb * 1e6
    deleted = []
    for p in files:
        if total <= budget:
            break
        if keep is not None and p.resolve() == keep.resolve():
            continue
        size = p.stat().st_size
        try:
            p.unlink()
        except OSError as exc:
            log.warning("cannot delete old recording %s: %s", p, exc)
            continue
        total -= size
        deleted.append(p)
        log.info("deleted old recording %s (%.1f MB) to stay under %.0f MB", p.name, size / 1e6, quota_mb)
    return deleted
