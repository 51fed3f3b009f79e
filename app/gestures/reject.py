"""Reject rule: classifier probabilities (+ the hand's in-plane orientation) → a label or NONE.

A frame's label is the top class only if all hold, otherwise NONE:
1. the top class is in the configured vocabulary (NONE or a model label not listed → NONE);
2. top probability ≥ min_confidence;
3. top − second probability ≥ min_margin;
4. orientation gate: the hand is upright within max_tilt_deg (wrist → middle knuckle, in the image),
   or for thumb-referenced gestures (THUMBS_UP) the thumb (2 → 4) points up within max_tilt_deg;
   orientation-free gestures (FIST) skip it. The features are rotation invariant, so without the
   gate a sideways ONE (ASL G), a downward TWO or a thumbs-down would count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.gestures.features import in_plane_angle_deg

NONE = "NONE"


@dataclass(frozen=True)
class RejectRule:
    vocabulary: tuple[str, ...]
    min_confidence: float = 0.7
    min_margin: float = 0.2
    max_tilt_deg: float = 60.0
    thumb_referenced: tuple[str, ...] = ("THUMBS_UP",)
    orientation_free: tuple[str, ...] = ("FIST",)

    @staticmethod
    def from_config(cfg) -> "RejectRule":
        return RejectRule(tuple(cfg.vocabulary), cfg.min_confidence, cfg.min_margin, cfg.max_tilt_deg,
                          tuple(cfg.thumb_referenced), tuple(cfg.orientation_free))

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
