"""Hand traces: landmark-level recordings in JSON Lines, replayed without the image models.

One JSON object per line, one line per input frame:

    {"t": 12.345,                                  seconds (any origin, non-decreasing)
     "hands": [{"landmarks_m": [[x, y, z], ... 21 points],   camera frame (x right, y down,
                                                             z forward), metres, MediaPipe order
                "handedness": "Left" | "Right",              the person's own hand
                "score": 0.97}],                             detection confidence 0..1
     "intrinsics": {"width": 640, "height": 480, "fx": .., "fy": .., "ppx": .., "ppy": ..}}  optional

`"hands": []` means no hand in view. An optional `"label"` per line is the frame's ground-truth
gesture (synthetic traces, evaluation); replay ignores it. A hand whose `landmarks_m` is null or contains NaN keeps its
place but has no 3-D landmarks (depth invalid: the safety policy sees an invalid hand, not
garbage). An optional first line without "t" carries metadata, e.g.

    {"format": "handpilot-hand-trace", "version": 1, "synthetic": true, "description": "..."}

Anything else malformed (not JSON, wrong shape, t going backwards, unknown handedness) raises
SourceError naming the file and line: a recording is either read correctly or refused.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from app.errors import SourceError
from app.messages import NUM_LANDMARKS, DepthSource, Hand, HandsObservation, Intrinsics
from app.sources.timeline import TimelineSource

FORMAT_NAME = "handpilot-hand-trace"
FORMAT_VERSION = 1
_HANDEDNESS = ("Left", "Right")
# Landmark precision written to files: 10 micrometres is far below any sensor's noise.
_DECIMALS = 5


def read_trace_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata line of a trace ({} when the file has none)."""
    p = Path(path)
    try:
        with p.open("r", encoding="utf-8") as fh:
            for line in fh:
                line = line.strip()
                if not line:
                    continue
                obj = json.loads(line)
                return obj if isinstance(obj, dict) and "t" not in obj else {}
    except (OSError, json.JSONDecodeError) as exc:
        raise SourceError(f"{p}: cannot read hand trace: {exc}") from exc
    return {}


def _parse_hand(h: Any, where: str) -> Hand:
    if not isinstance(h, dict):
        raise SourceError(f"{where}: a hand must be an object, got {type(h).__name__}")
    handedness = h.get("handedness", "Right")
    if handedness not in _HANDEDNESS:
        raise SourceError(f"{where}: handedness must be 'Left' or 'Right', got {handedness!r}")
    score = h.get("score", 1.0)
    if isinstance(score, bool) or not isinstance(score, (int, float)) or not (0.0 <= score <= 1.0):
        raise SourceError(f"{where}: score must be a number in 0..1, got {score!r}")
    raw = h.get("landmarks_m")
    if raw is None:
        return Hand(landmarks_m=None, handedness=handedness, score=float(score),
                    depth_source=DepthSource.INVALID)
    try:
        lm = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SourceError(f"{where}: landmarks_m must be 21 [x, y, z] numbers: {exc}") from exc
    if lm.shape != (NUM_LANDMARKS, 3):
        raise SourceError(f"{where}: landmarks_m must have shape (21, 3), got {lm.shape}")
    if not np.all(np.isfinite(lm)):
        # Defined degraded mode: the hand is seen but its 3-D position is unusable.
        return Hand(landmarks_m=None, handedness=handedness, score=float(score),
                    depth_source=DepthSource.INVALID)
    lm.setflags(write=False)
    return Hand(landmarks_m=lm, handedness=handedness, score=float(score), depth_source=DepthSource.TRACE)


def parse_trace_line(obj: Any, where: str, frame_index: int) -> HandsObservation:
    if not isinstance(obj, dict):
        raise SourceError(f"{where}: each line must be a JSON object")
    t = obj.get("t")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise SourceError(f"{where}: 't' must be a finite number of seconds, got {t!r}")
    hands = obj.get("hands")
    if not isinstance(hands, list):
        raise SourceError(f"{where}: 'hands' must be a list (empty for no hand)")
    intr = None
    if obj.get("intrinsics") is not None:
        try:
            intr = Intrinsics.from_dict(obj["intrinsics"])
        except (KeyError, TypeError, ValueError) as exc:
            raise SourceError(f"{where}: bad intrinsics: {exc}") from exc
    parsed = tuple(_parse_hand(h, f"{where}: hand {i}") for i, h in enumerate(hands))
    return HandsObservation(t_s=float(t), frame_index=frame_index, hands=parsed, intrinsics=intr)


def iter_trace(path: str | Path) -> Iterator[HandsObservation]:
    """Observations in file order (operator_index not set: the selection rule does that)."""
    p = Path(path)
    try:
        fh = p.open("r", encoding="utf-8")
    except OSError as exc:
        raise SourceError(f"cannot open hand trace {p}: {exc.strerror or exc}") from exc
    with fh:
        index = 0
        last_t = -math.inf
        for lineno, line in enumerate(fh, start=1):
            line = line.strip()
            if not line:
                continue
            where = f"{p}:{lineno}"
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise SourceError(f"{where}: not valid JSON: {exc.msg}") from exc
            if isinstance(obj, dict) and "t" not in obj and index == 0 and "hands" not in obj:
                continue  # metadata line
            obs = parse_trace_line(obj, where, index)
            if obs.t_s < last_t:
                raise SourceError(f"{where}: time goes backwards ({obs.t_s} < {last_t})")
            last_t = obs.t_s
            index += 1
            yield obs


def hand_to_json(hand: Hand) -> dict[str, Any]:
    lm = None
    if hand.landmarks_m is not None:
        lm = [[round(float(v), _DECIMALS) for v in row] for row in np.asarray(hand.landmarks_m)]
    return {"landmarks_m": lm, "handedness": hand.handedness, "score": round(float(hand.score), 4)}


def observation_to_json(obs: HandsObservation) -> dict[str, Any]:
    out: dict[str, Any] = {"t": round(float(obs.t_s), 6), "hands": [hand_to_json(h) for h in obs.hands]}
    if obs.intrinsics is not None:
        out["intrinsics"] = obs.intrinsics.to_dict()
    return out


def write_trace(path: str | Path, observations: Iterable[HandsObservation],
                metadata: dict[str, Any] | None = None, labels: list[str] | None = None) -> int:
    """Write a trace; returns the number of frames. `metadata` becomes the first line; `labels`
    (optional, one per observation) are written as each line's ground-truth "label"."""
    p = Path(path)
    n = 0
    with p.open("w", encoding="utf-8") as fh:
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION}
        meta.update(metadata or {})
        fh.write(json.dumps(meta, separators=(",", ":")) + "\n")
        for i, obs in enumerate(observations):
            line = observation_to_json(obs)
            if labels is not None:
                line["label"] = labels[i]
            fh.write(json.dumps(line, separators=(",", ":")) + "\n")
            n += 1
    return n


def read_trace_labels(path: str | Path) -> list[str]:
    """The optional ground-truth "label" of every frame ("" where a line has none)."""
    out = []
    with Path(path).open("r", encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                break  # replay stops here too (SourceError), so the labels stay aligned
            if isinstance(obj, dict) and "t" in obj:
                out.append(str(obj.get("label", "")))
    return out


class TraceSource(TimelineSource):
    """LoopSource over a hand trace file: yields HandsObservation (kind "hands")."""

    kind = "hands"

    def __init__(self, path: str | Path, blocking: bool = True) -> None:
        from app.sources.timeline import ReplayTimeline

        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"hand trace not found: {self.path}")
        self.metadata = read_trace_metadata(self.path)
        self.description = f"hand trace {self.path.name}"
        self._timeline = ReplayTimeline(lambda: iter_trace(self.path), self.kind, self.description,
                                        blocking=blocking)
