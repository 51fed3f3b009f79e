"""`handpilot bench gestures [--json]`: time per hand of the camera gesture classifier.

Hands: synthetic landmarks of every vocabulary gesture (pixel units with relative z, like the
perception stage's output). For the fp32 and the int8 model: features alone, the ONNX run alone,
and the whole per-frame decision (features + ONNX + reject + debounce, i.e. `stage.update`), each
timed one hand at a time with time.perf_counter over many repetitions, on one onnxruntime thread;
median and p99 in microseconds. Pinned to one CPU unless --no-pin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "gestures"
HELP = "time the camera gesture classifier per hand (features, ONNX, whole stage update), fp32 vs int8"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--repeats", type=int, default=3000, help="timed calls per measurement (default 3000)")
    parser.add_argument("--models-dir", type=Path, default=None, help="folder with gesture_classifier*.onnx")
    parser.add_argument("--no-pin", action="store_true", help="do not pin the run to one CPU")


def _stats_us(values_s) -> dict:
    import numpy as np

    a = np.asarray(values_s, dtype=np.float64) * 1e6
    return {"median_us": round(float(np.median(a)), 2), "p99_us": round(float(np.percentile(a, 99)), 2),
            "n": int(a.size)}


def main(args: argparse.Namespace) -> int:
    import json
    import os
    import time

    import numpy as np

    from app.config import AppConfig
    from app.errors import HandPilotError
    from app.gestures.classifier import GestureClassifier
    from app.gestures.debounce import Debouncer
    from app.gestures.features import features
    from app.gestures.reject import RejectRule
    from app.gestures.stage import CameraGestureStage
    from app.gestures.synth import project
    from app.handmodel import VOCABULARY, pose_landmarks
    from app.messages import Hand, HandsObservation
    from app.paths import models_dir

    if args.repeats < 10:
        raise HandPilotError("--repeats must be at least 10")
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    folder = args.models_dir or (models_dir() / "gestures")
    rng = np.random.default_rng(0)
    hands = [project(pose_landmarks(g, rng=rng, noise_m=0.001)) for g in VOCABULARY]
    cfg = AppConfig().gestures
    perf = time.perf_counter
    results: dict = {"hands": len(hands), "repeats": args.repeats, "pinned": not args.no_pin, "models": {}}
    for name in ("gesture_classifier.onnx", "gesture_classifier_int8.onnx"):
        path = folder / name
        if not path.is_file():
            results["models"][name] = {"missing": str(path)}
            continue
        clf = GestureClassifier(path)
        stage = CameraGestureStage(clf, RejectRule.from_config(cfg), Debouncer(cfg.hold_s, cfg.dropout_s))
        feats = [features(h) for h in hands]
        for f in feats[:50]:
            clf.predict_features(f[None, :])  # warm-up
        t_feat, t_onnx, t_stage = [], [], []
        obs = [HandsObservation(0.0, 0, (Hand(landmarks_m=None, handedness="Right", score=1.0, landmarks_px=h),), None, 0)
               for h in hands]
        for i in range(args.repeats):
            h = hands[i % len(hands)]
            t0 = perf()
            f = features(h)
            t1 = perf()
            clf.predict_features(f[None, :])
            t2 = perf()
            o = obs[i % len(obs)]
            t3 = perf()
            stage.update(HandsObservation(i / 30.0, i, o.hands, None, 0))
            t4 = perf()
            t_feat.append(t1 - t0)
            t_onnx.append(t2 - t1)
            t_stage.append(t4 - t3)
        results["models"][name] = {"features": _stats_us(t_feat), "onnx": _stats_us(t_onnx),
                                   "stage_update": _stats_us(t_stage), "file_bytes": path.stat().st_size}
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for name, r in results["models"].items():
            if "missing" in r:
                print(f"{name}: missing ({r['missing']})")
                continue
            print(f"{name} ({r['file_bytes']} bytes):")
            for part in ("features", "onnx", "stage_update"):
                s = r[part]
                print(f"  {part:13s} median {s['median_us']:8.1f} µs   p99 {s['p99_us']:8.1f} µs")
    return 0
