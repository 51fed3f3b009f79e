"""Hand pose → the four raw control angles (degrees) and the palm depth (metres).

Input: 21 MediaPipe landmarks in the camera frame, metres (x right, y down, z forward out of the
lens). The operator faces the camera; neutral pose = palm facing the camera, fingers pointing up
(−y), palm plane perpendicular to the optical axis. All angles are 0 in the neutral pose.

Sign conventions (see docs/control.md for the picture). Directions are the OPERATOR's own:

  angle       measured from                       positive when                        drives
  ----------  ----------------------------------  -----------------------------------  ----------------------
  roll_deg    index base (5) → pinky base (17):   the palm turns to face the           vy_m_s > 0 (right)
              φ = atan(dz / sqrt(dx² + dy²))      operator's RIGHT ("push it right")
  pitch_deg   wrist (0) → mean(5, 17)             the fingers tip TOWARD the camera    vx_m_s > 0 (forward)
                                                  (away from the operator)
  yaw_deg     image plane, mean base (5, 9) →     the fingers lean to the operator's   yaw_rate_deg_s > 0
              mean tip (8, 12); 0 = straight up   RIGHT (clockwise as the operator     (clockwise from above)
                                                  sees it)
  palm depth  mean z of 0, 5, 17                  farther from the camera              vz_m_s > 0 (climb)

Roll is handedness-normalised: the raw atan flips sign between a left and a right hand (the pinky
is on the other side), so it is multiplied by −1 for a left hand. Handedness comes from the
perception stage where known; otherwise it is inferred from the image-plane order of the index and
pinky bases relative to the finger direction, which is unambiguous while the palm faces the camera.
"""

from __future__ import annotations

import math

import numpy as np

WRIST, INDEX_MCP, INDEX_TIP, MIDDLE_MCP, MIDDLE_TIP, PINKY_MCP = 0, 5, 8, 9, 12, 17


def infer_handedness(landmarks_m: np.ndarray) -> str:
    """"Right" or "Left" from geometry, assuming the palm faces the camera.

    For a right hand with the palm towards the camera, the index base lies to the camera's +x of the
    pinky base when the fingers point up (−y). The sign of the image-plane cross product between
    the finger direction (wrist → middle base) and the index→pinky line keeps that relation under
    any in-plane rotation.
    """
    p = np.asarray(landmarks_m, dtype=float)
    return _handedness(p[WRIST].tolist(), p[INDEX_MCP].tolist(), p[MIDDLE_MCP].tolist(), p[PINKY_MCP].tolist())


def _handedness(w: list[float], i5: list[float], m9: list[float], p17: list[float]) -> str:
    ux, uy = m9[0] - w[0], m9[1] - w[1]
    ax, ay = p17[0] - i5[0], p17[1] - i5[1]
    cross = ux * ay - uy * ax
    return "Left" if cross > 0 else "Right"  # NaN compares False: Right, the default


def hand_angles(landmarks_m: np.ndarray, handedness: str | None = None) -> tuple[float, float, float, float]:
    """(roll_deg, pitch_deg, yaw_deg, palm_depth_m) of one hand; see the module docstring for signs.

    Returns NaN for any quantity that cannot be computed (non-finite or degenerate landmarks); the
    control stage treats NaN as "no valid measurement" (the filter skips it, the guard zeroes it).
    Plain float arithmetic on the six landmarks used: about 10x faster than numpy on 3-vectors.
    """
    p = np.asarray(landmarks_m, dtype=float)
    if p.shape != (21, 3):
        raise ValueError(f"landmarks_m must have shape (21, 3), got {p.shape}")
    w, i5, i8, m9, m12, p17 = p[[WRIST, INDEX_MCP, INDEX_TIP, MIDDLE_MCP, MIDDLE_TIP, PINKY_MCP]].tolist()
    if handedness not in ("Left", "Right"):
        handedness = _handedness(w, i5, m9, p17)

    # Roll: elevation of the index→pinky line out of the image plane.
    roll = _elevation_deg(p17[2] - i5[2], p17[0] - i5[0], p17[1] - i5[1])
    if handedness == "Left":
        roll = -roll

    # Pitch: knuckles nearer the camera than the wrist (dz < 0) = fingers tipped forward = positive.
    kx, ky, kz = 0.5 * (i5[0] + p17[0]), 0.5 * (i5[1] + p17[1]), 0.5 * (i5[2] + p17[2])
    pitch = _elevation_deg(-(kz - w[2]), kx - w[0], ky - w[1])

    # Yaw: finger direction in the image plane; 0 pointing up (−y). The operator's right is the
    # camera's −x, so a lean to the operator's right (tips towards −x) is positive.
    dx = 0.5 * (i8[0] + m12[0]) - 0.5 * (i5[0] + m9[0])
    dy = 0.5 * (i8[1] + m12[1]) - 0.5 * (i5[1] + m9[1])
    if math.isfinite(dx) and math.isfinite(dy) and (dx != 0.0 or dy != 0.0):
        yaw = math.degrees(math.atan2(-dx, -dy))
    else:
        yaw = math.nan

    depth = (w[2] + i5[2] + p17[2]) / 3.0
    if not math.isfinite(depth):
        depth = math.nan
    return roll, pitch, yaw, depth


def _elevation_deg(dz: float, dx: float, dy: float) -> float:
    """atan(dz / sqrt(dx² + dy²)) in degrees, written with atan2 so a vertical line gives ±90°."""
    if not (math.isfinite(dz) and math.isfinite(dx) and math.isfinite(dy)):
        return math.nan
    horiz = math.hypot(dx, dy)
    if horiz == 0.0 and dz == 0.0:
        return math.nan
    return math.degrees(math.atan2(dz, horiz))
