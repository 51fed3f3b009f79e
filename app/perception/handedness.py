"""Handedness as the operator's own hand.

MediaPipe's landmark model reports P("Left") for a *mirrored* (selfie) image. A RealSense or a
webcam that is not mirrored sees the person's right hand where a mirror would show a left one, so
the label is swapped unless `perception.mirrored_camera` is true.
"""

from __future__ import annotations


def person_handedness(left_prob_mirrored: float, mirrored_camera: bool) -> tuple[str, float]:
    """(label, score) of the person's own hand; score = probability of that label."""
    p = min(max(float(left_prob_mirrored), 0.0), 1.0)
    mirrored_label = "Left" if p > 0.5 else "Right"
    score = p if p > 0.5 else 1.0 - p
    if mirrored_camera:
        return mirrored_label, score
    return ("Right" if mirrored_label == "Left" else "Left"), score
