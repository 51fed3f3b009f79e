"""Compare HandPilot's ONNX pipeline with the stored MediaPipe 0.10.21 numbers on ALL photos.

    python tests/data/mediapipe_reference/evaluate.py [--models lite,full] [--precisions fp32,int8] [--json]

Per photo set and model: images, MediaPipe's and our detection recall (images with >= 1 hand;
every photo in these sets shows a hand), hands matched (nearest hand within 40 px), mean / median /
p95 / max landmark error in pixels at native resolution, and handedness agreement (ours is the
person's own hand = MediaPipe's label swapped for these unmirrored photos).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from app.config.sections.perception import PerceptionConfig  # noqa: E402
from app.messages import Frame  # noqa: E402
from app.paths import data_dir  # noqa: E402
from app.perception.pipeline import OnnxPerception  # noqa: E402


def evaluate(model: str, precision: str, models_dir: str = "") -> dict:
    ref = json.loads((HERE / f"reference_{model}.json").read_text())["images"]
    p = OnnxPerception(dataclasses.replace(PerceptionConfig(), model=model, precision=precision,
                                           static_image_mode=True, models_dir=models_dir))
    data = data_dir()
    sets: dict[str, dict] = {}
    for i, (rel, r) in enumerate(sorted(ref.items())):
        img = cv2.imread(str(data / rel), cv2.IMREAD_COLOR)
        if img is None:
            continue
        obs = p.process(Frame(0.0, i, img))
        s = sets.setdefault(rel.split("/")[1], {"images": 0, "mediapipe_found": 0, "ours_found": 0,
                                                 "errors": [], "handed_same": 0, "mp_hands": 0})
        s["images"] += 1
        s["mediapipe_found"] += bool(r["hands"])
        s["ours_found"] += bool(obs.hands)
        for rh in r["hands"]:
            s["mp_hands"] += 1
            R = np.asarray(rh["landmarks_px"])[:, :2]
            best = None
            for h in obs.hands:
                e = float(np.linalg.norm(h.landmarks_px[:, :2] - R, axis=1).mean())
                if best is None or e < best[0]:
                    best = (e, h)
            if best is not None and best[0] <= 40.0:
                s["errors"].append(best[0])
                s["handed_same"] += best[1].handedness == {"Left": "Right", "Right": "Left"}[rh["handedness"]]
        if i % 250 == 0:
            print(f"{model} {precision}: {i}/{len(ref)}", file=sys.stderr)
    sets["all"] = {k: (sum((x[k] for x in sets.values()), []) if k == "errors" else sum(x[k] for x in sets.values()))
                   for k in ("images", "mediapipe_found", "ours_found", "errors", "handed_same", "mp_hands")}
    out = {}
    for name, s in sorted(sets.items()):
        e = np.asarray(s["errors"])
        out[name] = {"images": s["images"],
                     "mediapipe_recall": round(s["mediapipe_found"] / s["images"], 4),
                     "ours_recall": round(s["ours_found"] / s["images"], 4),
                     "mediapipe_hands": s["mp_hands"], "matched_hands": int(e.size),
                     "mean_error_px": round(float(e.mean()), 4) if e.size else None,
                     "median_error_px": round(float(np.median(e)), 4) if e.size else None,
                     "p95_error_px": round(float(np.percentile(e, 95)), 4) if e.size else None,
                     "max_error_px": round(float(e.max()), 4) if e.size else None,
                     "handedness_agreement": round(s["handed_same"] / max(1, e.size), 4)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default="lite,full")
    ap.add_argument("--precisions", default="fp32,int8")
    ap.add_argument("--models-dir", default="", help="folder holding mediapipe/*.onnx (default: the app's models)")
    args = ap.parse_args()
    res = {}
    for m in args.models.split(","):
        for pr in args.precisions.split(","):
            res[f"{m}_{pr}"] = evaluate(m, pr, args.models_dir)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
