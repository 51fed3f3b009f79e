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
   sideways fist (ASL J) would count;
5. FIST shape gate (`fist_shape_gate`): a FIST counts only when the thumb sits where a fist puts it
   (see `fist_shape_ok`); ASL E (thumb tucked in under the fingertips) and O / digit 0 (thumb out
   to the side, fingertips resting on it) are closed hands the classifier confidently calls FIST.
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

# FIST shape gate thresholds (palm units of `canonical_2d`). Fitted once as a depth-3 decision tree
# on TRAINING landmarks only (asl-ai A/S + kinivi Close + synthetic FIST = fist, asl-ai E/M/N/T/O =
# closed non-fist), weighted 20:1 to keep fists, then rounded; never tuned on the held-out photos.
# On those training sets it keeps all A, S and synthetic fists and 99.9 % of kinivi's, and rejects
# 95 % of E, 95 % of O and 12 % of M (N, T overlap a fist in these terms: the classifier's job); on the
# training split of the digit photos (not used for the fit) it rejects 38 of 51 digit-0 photos.
FIST_FAR_FROM_INDEX_PIP = 0.53   # thumb tip → index PIP distance above which the thumb is not on the fingers
FIST_MAX_TUCK_DROP = 0.14        # ... and a tip at most this far below the knuckle line is tucked in (ASL E)
FIST_THUMB_OUT_U = -1.25         # thumb tip beyond 1.25 knuckle spans outside the index knuckle: O shape
FIST_THUMB_OUT_FAR = 0.34        # ... together with a thumb tip this far from the index PIP


def fist_geometry(landmarks: np.ndarray) -> tuple[float, float, float]:
    """(u, drop, d6) of the thumb tip in the canonical (upright, right-palm, palm-size) frame.

    u: position along the index → pinky knuckle line (0 at 5, 1 at 17, negative = thumb side);
    drop: distance below that line, towards the wrist (negative = above it, towards the fingers);
    d6: distance to the index PIP (6). NaN for a degenerate hand.
    """
    xy, _ = canonical_2d(landmarks)
    p5, p17, p4 = xy[5], xy[17], xy[4]
    d = p17 - p5
    dd = float(d @ d)
    if not np.isfinite(dd) or dd <= 1e-12:
        return float("nan"), float("nan"), float("nan")
    n = np.array([-d[1], d[0]]) / np.sqrt(dd)
    if n[1] < 0:  # canonical frame: image y grows downwards, the wrist lies below the knuckles
        n = -n
    u = float((p4 - p5) @ d / dd)
    drop = float((p4 - 0.5 * (p5 + p17)) @ n)
    return u, drop, float(np.linalg.norm(p4 - xy[6]))


def fist_shape_ok(landmarks: np.ndarray) -> bool:
    """True when the thumb is placed as in a fist: on or beside the curled fingers.

    Refused: a thumb tip far from the index PIP that sits above or just below the knuckle line
    (tucked in under the fingertips, ASL E), or one held out past the index side away from the
    index PIP (the O / digit-0 ring).
    """
    u, drop, d6 = fist_geometry(landmarks)
    if not (np.isfinite(u) and np.isfinite(drop) and np.isfinite(d6)):
        return False
    tucked_in = d6 > FIST_FAR_FROM_INDEX_PIP and drop <= FIST_MAX_TUCK_DROP
    o_shape = u <= FIST_THUMB_OUT_U and d6 > FIST_THUMB_OUT_FAR
    return not (tucked_in or o_shape)


@dataclass(frozen=True)
class RejectRule:
    vocabulary: tuple[str, ...]
    min_confidence: float = 0.5   # same defaults as GesturesConfig
    min_margin: float = 0.3
    max_tilt_deg: float = 60.0
    thumb_referenced: tuple[str, ...] = ("THUMBS_UP",)
    orientation_free: tuple[str, ...] = ("THREE", "FOUR", "FIVE")
    max_bone_ratio: float = 1.0
    fist_shape_gate: bool = True

    @staticmethod
    def from_config(cfg) -> "RejectRule":
        return RejectRule(tuple(cfg.vocabulary), cfg.min_confidence, cfg.min_margin, cfg.max_tilt_deg,
                          tuple(cfg.thumb_referenced), tuple(cfg.orientation_free), cfg.max_bone_ratio,
                          bool(getattr(cfg, "fist_shape_gate", True)))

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
        if raw == "FIST" and self.fist_shape_gate and not fist_shape_ok(lm):
            return NONE, top_p, raw, "fist_shape"
        return raw, top_p, raw, ""
