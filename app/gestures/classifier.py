"""Runtime gesture classifier: features → calibrated class probabilities with onnxruntime.

Only runtime dependencies (numpy, onnxruntime). The ONNX file carries its labels, feature layout
version and temperature in its metadata (see onnx_export.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from app.errors import ModelError
from app.gestures.features import FEATURE_DIM, FEATURE_VERSION, features


def resolve_model_path(model: str) -> Path:
    p = Path(model)
    if p.is_absolute():
        return p
    from app.paths import models_dir

    return models_dir() / p


def _create_session(path: Path, providers: tuple[str, ...] = ("CPUExecutionProvider",), threads: int = 1):
    try:
        from app.perception.sessions import SessionOptions, create_session
    except ImportError:  # the perception package is optional for this small model
        create_session = None
    if create_session is not None:
        try:
            return create_session(path, SessionOptions(providers=tuple(providers), intra_op_threads=threads))
        except ModelError as exc:
            raise ModelError(f"gesture model {path} cannot be loaded ({exc}); rebuild it with "
                             "`handpilot train gestures`") from exc
    import onnxruntime as ort

    if not path.is_file():
        raise ModelError(f"gesture model {path} not found: run `handpilot train gestures`")
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for corrupt files
        raise ModelError(f"gesture model {path} cannot be loaded: {exc}") from exc


class GestureClassifier:
    """Probabilities over the model's labels for one hand (or a batch of feature rows)."""

    def __init__(self, path: str | Path, *, providers: tuple[str, ...] = ("CPUExecutionProvider",),
                 threads: int = 1, use_z: bool = True) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise ModelError(f"gesture model {self.path} not found: run `handpilot train gestures`")
        self._session = _create_session(self.path, providers, threads)
        meta = self._session.get_modelmeta().custom_metadata_map
        try:
            self.labels: tuple[str, ...] = tuple(json.loads(meta["labels"]))
            version = int(meta["feature_version"])
        except (KeyError, ValueError) as exc:
            raise ModelError(f"gesture model {self.path} has no labels/feature_version metadata") from exc
        if version != FEATURE_VERSION:
            raise ModelError(f"gesture model {self.path} was trained on feature layout v{version}, this code "
                             f"computes v{FEATURE_VERSION}: retrain with `handpilot train gestures`")
        inp = self._session.get_inputs()[0]
        if inp.shape[-1] != FEATURE_DIM:
            raise ModelError(f"gesture model {self.path} expects {inp.shape[-1]} features, not {FEATURE_DIM}")
        outs = [o.name for o in self._session.get_outputs()]
        if "probabilities" not in outs:
            raise ModelError(f"gesture model {self.path} has no 'probabilities' output")
        self._input = inp.name
        self.temperature = float(meta.get("temperature", "1.0"))
        self.use_z = use_z

    def predict_features(self, feats: np.ndarray) -> np.ndarray:
        """(N, K) probabilities for (N, FEATURE_DIM) float32 features."""
        x = np.ascontiguousarray(np.atleast_2d(feats), dtype=np.float32)
        return self._session.run(["probabilities"], {self._input: x})[0]

    def predict(self, landmarks: np.ndarray) -> np.ndarray:
        """(K,) probabilities for one hand's (21, 2|3) landmarks."""
        return self.predict_features(features(landmarks, use_z=self.use_z)[None, :])[0]
