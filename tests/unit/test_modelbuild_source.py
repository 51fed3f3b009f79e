"""The pinned MediaPipe wheel and the TFLite reader on the real model files."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from app.errors import ModelError
from app.modelbuild import source
from app.modelbuild.tflite import read_tflite
from app.paths import models_dir


_WHEEL: dict[str, object] = {}  # one download attempt per test session, however many modules ask


def cached_wheel() -> Path:
    """The pinned wheel (cached, or downloaded once into models/.cache), or skip with the reason."""
    if "path" not in _WHEEL and "skip" not in _WHEEL:
        cache = source.cache_dir(models_dir())
        try:
            _WHEEL["path"] = source.fetch_wheel(cache)
        except ModelError as exc:
            _WHEEL["skip"] = f"mediapipe {source.VERSION} wheel not cached in {cache} and not downloadable: {exc}"
    if "skip" in _WHEEL:
        pytest.skip(str(_WHEEL["skip"]))
    return _WHEEL["path"]  # type: ignore[return-value]


@pytest.fixture(scope="module")
def tflites() -> dict[str, bytes]:
    return source.read_models(cached_wheel())


# Op counts of the four graphs (read with the TFLite interpreter's own op list, ai-edge-litert 2.3.0).
EXPECTED_OPS = {
    "palm_detection_lite": {"ADD": 25, "CONCATENATION": 2, "CONV_2D": 30, "DEPTHWISE_CONV_2D": 23, "DEQUANTIZE": 113,
                            "MAX_POOL_2D": 4, "PAD": 3, "PRELU": 26, "RESHAPE": 4, "RESIZE_BILINEAR": 2},
    "palm_detection_full": {"ADD": 30, "CONCATENATION": 2, "CONV_2D": 35, "DEPTHWISE_CONV_2D": 28, "DEQUANTIZE": 133,
                            "MAX_POOL_2D": 4, "PAD": 3, "PRELU": 31, "RESHAPE": 4, "RESIZE_BILINEAR": 2},
    "hand_landmark_lite": {"ADD": 10, "CONV_2D": 31, "DEPTHWISE_CONV_2D": 16, "DEQUANTIZE": 102, "FULLY_CONNECTED": 4,
                           "LOGISTIC": 2, "MAX_POOL_2D": 1, "MEAN": 1},
    "hand_landmark_full": {"ADD": 9, "CONV_2D": 31, "DEPTHWISE_CONV_2D": 16, "DEQUANTIZE": 102, "FULLY_CONNECTED": 4,
                           "LOGISTIC": 2, "MEAN": 1},
}


@pytest.mark.parametrize("key", sorted(EXPECTED_OPS))
def test_reader_parses_the_real_models(tflites, key):
    m = read_tflite(tflites[key])
    assert m.op_counts() == EXPECTED_OPS[key]
    (inp,) = m.inputs
    assert m.tensors[inp].name == "input_1"
    size = 192 if key.startswith("palm") else 224
    assert m.tensors[inp].shape == (1, size, size, 3) and m.tensors[inp].dtype == np.float32
    outs = {m.tensors[t].name: m.tensors[t].shape for t in m.outputs}
    if key.startswith("palm"):
        assert outs == {"Identity": (1, 2016, 18), "Identity_1": (1, 2016, 1)}
    else:
        assert outs == {"Identity": (1, 63), "Identity_1": (1, 1), "Identity_2": (1, 1), "Identity_3": (1, 63)}
    # Weights are float16 behind DEQUANTIZE; every DEQUANTIZE reads a stored float16 constant.
    for op in m.operators:
        if op.op == "DEQUANTIZE":
            assert m.constant(op.inputs[0]).dtype == np.float16
    conv = next(op for op in m.operators if op.op == "CONV_2D")
    assert set(conv.options) >= {"padding", "stride_w", "stride_h", "fused_activation_function"}


def test_reader_refuses_non_tflite_and_truncated_data(tflites):
    with pytest.raises(ModelError, match="TFL3"):
        read_tflite(b"\x00" * 64)
    data = tflites["hand_landmark_lite"]
    with pytest.raises(ModelError):
        read_tflite(data[:4096])


def test_wheel_hashes_are_checked(tmp_path):
    fake = tmp_path / source.WHEEL_FILENAME
    with zipfile.ZipFile(fake, "w") as zf:
        for m in source.SOURCE_MODELS:
            zf.writestr(m.member, b"TFL3 not the real model")
    with pytest.raises(ModelError, match="sha256"):
        source.read_models(fake)
    (tmp_path / "bad.whl").write_bytes(b"not a zip")
    with pytest.raises(ModelError, match="not a readable wheel"):
        source.read_models(tmp_path / "bad.whl")


def test_offline_without_cached_wheel_says_what_to_do(tmp_path):
    with pytest.raises(ModelError, match="--offline"):
        source.fetch_wheel(tmp_path, offline=True)
