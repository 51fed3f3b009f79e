"""MediaPipe 0.10.21's own timing on given frames — run by `handpilot bench perception` as a
subprocess under a Python that has mediapipe installed (a development-only reference; HandPilot
never imports mediapipe). Standalone on purpose: it imports nothing from `app`.

    python mediapipe_bench.py FRAMES.npz OUT.json REPEATS

FRAMES.npz holds `frames` (N, H, W, 3) BGR uint8. For model_complexity 0 and 1 it times
`Hands.process` per frame in static image mode (palm detection every frame), and in tracking
mode (static_image_mode=False, max_num_hands=1) on each frame repeated, after one warm-up call
per frame so the timed calls are tracking calls. Times are milliseconds.
"""

from __future__ import annotations

import json
import sys
import time


def main() -> int:
    import numpy as np
    import cv2
    import mediapipe as mp

    frames_path, out_path, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
    frames = np.load(frames_path)["frames"]
    rgb = [cv2.cvtColor(f, cv2.COLOR_BGR2RGB) for f in frames]
    out = {"mediapipe_version": mp.__version__}
    for complexity, name in ((0, "lite"), (1, "full")):
        res = {}
        with mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=1, model_complexity=complexity,
                                      min_detection_confidence=0.5) as hands:
            for img in rgb[:2]:
                hands.process(img)
            times = []
            for _ in range(repeats):
                for img in rgb:
                    t0 = time.perf_counter()
                    hands.process(img)
                    times.append((time.perf_counter() - t0) * 1e3)
            res["static_ms"] = times
        times = []
        found = 0
        for img in rgb:
            with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=1, model_complexity=complexity,
                                          min_detection_confidence=0.5, min_tracking_confidence=0.5) as hands:
                hands.process(img)
                hands.process(img)
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    r = hands.process(img)
                    times.append((time.perf_counter() - t0) * 1e3)
                    found += bool(r.multi_hand_landmarks)
        res["tracking_ms"] = times
        res["tracking_hand_found"] = found
        out[name] = res
        print(f"mediapipe {name}: done", file=sys.stderr)
    with open(out_path, "w") as f:
        json.dump(out, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
