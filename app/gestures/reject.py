"""Reject rule: classifier probabilities (+ the hand's in-plane orientation) → a label or NONE.

A frame's label is the top class only if all hold, otherwise NONE:
0. the landmarks are a plausible hand: no finger bone longer in the image than `max_bone_ratio`
   × the palm size (projection only shortens bones; real data peaks at 0.8, see docs/gestures.md);
   wildly wrong points from a failing landmark model are refused;
1. the top class is in the configured vocabulary (NONE or a model label not listed → NONE);
2. top probability ≥ min_confidence;
3. top − second probability ≥ min_margin;
4. orientation gate: the hand is upright within max_tilt_deg (wrist → middle knuckle, in the image),
   or for thumb-referenced gestures (THUMBS_UP) the thumb (2 → 4) points up within max_tilt_deg;
   gestures listed as orientation-free skip it (none by default). The features are rotation
   invariant, so without the gate a sideways ONE (ASL G), a downward TWO, a thumbs-down or a
   sideways fist (ASL J) would count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.gestures.features import canonical_2d, in_plane_angle_deg

_BONES = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [5, 6], [6, 7], [7, 8], [9, 10], [10, 11], [11, 12],
                   [13, 14], [14, 15], [15, 16], [17, 18], [18, 19], [19, 20]])


def max_bone_ratio(landmarks: np.ndarray) -> float:
    """Longest finger/thumb bone in the image divided by the palm size (inf when degenerate)."""
    xy, scale = canonical_2d(landmarks)
    if not np.isfinite(scale) or scale <= 1e-9 * max(1.0, float(np.abs(np.asarray(landmarks)[:, :2]).max())):
        return float("inf")
    return float(np.linalg.norm(xy[_BONES[:, 0]] - xy[_BONES[:, 1]], axis=1).max())

NONE = "NONE"


@dataclass(frozen=True)
class RejectRule:
    vocabulary: tuple[str, ...]
    min_confidence: float = 0.7
    min_margin: float = 0.2
    max_tilt_deg: float = 60.0
    thumb_referenced: tuple[str, ...] = ("THUMBS_UP",)
    orientation_free: tuple[str, ...] = ()
    max_bone_ratio: float = 1.0

    @staticmethod
    def from_config(cfg) -> "RejectRule":
        return RejectRule(tuple(cfg.vocabulary), cfg.min_confidence, cfg.min_margin, cfg.max_tilt_deg,
                          tuple(cfg.thumb_referenced), tuple(cfg.orientation_free), cfg.max_bone_ratio)

    def orientation_ok(self, label: str, landmarks: np.ndarray) -> bool:
        if label in self.orientation_free:
            return True
        a, b = (2, 4) if label in self.thumb_referenced else (0, 9)
        angle = in_plane_angle_deg(landmarks, a, b)
        return bool(np.isfinite(angle)) and abs(angle) <= self.max_tilt_deg

    def decide(self, probs: np.ndarray, labels: tuple[str, ...], landmarks: np.ndarray) -> tuple[str, float, str, str]:
        """(label or NONE, top probability, top raw label, reason) — reason names the rule that rejected."""
        p = np.asarray(probs, dtype=np.float64)
        if p.ndim != 1 or len(p) != len(labels) or not np.isfinite(p).all():
            return NONE, 0.0, "", "bad_probabilities"
        lm = np.asarray(landmarks, dtype=np.float64)
        if not np.isfinite(lm[:, :2]).all() or max_bone_ratio(lm) > self.max_bone_ratio:
            return NONE, float(p.max()), "", "implausible_hand"
        order = np.argsort(-p, kind="stable")
        top = int(order[0])
        top_p = float(p[top])
        second = float(p[order[1]]) if len(p) > 1 else 0.0
        raw = labels[top]
        if raw not in self.vocabulary:
            return NONE, top_p, raw, "not_in_vocabulary" if raw != NONE else "none_class"
        if top_p < self.min_confidence:
            return NONE, top_p, raw, "low_confidence"
        if top_p - second < self.min_margin:
            return NONE, top_p, raw, "small_margin"
        if not self.orientation_ok(raw, landmarks):
            return NONE, top_p, raw, "orientation"
        return raw, top_p, raw, ""
