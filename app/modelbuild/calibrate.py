"""Dev-only: measure int8 calibration ranges on real hand crops (needs the shared photos).

Crops come from the *train* split of photos/hand-gesture-yolov8 (CC BY 4.0, real phone photos
with YOLO hand boxes); the valid split and the other photo sets stay unseen for evaluation.
Each box gives a square crop the way the runtime makes one from a tracked hand: centred on the
box, side = scale × the box's long side, a small rotation, zero fill outside the image, resized
to 224×224, RGB in 0..1. Scale and rotation vary deterministically (seeded) so the ranges
cover what tracking produces.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Iterator

import numpy as np

from app.errors import ModelError

YOLO_SET = ("photos", "hand-gesture-yolov8")
CROP_SIZE_PX = 224
CROP_SCALES = (1.6, 2.0, 2.4)        # multiples of the YOLO box's long side
CROP_ROTATIONS_DEG = (-20.0, 0.0, 20.0)
SEED = 20261212


def yolo_boxes(split_dir: Path) -> list[tuple[Path, tuple[float, float, float, float]]]:
    """(image, (cx, cy, w, h) normalised) for every labelled box, in a stable order."""
    items = []
    for label in sorted((split_dir / "labels").glob("*.txt")):
        stem = label.stem
        images = sorted(p for p in (split_dir / "images").glob(stem + ".*"))
        if not images:
            continue
        for line in label.read_text().splitlines():
            parts = line.split()
            if len(parts) != 5:
                continue
            cx, cy, w, h = (float(v) for v in parts[1:])
            if w > 0 and h > 0:
                items.append((images[0], (cx, cy, w, h)))
    return items


def hand_crop(image_rgb: np.ndarray, box_px: tuple[float, float, float, float], scale: float,
              rotation_deg: float, size_px: int = CROP_SIZE_PX) -> np.ndarray:
    """[size, size, 3] float32 0..1 crop centred on box_px=(cx, cy, w, h), rotated by rotation_deg."""
    import cv2

    cx, cy, w, h = box_px
    side = scale * max(w, h)
    theta = math.radians(rotation_deg)
    # Map the crop's corners: destination pixel (u, v) <- source centre + R * ((u, v) - half) * side/size.
    k = side / size_px
    c, s = math.cos(theta) * k, math.sin(theta) * k
    half = size_px / 2.0
    src_from_dst = np.array([[c, -s, cx - c * half + s * half],
                             [s, c, cy - s * half - c * half]], dtype=np.float64)
    crop = cv2.warpAffine(image_rgb, src_from_dst, (size_px, size_px),
                          flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    return crop.astype(np.float32) / 255.0


def iter_crops(split_dir: Path, limit: int | None = None) -> Iterator[np.ndarray]:
    """Deterministic crops ([1,224,224,3]) from one split of the YOLO set."""
    import cv2

    rng = np.random.default_rng(SEED)
    n = 0
    for path, (cx, cy, w, h) in yolo_boxes(split_dir):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            continue
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        ih, iw = rgb.shape[:2]
        scale = CROP_SCALES[int(rng.integers(len(CROP_SCALES)))]
        rot = CROP_ROTATIONS_DEG[int(rng.integers(len(CROP_ROTATIONS_DEG)))]
        yield hand_crop(rgb, (cx * iw, cy * ih, w * iw, h * ih), scale, rot)[None]
        n += 1
        if limit is not None and n >= limit:
            return


def measure_ranges(fp32_bytes: bytes, crops: list[np.ndarray], method: str = "MinMax") -> dict[str, tuple[float, float]]:
    """Run onnxruntime's calibrator over `crops`; return {tensor: (min, max)}."""
    import tempfile

    from onnxruntime.quantization.calibrate import CalibrationDataReader, CalibrationMethod, create_calibrator
    from onnxruntime.quantization.registry import QDQRegistry, QLinearOpsRegistry

    class _Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(crops)
            self._done = 0

        def get_next(self):
            x = next(self._it, None)
            if x is None:
                return None
            self._done += 1
            if self._done % 50 == 0:
                print(f"  calibrating: {self._done}/{len(crops)} crops", file=sys.stderr, flush=True)
            return {"input": x}

    with tempfile.TemporaryDirectory(prefix="handpilot-calib-") as tmp:
        model_path = Path(tmp) / "fp32.onnx"
        model_path.write_bytes(fp32_bytes)
        calibrator = create_calibrator(model_path, sorted(set(QLinearOpsRegistry) | set(QDQRegistry)),
                                       augmented_model_path=str(Path(tmp) / "augmented.onnx"),
                                       calibrate_method=CalibrationMethod[method])
        calibrator.collect_data(_Reader())
        data = calibrator.compute_data()
    ranges = {}
    for name, td in data.items():
        lo, hi = td.range_value
        lo_v = np.asarray(lo, dtype=np.float32).reshape(-1)
        hi_v = np.asarray(hi, dtype=np.float32).reshape(-1)
        if lo_v.size != 1 or hi_v.size != 1:
            raise ModelError(f"calibration: per-channel activation range for {name!r} is not supported")
        ranges[name] = (float(lo_v[0]), float(hi_v[0]))
    if not ranges:
        raise ModelError("calibration produced no ranges")
    return ranges


def calibrate_models(models_root: Path, data_root: Path, *, wheel: Path | None = None, offline: bool = False,
                     limit: int | None = None, progress=lambda s: None) -> list[Path]:
    """Regenerate models/calibration/<model>.json for both landmark models from the photos."""
    from app.modelbuild import build as b
    from app.modelbuild import source
    from app.modelbuild.quantize import DEFAULT_SETTINGS, Calibration, sha256_bytes

    split = data_root.joinpath(*YOLO_SET, "train")
    if not (split / "labels").is_dir():
        raise ModelError(f"calibration needs the hand photos at {split} (set HANDPILOT_DATA)")
    if wheel is None:
        wheel = source.fetch_wheel(source.cache_dir(models_root), offline=offline, progress=progress)
    tflites = source.read_models(wheel)
    crops = list(iter_crops(split, limit))
    if len(crops) < 50:
        raise ModelError(f"only {len(crops)} hand crops found in {split}; need at least 50")
    n_images = len({p for p, _ in yolo_boxes(split)})
    written = []
    for key in ("hand_landmark_lite", "hand_landmark_full"):
        progress(f"calibrating {key} on {len(crops)} crops")
        fp32 = b.convert_fp32(key, tflites[key])
        ranges = measure_ranges(fp32, crops, DEFAULT_SETTINGS.calibrate_method)
        calib = Calibration(model=key, fp32_sha256=sha256_bytes(fp32), method=DEFAULT_SETTINGS.calibrate_method,
                            ranges=ranges, source={
                                "dataset": "photos/hand-gesture-yolov8, train split (dwivedi1997/Hand-Gesture-YOLOv8 "
                                           "@ fd63231, Roboflow export, CC BY 4.0)",
                                "images": n_images, "crops": len(crops),
                                "crop": (f"square crop centred on each YOLO hand box, side = scale x the box's long "
                                         f"side, scale from {list(CROP_SCALES)}, rotation from "
                                         f"{list(CROP_ROTATIONS_DEG)} deg (numpy default_rng({SEED})), zero fill, "
                                         f"{CROP_SIZE_PX}x{CROP_SIZE_PX}, RGB float32 0..1"),
                                "tool": "onnxruntime.quantization create_calibrator (MinMax)"})
        path = models_root / b.CALIBRATION_DIR / f"{key}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(calib.to_json())
        progress(f"wrote {path} ({len(ranges)} tensor ranges)")
        written.append(path)
    return written
