"""int8 from stored calibration ranges: exact JSON round trip, refusal of stale ranges, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.errors import ModelError
from app.modelbuild.build import convert_fp32
from app.modelbuild.calibrate import hand_crop
from app.modelbuild.quantize import Calibration, quantize_with_ranges, sha256_bytes
from app.paths import models_dir
from app.modelbuild import source
from tests.unit.test_modelbuild_source import cached_wheel


def test_calibration_json_round_trips_float32_ranges_exactly(tmp_path):
    rng = np.random.default_rng(0)
    ranges = {f"t{i}": (float(np.float32(-rng.random() * 50)), float(np.float32(rng.random() * 50))) for i in range(20)}
    cal = Calibration("hand_landmark_lite", "ab" * 32, "MinMax", ranges, {"crops": 3})
    p = tmp_path / "c.json"
    p.write_text(cal.to_json())
    back = Calibration.load(p)
    assert back.ranges == ranges
    assert all(np.float32(lo) == lo and np.float32(hi) == hi for lo, hi in back.ranges.values())
    assert p.read_text() == back.to_json()  # canonical text: same content, same bytes


@pytest.mark.parametrize("doc, match", [
    ({"format": 99}, "format"),
    ({"format": 1, "model": "m", "fp32_sha256": "x", "method": "MinMax", "ranges": {"a": [2.0, 1.0]}}, "bad range"),
    ({"format": 1, "model": "m", "fp32_sha256": "x", "method": "MinMax", "ranges": {"a": [0.0, float("nan")]}}, "bad range"),
    ({"format": 1, "model": "m"}, "malformed"),
])
def test_bad_calibration_files_are_refused(tmp_path, doc, match):
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelError, match=match):
        Calibration.load(p)
    with pytest.raises(ModelError, match="missing"):
        Calibration.load(tmp_path / "absent.json")


def test_committed_calibration_matches_the_converter_and_quantizes_deterministically():
    tfl = source.read_models(cached_wheel())["hand_landmark_lite"]
    fp32 = convert_fp32("hand_landmark_lite", tfl)
    cal = Calibration.load(models_dir() / "calibration" / "hand_landmark_lite.json")
    assert cal.fp32_sha256 == sha256_bytes(fp32), "converter changed: run `handpilot models calibrate`"
    a = quantize_with_ranges(fp32, cal)
    b = quantize_with_ranges(convert_fp32("hand_landmark_lite", tfl), cal)
    assert a == b
    import onnx
    m = onnx.load_from_string(a)
    ops = {n.op_type for n in m.graph.node}
    assert {"QuantizeLinear", "DequantizeLinear", "Conv"} <= ops
    # per-channel int8 weights: some weight DequantizeLinear has a vector scale and int8 data
    inits = {i.name: i for i in m.graph.initializer}
    assert any(i.data_type == onnx.TensorProto.INT8 for i in inits.values())
    assert any(i.data_type == onnx.TensorProto.UINT8 for i in inits.values())  # uint8 activation zero points
    assert any(len(i.dims) == 1 and i.dims[0] > 1 and i.data_type == onnx.TensorProto.FLOAT and
               i.name.endswith("_scale") for i in inits.values())


def test_ranges_measured_on_another_fp32_model_are_refused():
    cal = Calibration("hand_landmark_lite", "0" * 64, "MinMax", {"input": (0.0, 1.0)}, {})
    with pytest.raises(ModelError, match="different fp32 model"):
        quantize_with_ranges(b"not this model", cal)


def test_hand_crop_centres_and_rotates_the_box():
    img = np.zeros((100, 100, 3), np.uint8)
    img[40:60, 32:38] = 255  # a bright bar just inside the left edge of a 40-px box centred at (50, 50)
    crop = hand_crop(img, (50.0, 50.0, 40.0, 40.0), 1.0, 0.0, size_px=40)
    assert crop.shape == (40, 40, 3) and crop.dtype == np.float32 and crop.max() <= 1.0
    assert crop[20, 4, 0] > 0.9 and crop[20, 35, 0] < 0.1 and crop[4, 20, 0] < 0.1
    rot = hand_crop(img, (50.0, 50.0, 40.0, 40.0), 1.0, 90.0, size_px=40)
    assert rot[20, 4, 0] < 0.1 and rot[35, 20, 0] > 0.9      # a quarter turn carries it to the bottom edge
    big = hand_crop(img, (50.0, 50.0, 40.0, 40.0), 2.0, 0.0, size_px=40)
    assert big[20, 12, 0] > 0.9                               # scale 2: twice the context, bar nearer the centre
    outside = hand_crop(img, (0.0, 0.0, 40.0, 40.0), 1.0, 0.0, size_px=40)
    assert outside[:10, :10].max() == 0.0                     # zero fill outside the image
