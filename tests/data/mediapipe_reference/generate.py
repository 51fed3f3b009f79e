"""Regenerate the stored MediaPipe 0.10.21 reference numbers (development only).

Run with a Python that has `mediapipe==0.10.21` installed (never a HandPilot dependency):

    python3 -m venv /tmp/mpvenv && /tmp/mpvenv/bin/pip install mediapipe==0.10.21
    /tmp/mpvenv/bin/python tests/data/mediapipe_reference/generate.py [--data DIR]

For every photo under <data>/photos it runs `mediapipe.solutions.hands.Hands` in static image mode
(max_num_hands=2, min_detection_confidence=0.5, min_tracking_confidence=0.5) with model_complexity
0 (lite) and 1 (full), and writes `reference_lite.json` / `reference_full.json` beside this file:

    {"mediapipe_version": "0.10.21", "model_complexity": 1, "settings": {...},
     "images": {"photos/<set>/<file>": {"width": W, "height": H,
                "hands": [{"landmarks_px": [[x, y, z] * 21], "handedness": "Left", "score": 0.97}]}}}

and `reference_tracking_{lite,full}.json`: for the first TRACK_IMAGES photos (every Nth) in
which static mode found exactly one hand, MediaPipe in tracking mode (static_image_mode=False,
max_num_hands=1) fed the same photo TRACK_FRAMES times: {"images": {path: [landmarks_px per frame]}}.
Frame 0 is a detection frame; the later ones are tracking frames (region from the landmarks).

`landmarks_px` are MediaPipe's normalised landmarks times the image width/height (z times the width,
like MediaPipe's own z scale); `handedness` is MediaPipe's label as it reports it (it assumes a
mirrored selfie image); `score` is its handedness score. Paths are relative to the data folder.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import cv2
import mediapipe as mp

HERE = Path(__file__).resolve().parent
EXTS = {".jpg", ".jpeg", ".png", ".bmp"}
TRACK_IMAGES = 24
TRACK_FRAMES = 4


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.environ.get("HANDPILOT_DATA", str(HERE.parents[3] / "shared" / "data")))
    args = ap.parse_args()
    data = Path(args.data)
    photos = sorted(p for p in (data / "photos").rglob("*") if p.suffix.lower() in EXTS)
    print(f"{len(photos)} photos under {data / 'photos'}", file=sys.stderr)
    for complexity, name in ((0, "lite"), (1, "full")):
        settings = {"static_image_mode": True, "max_num_hands": 2, "model_complexity": complexity,
                    "min_detection_confidence": 0.5, "min_tracking_confidence": 0.5}
        images = {}
        with mp.solutions.hands.Hands(**settings) as hands:
            for i, p in enumerate(photos):
                bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
                if bgr is None:
                    continue
                h, w = bgr.shape[:2]
                res = hands.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                out = []
                for lms, hd in zip(res.multi_hand_landmarks or [], res.multi_handedness or []):
                    pts = [[round(l.x * w, 4), round(l.y * h, 4), round(l.z * w, 4)] for l in lms.landmark]
                    c = hd.classification[0]
                    out.append({"landmarks_px": pts, "handedness": c.label, "score": round(c.score, 5)})
                images[str(p.relative_to(data))] = {"width": w, "height": h, "hands": out}
                if i % 200 == 0:
                    print(f"  {name}: {i}/{len(photos)}", file=sys.stderr)
        doc = {"mediapipe_version": mp.__version__, "model_complexity": complexity,
               "settings": settings, "images": images}
        (HERE / f"reference_{name}.json").write_text(json.dumps(doc, separators=(",", ":")))
        found = sum(1 for v in images.values() if v["hands"])
        print(f"{name}: hands found in {found}/{len(images)} images", file=sys.stderr)
        single = [rel for rel in sorted(images) if len(images[rel]["hands"]) == 1]
        picked = single[:: max(1, len(single) // TRACK_IMAGES)][:TRACK_IMAGES]
        tracks = {}
        for rel in picked:
            bgr = cv2.imread(str(data / rel), cv2.IMREAD_COLOR)
            h, w = bgr.shape[:2]
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            per_frame = []
            with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=1, model_complexity=complexity,
                                          min_detection_confidence=0.5, min_tracking_confidence=0.5) as hands:
                for _ in range(TRACK_FRAMES):
                    res = hands.process(rgb)
                    lms = res.multi_hand_landmarks
                    per_frame.append(None if not lms else
                                     [[round(l.x * w, 4), round(l.y * h, 4), round(l.z * w, 4)] for l in lms[0].landmark])
            tracks[rel] = per_frame
        (HERE / f"reference_tracking_{name}.json").write_text(json.dumps(
            {"mediapipe_version": mp.__version__, "model_complexity": complexity, "frames": TRACK_FRAMES,
             "images": tracks}, separators=(",", ":")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
