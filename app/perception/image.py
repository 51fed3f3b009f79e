"""Bring any camera image into the one form the models take: contiguous BGR uint8, sane size.

Returns None (→ "no hands") for what cannot be a picture: None, empty, 1-D, more than 4
channels, NaN-only floats, sides below MIN_SIDE_PX. Greyscale and BGRA are converted; float
images are taken as 0..1 when their maximum is <= 1, else as 0..255; 16-bit as 0..65535.
Images whose long side exceeds `max_side_px` are shrunk (INTER_AREA) and the scale is returned so
landmarks can be mapped back: OpenCV's warps refuse sides beyond 32767 px, and shrinking first
also bounds the cost of a pathological frame.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

log = logging.getLogger(__name__)

MIN_SIDE_PX = 8
MAX_SIDE_PX = 4096  # default of perception.max_image_side_px


def prepare_image(img, max_side_px: int = MAX_SIDE_PX) -> tuple[np.ndarray, float] | None:
    """(bgr uint8 image, scale from the original to the returned image) or None."""
    if img is None or not isinstance(img, np.ndarray) or img.size == 0:
        return None
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        log.debug("image of shape %s is not greyscale/BGR/BGRA: no hands", img.shape)
        return None
    h, w = img.shape[:2]
    if min(h, w) < MIN_SIDE_PX:
        return None
    if img.dtype != np.uint8:
        if img.dtype == np.uint16:
            img = (img >> 8).astype(np.uint8)
        elif np.issubdtype(img.dtype, np.floating) or np.issubdtype(img.dtype, np.integer) or img.dtype == bool:
            f = img.astype(np.float32)
            finite = np.isfinite(f)
            if not finite.any():
                return None
            f = np.where(finite, f, 0.0)
            if f.max() <= 1.0:
                f = f * 255.0
            img = np.clip(f + 0.5, 0, 255).astype(np.uint8)
        else:
            return None
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    scale = 1.0
    if max(h, w) > max_side_px:
        scale = max_side_px / max(h, w)
        img = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img), scale
