"""Which of several hands is the operator.

Rules (config `perception.operator_selection`):
- "closest": smallest palm depth (mean z of the palm landmarks in metres); hands without
  metric landmarks count as farthest; with no metric hand at all it falls back to "largest";
- "largest": largest apparent palm size (pixels when image landmarks exist, else metres / depth);
- "highest": palm centre highest in the image (smallest y; camera y points down).
Ties go to the earlier hand. Used by perception and by the hand-trace source.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from app.messages import Hand

_PALM = [0, 5, 9, 13, 17]
RULES = ("closest", "largest", "highest")


def _palm_depth_m(hand: Hand) -> float | None:
    if hand.landmarks_m is None:
        return None
    z = float(np.mean(np.asarray(hand.landmarks_m)[_PALM, 2]))
    return z if math.isfinite(z) and z > 0 else None


def _apparent_size(hand: Hand) -> float | None:
    if hand.landmarks_px is not None:
        pts = np.asarray(hand.landmarks_px)[_PALM, :2]
    elif hand.landmarks_m is not None:
        m = np.asarray(hand.landmarks_m)[_PALM]
        z = m[:, 2]
        if not np.all(np.isfinite(z)) or np.any(z <= 0):
            return None
        pts = m[:, :2] / z[:, None]
    else:
        return None
    size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    return size if math.isfinite(size) else None


def _palm_y(hand: Hand) -> float | None:
    if hand.landmarks_px is not None:
        y = float(np.mean(np.asarray(hand.landmarks_px)[_PALM, 1]))
    elif hand.landmarks_m is not None:
        m = np.asarray(hand.landmarks_m)[_PALM]
        y = float(np.mean(m[:, 1] / m[:, 2])) if np.all(m[:, 2] > 0) else float("nan")
    else:
        return None
    return y if math.isfinite(y) else None


def select_operator(hands: Sequence[Hand], rule: str) -> int | None:
    if rule not in RULES:
        raise ValueError(f"unknown operator selection rule {rule!r}; use one of {', '.join(RULES)}")
    if not hands:
        return None
    if rule == "closest":
        depths = [_palm_depth_m(h) for h in hands]
        if any(d is not None for d in depths):
            return min((d, i) for i, d in enumerate(depths) if d is not None)[1]
        rule = "largest"
    if rule == "largest":
        sizes = [_apparent_size(h) for h in hands]
        cands = [(-s, i) for i, s in enumerate(sizes) if s is not None]
        return min(cands)[1] if cands else 0
    ys = [_palm_y(h) for h in hands]
    cands = [(y, i) for i, y in enumerate(ys) if y is not None]
    return min(cands)[1] if cands else 0
