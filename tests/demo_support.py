"""The bundled demo trace cut short, for replays against real-time simulators (tests only)."""

from __future__ import annotations

import json
from pathlib import Path


def demo_prefix(directory: Path, seconds: float) -> Path:
    """Write the demo's header and its frames up to `seconds` to DIR/demo_prefix.jsonl."""
    from app.wiring import DEMO_TRACE

    lines = DEMO_TRACE.read_text(encoding="utf-8").splitlines()
    header, frames = lines[0], []
    for line in lines[1:]:
        if json.loads(line)["t"] > seconds:
            break
        frames.append(line)
    assert frames, "the bundled demo has no frames"
    out = Path(directory) / "demo_prefix.jsonl"
    out.write_text("\n".join([header, *frames]) + "\n", encoding="utf-8")
    return out
