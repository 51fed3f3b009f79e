"""From 2D landmarks to camera-frame metres: measured depth (RealSense) or a size estimate (webcam).

Measured depth (per landmark):
  1. take the (2r+1)² window of the aligned depth image around the landmark pixel;
  2. drop zeros, NaN/inf and values outside [min_depth_m, max_depth_m];
  3. take the median, drop window pixels farther than `window_outlier_m` from it (edges of the
     finger against the background), and take the median again; fewer than `min_valid_px` → invalid;
  4. across the hand, landmarks farther than `hand_span_m` from the median of the valid palm
     landmarks are rejected too: they sampled the background or another object.
The palm depth is the median of the valid palm landmarks (0, 5, 9, 13, 17); if fewer than
`min_palm_points` are valid the hand's depth is INVALID. Landmarks without a measurement get the
palm depth plus the model's relative depth (its metric world z), and are flagged invalid.

Size estimate (no depth image): a weak-perspective fit of the model's metric world landmarks
(MediaPipe's average adult hand, about 8.5–9 cm wrist to middle knuckle) to the image landmarks:
  s = Σ(du·dX + dv·dY) / Σ(dX² + dY²)   over the palm and finger bases, centred,
  Z = f / s,
with f from the intrinsics, or from an assumed horizontal field of view when there are none. The
world landmarks already contain the hand's tilt, so a tilted palm is not taken as a far one. Error
grows with hands much smaller or larger than average (a child's hand reads ~30 % too far).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.messages import DepthSource, Intrinsics

PALM_POINTS = np.array([0, 5, 9, 13, 17])
# Rigid-ish points for the size fit: wrist, thumb base and the four knuckles.
SIZE_FIT_POINTS = np.array([0, 1, 5, 9, 13, 17])


@dataclass(frozen=True)
class DepthParams:
    window_radius_px: int = 2
    min_depth_m: float = 0.1
    max_depth_m: float = 10.0
    window_outlier_m: float = 0.03
    min_valid_px: int = 3
    hand_span_m: float = 0.15
    min_palm_points: int = 2
    assumed_hfov_deg: float = 60.0


@dataclass(frozen=True)
class HandDepth:
    landmarks_m: np.ndarray | None  # (21, 3) or None
    valid: np.ndarray | None        # (21,) bool, None for size estimates
    source: DepthSource
    palm_depth_m: float | None


def assumed_intrinsics(width_px: int, height_px: int, hfov_deg: float) -> Intrinsics:
    f = (width_px / 2) / math.tan(math.radians(hfov_deg) / 2)
    return Intrinsics(width_px, height_px, f, f, width_px / 2, height_px / 2)


def deproject(px: np.ndarray, z_m: np.ndarray, intr: Intrinsics) -> np.ndarray:
    x = (px[:, 0] - intr.cx_px) / intr.fx_px * z_m
    y = (px[:, 1] - intr.cy_px) / intr.fy_px * z_m
    return np.stack([x, y, z_m], axis=1)


def _row_nanmedian(a: np.ndarray) -> np.ndarray:
    """Median of each row ignoring NaN (rows need >= 1 finite value); numpy's nanmedian is slow on small rows."""
    srt = np.sort(a, axis=1)  # NaN sorts last
    k = np.isfinite(a).sum(axis=1)
    lo = np.take_along_axis(srt, ((k - 1) // 2)[:, None], axis=1)[:, 0]
    hi = np.take_along_axis(srt, (k // 2)[:, None], axis=1)[:, 0]
    return (lo + hi) / 2


def sample_depth(depth_m: np.ndarray, points_px: np.ndarray, p: DepthParams) -> tuple[np.ndarray, np.ndarray]:
    """Robust per-point depth: (depths (N,), valid (N,)). Invalid depths are NaN.

    Vectorised over points: all windows are gathered at once (window pixels outside the image
    count as missing), so a hand costs one gather and two nanmedians, not 21 Python loops.
    """
    h, w = depth_m.shape[:2]
    r = p.window_radius_px
    pts = np.asarray(points_px, dtype=np.float64)[:, :2]
    n = len(pts)
    finite = np.isfinite(pts).all(axis=1)
    centre = np.where(finite[:, None], np.round(pts), -1e9).astype(np.int64)
    inside = finite & (centre[:, 0] >= 0) & (centre[:, 1] >= 0) & (centre[:, 0] < w) & (centre[:, 1] < h)
    offs = np.arange(-r, r + 1)
    xs = centre[:, 0, None, None] + offs[None, None, :]       # (N, 1, k)
    ys = centre[:, 1, None, None] + offs[None, :, None]       # (N, k, 1)
    in_img = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h) & inside[:, None, None]
    win = depth_m[np.clip(ys, 0, h - 1), np.clip(xs, 0, w - 1)].astype(np.float64).reshape(n, -1)
    ok = in_img.reshape(n, -1) & np.isfinite(win) & (win >= p.min_depth_m) & (win <= p.max_depth_m)
    win = np.where(ok, win, np.nan)
    enough = ok.sum(axis=1) >= p.min_valid_px
    out = np.full(n, np.nan)
    if enough.any():
        with np.errstate(invalid="ignore"):
            sel = win[enough]
            med = _row_nanmedian(sel)
            keep = np.abs(sel - med[:, None]) <= p.window_outlier_m  # NaN compares False
            refined = np.where(keep, sel, np.nan)
            good = keep.sum(axis=1) >= p.min_valid_px
            out[np.flatnonzero(enough)[good]] = _row_nanmedian(refined[good])
    valid = np.isfinite(out)
    return out, valid


def measured_depth(depth_m: np.ndarray, landmarks_px: np.ndarray, world_m: np.ndarray,
                   intr: Intrinsics, p: DepthParams) -> HandDepth:
    z, valid = sample_depth(depth_m, landmarks_px, p)
    palm_valid = valid[PALM_POINTS]
    if palm_valid.sum() < p.min_palm_points:
        return HandDepth(None, np.zeros(len(valid), dtype=bool), DepthSource.INVALID, None)
    palm_z = float(np.median(z[PALM_POINTS][palm_valid]))
    valid &= np.abs(np.where(valid, z, palm_z) - palm_z) <= p.hand_span_m
    # Unmeasured points: palm depth plus the model's relative depth (world z about the palm).
    rel = world_m[:, 2] - float(np.mean(world_m[PALM_POINTS, 2]))
    filled = np.where(valid, z, palm_z + rel)
    filled = np.maximum(filled, p.min_depth_m)
    return HandDepth(deproject(landmarks_px, filled, intr), valid, DepthSource.MEASURED, palm_z)


def size_estimate_depth(landmarks_px: np.ndarray, world_m: np.ndarray, intr: Intrinsics,
                        p: DepthParams) -> HandDepth:
    d_img = landmarks_px[SIZE_FIT_POINTS, :2] - landmarks_px[SIZE_FIT_POINTS, :2].mean(axis=0)
    d_w = world_m[SIZE_FIT_POINTS, :2] - world_m[SIZE_FIT_POINTS, :2].mean(axis=0)
    f = (intr.fx_px + intr.fy_px) / 2
    denom = float((d_w ** 2).sum())
    s = float((d_img * d_w).sum()) / denom if denom > 0 else 0.0  # pixels per metre at the hand
    if not (math.isfinite(s) and s > 0):
        return HandDepth(None, None, DepthSource.INVALID, None)
    palm_z = min(max(f / s, p.min_depth_m), p.max_depth_m)
    rel = world_m[:, 2] - float(np.mean(world_m[PALM_POINTS, 2]))
    z = np.maximum(palm_z + rel, p.min_depth_m)
    return HandDepth(deproject(landmarks_px, z, intr), None, DepthSource.SIZE_ESTIMATE, palm_z)
