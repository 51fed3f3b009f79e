"""Forward kinematics of the hand in its neutral frame, and the global orientation solver.

Neutral frame (= camera frame of the neutral pose, wrist at the origin): x right, y down, z away
from the camera. A right hand faces the camera with its palm, fingers up (-y), thumb towards +x;
fingers flex towards -z (towards the camera). A left hand is the mirror image (x → -x).
"""

from __future__ import annotations

import math

import numpy as np

from app.handmodel.shape import HandShape

_PALM_SIDE = np.array([0.0, 0.0, -1.0])  # flexion curls towards the camera in the neutral pose


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


def finger_chain(base: np.ndarray, splay_deg: float, flex_deg: tuple[float, float, float],
                 lengths_m: tuple[float, float, float]) -> np.ndarray:
    """MCP, PIP, DIP, TIP positions (4, 3) of one finger flexing in its own plane."""
    s = math.radians(splay_deg)
    d0 = np.array([math.sin(s), -math.cos(s), 0.0])
    pts = [base]
    theta = 0.0
    for flex, length in zip(flex_deg, lengths_m):
        theta += math.radians(flex)
        d = math.cos(theta) * d0 + math.sin(theta) * _PALM_SIDE
        pts.append(pts[-1] + length * d)
    return np.array(pts)


def thumb_from_angles(cmc: np.ndarray, az_deg: float, el_deg: float, mcp_deg: float, ip_deg: float,
                      lengths_m: tuple[float, float, float]) -> np.ndarray:
    """Thumb CMC, MCP, IP, TIP (4, 3) from the metacarpal direction and two flexion angles."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), -math.sin(el)])
    # Thumb flexion moves the tip across the palm (towards the little finger, -x) and forwards.
    bend = _unit(np.array([-1.0, 0.0, -0.6]))
    pts = [cmc, cmc + lengths_m[0] * d]
    for flex, length in zip((mcp_deg, ip_deg), lengths_m[1:]):
        b = _unit(bend - np.dot(bend, d) * d)
        t = math.radians(flex)
        d = math.cos(t) * d + math.sin(t) * b
        pts.append(pts[-1] + length * d)
    return np.array(pts)


def two_link_ik(start: np.ndarray, target: np.ndarray, l1: float, l2: float, hint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint and end point of a two-bone chain reaching for `target`, elbow towards `hint`."""
    v = target - start
    d = float(np.linalg.norm(v))
    e = v / d if d > 1e-9 else np.array([0.0, -1.0, 0.0])
    d = min(max(d, abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6)
    along = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    perp = math.sqrt(max(l1 * l1 - along * along, 0.0))
    h = hint - np.dot(hint, e) * e
    h = _unit(h) if np.linalg.norm(h) > 1e-9 else _unit(np.cross(e, [1.0, 0.0, 0.0]))
    mid = start + along * e + perp * h
    return mid, start + d * e


def thumb_to_target(cmc: np.ndarray, target: np.ndarray, az_deg: float, el_deg: float,
                    lengths_m: tuple[float, float, float]) -> np.ndarray:
    """Thumb whose tip rests on `target`: metacarpal aimed between its resting direction and the
    target, then the two phalanges solved as a two-link chain bulging away from the palm."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    rest = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), -math.sin(el)])
    d = _unit(0.5 * rest + 0.5 * _unit(target - cmc))
    mcp = cmc + lengths_m[0] * d
    ip, tip = two_link_ik(mcp, target, lengths_m[1], lengths_m[2], hint=np.array([0.3, -0.3, -1.0]))
    return np.array([cmc, mcp, ip, tip])


def neutral_landmarks(shape: HandShape, finger_flex: list[tuple[float, float, float]], splay_deg: list[float],
                      thumb: tuple[str, tuple[float, ...]], thumb_target_fn=None) -> np.ndarray:
    """(21, 3) MediaPipe-ordered landmarks of a right hand in the neutral frame."""
    pts = np.zeros((21, 3))
    for i in range(4):
        x, y = shape.mcp_xy_m[i]
        z = shape.knuckle_arch_m if i in (1, 2) else 0.0
        chain = finger_chain(np.array([x, y, z]), splay_deg[i], finger_flex[i], shape.phalanx_m[i])
        pts[5 + 4 * i: 9 + 4 * i] = chain
    cmc = np.array(shape.thumb_cmc_m)
    kind, params = thumb
    if kind == "angles":
        pts[1:5] = thumb_from_angles(cmc, *params, shape.thumb_m)
    else:
        target = thumb_target_fn(pts)
        pts[1:5] = thumb_to_target(cmc, target, params[0], params[1], shape.thumb_m)
    return pts


def finger_axis(shape: HandShape, splay_deg: list[float]) -> np.ndarray:
    """The hand's long axis as the control stage sees it: where mean(8, 12) - mean(5, 9) points
    when the index and middle fingers are straight (length-weighted mean of their directions)."""
    axis = np.zeros(3)
    for i in (0, 1):
        s = math.radians(splay_deg[i])
        axis += sum(shape.phalanx_m[i]) * np.array([math.sin(s), -math.cos(s), 0.0])
    return _unit(axis)


def elevation_deg(v: np.ndarray) -> float:
    """Angle of v out of the image plane, + away from the camera: atan(dz / sqrt(dx² + dy²))."""
    return math.degrees(math.atan2(v[2], math.hypot(v[0], v[1])))


def orientation(neutral: np.ndarray, roll_deg: float, pitch_deg: float, yaw_deg: float,
                axis: np.ndarray = np.array([0.0, -1.0, 0.0])) -> np.ndarray:
    """Rotation R (3×3) with which the control stage's measurements of R·neutral give the angles.

    roll: elevation of 5→17; pitch: elevation of wrist→mean(5, 17); yaw: in-image angle of the
    hand's long axis (`axis`, a direction in the neutral frame), 0 = up, + towards image right. The camera's z axis seen in the
    hand frame (R's third row, w) is fixed by the two elevations; the in-image rotation follows.
    """
    a = neutral[17] - neutral[5]
    b = 0.5 * (neutral[5] + neutral[17]) - neutral[0]
    rhs = np.array([np.linalg.norm(a) * math.sin(math.radians(roll_deg)),
                    np.linalg.norm(b) * math.sin(math.radians(pitch_deg))])
    # a and b lie in the palm plane (z = 0 in the neutral frame), so only their x, y matter.
    m = np.array([[a[0], a[1]], [b[0], b[1]]])
    wx, wy = np.linalg.solve(m, rhs)
    s = wx * wx + wy * wy
    if s >= 1.0:
        raise ValueError(f"roll {roll_deg}° and pitch {pitch_deg}° together are not reachable "
                         "(the palm would have to be edge-on; keep |roll| + |pitch| below about 60-80°)")
    w = np.array([wx, wy, math.sqrt(1.0 - s)])
    r1 = _unit(np.cross(w, axis))
    r2 = np.cross(w, r1)
    r0 = np.vstack([r1, r2, w])
    c, s_ = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ r0
