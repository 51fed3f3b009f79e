"""The detection → recognition cascade at run time: two ONNX models through onnxruntime.

models/glove/ holds detection.onnx (gesture vs non-gesture), recognition.onnx (10 gestures) and
manifest.json (feature version, class names, segmentation parameters the models were trained
with, sha256 of each file). A missing, corrupt or mismatched file raises ModelError naming it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.digest import sha256_file
from app.errors import ModelError
from app.glove.features import FEATURE_VERSION, feature_length

MANIFEST = "manifest.json"


@dataclass(frozen=True)
class CascadeResult:
    is_gesture: bool
    p_gesture: float
    label: str          # recognised gesture ("" when rejected by detection)
    confidence: float   # recognition probability of `label`


def _session(path: Path):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    # one window every >= 1 s: one thread avoids waking a thread pool on a busy board
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own Fail/InvalidProtobuf types
        raise ModelError(f"cannot load glove model {path}: {exc}") from exc


class GloveCascade:
    def __init__(self, model_dir: str | Path, detection_threshold: float | None = None,
                 verify_hashes: bool = True) -> None:
        d = Path(model_dir)
        mpath = d / MANIFEST
        if not mpath.is_file():
            raise ModelError(f"glove model manifest {mpath} is missing: run `handpilot train glove`")
        try:
            self.manifest = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ModelError(f"glove model manifest {mpath} is unreadable: {exc}") from exc
        if self.manifest.get("feature_version") != FEATURE_VERSION or \
                self.manifest.get("n_features") != feature_length():
            raise ModelError(f"{mpath}: models were trained for feature version "
                             f"{self.manifest.get('feature_version')} ({self.manifest.get('n_features')} features); "
                             f"this build computes version {FEATURE_VERSION} ({feature_length()}): retrain")
        files = self.manifest.get("files", {})
        for role in ("detection", "recognition"):
            p = d / files.get(role, f"{role}.onnx")
            if not p.is_file():
                raise ModelError(f"glove {role} model {p} is missing: run `handpilot train glove`")
            want = self.manifest.get("sha256", {}).get(role)
            if verify_hashes and want and sha256_file(p) != want:
                raise ModelError(f"glove {role} model {p} does not match its manifest sha256 (corrupt or replaced)")
        self.classes: list[str] = list(self.manifest["classes"])
        self._det = _session(d / files.get("detection", "detection.onnx"))
        self._rec = _session(d / files.get("recognition", "recognition.onnx"))
        self._det_in = self._det.get_inputs()[0].name
        self._rec_in = self._rec.get_inputs()[0].name
        self._det_prob = self._prob_output(self._det)
        self._rec_prob = self._prob_output(self._rec)
        self.detection_threshold = float(detection_threshold if detection_threshold is not None
                                         else self.manifest.get("detection_threshold", 0.5))

    @staticmethod
    def _prob_output(sess) -> str:
        names = [o.name for o in sess.get_outputs()]
        for n in names:
            if "prob" in n:
                return n
        return names[-1]

    def probabilities(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, F) → (p_gesture (N,), class probabilities (N, 10))."""
        x = np.ascontiguousarray(np.asarray(features, dtype=np.float32).reshape(-1, feature_length()))
        x = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
        pd = np.asarray(self._det.run([self._det_prob], {self._det_in: x})[0], dtype=np.float64)
        pr = np.asarray(self._rec.run([self._rec_prob], {self._rec_in: x})[0], dtype=np.float64)
        return pd[:, 1], pr

    def classify(self, features: np.ndarray) -> CascadeResult:
        pg, pr = self.probabilities(features)
        p_gesture = float(pg[0])
        k = int(np.argmax(pr[0]))
        if p_gesture < self.detection_threshold:
            return CascadeResult(False, p_gesture, "", float(pr[0, k]))
        return CascadeResult(True, p_gesture, self.classes[k], float(pr[0, k]))
