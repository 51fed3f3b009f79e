"""MediaPipe 0.10.21's own timing on given frames, for `handpilot bench perception`.

Run as a subprocess under a Python that has mediapipe installed (a development-only reference;
HandPilot never imports mediapipe). Standalone on purpose: it imports nothing from `app`.

    python mediapipe_bench.py FRAMES.npz

FRAMES.npz holds `frames` (N, H, W, 3) BGR uint8. The helper then serves requests, one JSON
line on stdin → one JSON line on stdout, so the benchmark can interleave MediaPipe's runs with
its own (a fair comparison on a host whose load changes):

    {"mode": "static", "complexity": 0|1, "repeats": R}
        Hands(static_image_mode=True) on every frame, R passes → {"ms": [...]}
    {"mode": "tracking", "complexity": 0|1, "repeats": R}
        per frame: Hands(static_image_mode=False, max_num_hands=1), two warm-up calls, then R timed
        calls on the same frame (palm detection skipped while the hand is tracked) → {"ms": [...], "found": n}
    {"mode": "quit"}
"""

from __future__ import annotations

import json
import sys
import time


def main() -> int:
    import numpy as np
    import cv2
    import mediapipe as mp

    frames = np.load(sys.argv[1])["frames"]
    rgb = [cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for f in frames]
    static = {c: mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=1, model_complexity=c,
                                          min_detection_confidence=0.5) for c in (0, 1)}
    for c in (0, 1):
        static[c].process(rgb[0])
    print(json.dumps({"ready": True, "version": mp.__version__}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        if req.get("mode") == "quit":
            break
        c, reps = int(req["complexity"]), int(req["repeats"])
        times, found = [], 0
        if req["mode"] == "static":
            for _ in range(reps):
                for img in rgb:
                    t0 = time.perf_counter()
                    r = static[c].process(img)
                    times.append((time.perf_counter() - t0) * 1e3)
                    found += bool(r.multi_hand_landmarks)
        else:
            for img in rgb:
                with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=1, model_complexity=c,
                                              min_detection_confidence=0.5, min_tracking_confidence=0.5) as h:
                    h.process(img)
                    h.process(img)
                    for _ in range(reps):
                        t0 = time.perf_counter()
                        r = h.process(img)
                        times.append((time.perf_counter() - t0) * 1e3)
                        found += bool(r.multi_hand_landmarks)
        print(json.dumps({"ms": times, "found": found}), flush=True)
    for h in static.values():
        h.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
