"""Crops cut the way MediaPipe 0.10.21 cuts them, by OpenCV 4.x itself (development only).

Run under a Python whose OpenCV is 4.x (e.g. the mediapipe 0.10.21 venv, which ships 4.11):
    /tmp/mpvenv/bin/python tests/data/perception/make_cv4_warp_reference.py
MediaPipe's CPU converter: cv::boxPoints(RotatedRect) → getPerspectiveTransform to the tensor
corners (0,H) (0,0) (W,0) (W,H) → warpPerspective INTER_LINEAR with the given border.
"""

import json
import math
from pathlib import Path

import cv2
import numpy as np


def test_image():
    y, x, c = np.mgrid[0:48, 0:64, 0:3]
    return ((x * 37 + y * 91 + c * 53 + (x * y) % 17) % 256).astype(np.uint8)


CASES = [  # (cx, cy, w, h, rotation_rad, out_w, out_h, border)
    (30.3, 22.7, 40.5, 40.5, 0.6, 32, 32, "replicate"),
    (50.0, 10.0, 70.0, 70.0, -2.1, 24, 24, "zero"),
    (32.0, 24.0, 64.0, 64.0, 0.0, 40, 40, "zero"),  # a letterbox: whole image, padded
]


def main():
    img = test_image()
    out = {"opencv": cv2.__version__, "cases": []}
    for cx, cy, w, h, rot, ow, oh, border in CASES:
        src = cv2.boxPoints(((cx, cy), (w, h), rot * 180.0 / math.pi)).astype(np.float32)
        dst = np.array([[0, oh], [0, 0], [ow, 0], [ow, oh]], np.float32)
        m = cv2.getPerspectiveTransform(src, dst)
        mode = cv2.BORDER_REPLICATE if border == "replicate" else cv2.BORDER_CONSTANT
        crop = cv2.warpPerspective(img, m, (ow, oh), flags=cv2.INTER_LINEAR, borderMode=mode)
        out["cases"].append({"rect": [cx, cy, w, h, rot], "size": [ow, oh], "border": border,
                             "crop": crop.tolist()})
    (Path(__file__).parent / "cv4_warp_reference.json").write_text(json.dumps(out, separators=(",", ":")))


if __name__ == "__main__":
    main()
