"""`handpilot gestures record LABEL --out DIR (--trace F | --video F | --realsense F | --camera N)`."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "record"
HELP = "record landmark samples of one gesture label (for `handpilot train gestures --add DIR`)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("label", help="the gesture label (e.g. ONE, THUMBS_UP, or a new one like WAVE)")
    parser.add_argument("--out", type=Path, required=True, help="sample folder; writes OUT/LABEL/take-NNN.jsonl")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--trace", type=Path, help="a hand trace (.jsonl) recording")
    src.add_argument("--video", type=Path, help="a video file (any format OpenCV reads)")
    src.add_argument("--realsense", type=Path, help="a RealSense recording (.bag / .db3)")
    src.add_argument("--camera", type=int, help="a live webcam (OpenCV device index)")
    parser.add_argument("--seconds", type=float, default=10.0, help="with --camera: how long to record")
    parser.add_argument("--every", type=int, default=3, help="keep every N-th frame with a hand (default 3)")
    parser.add_argument("--max", type=int, default=0, help="stop after this many samples (0: no limit)")
    parser.add_argument("--config", help="config YAML (perception settings, gestures.landmarks)")


def _perceived(frames, cfg):
    from app.perception.pipeline import build_perception

    perception = build_perception(cfg)
    for frame in frames:
        yield perception.process(frame)


def _camera_frames(index: int, seconds: float):
    import time

    import cv2

    from app.errors import SourceError
    from app.messages import Frame

    cap = cv2.VideoCapture(index)
    if not cap.isOpened():
        raise SourceError(f"camera {index} cannot be opened (unplugged, or in use by another program)")
    t0 = time.monotonic()
    try:
        i = 0
        while (t := time.monotonic() - t0) < seconds:
            ok, img = cap.read()
            if not ok:
                raise SourceError(f"camera {index} stopped delivering frames")
            yield Frame(t_s=t, index=i, color_bgr=img)
            i += 1
    finally:
        cap.release()


def main(args: argparse.Namespace) -> int:
    import sys

    from app.config import load_config
    from app.gestures.recording import check_label, record_samples

    label = check_label(args.label)
    cfg = load_config(args.config)
    if args.trace:
        from app.sources.trace import iter_trace

        observations = iter_trace(args.trace)
    elif args.video:
        from app.sources.webcam import iter_video

        observations = _perceived(iter_video(args.video), cfg)
    elif args.realsense:
        from app.sources.realsense import iter_recording

        observations = _perceived(iter_recording(args.realsense), cfg)
    else:
        print(f"recording {label} from camera {args.camera} for {args.seconds:.0f} s: hold the gesture, "
              "move the hand a little (position, distance, tilt)", file=sys.stderr)
        observations = _perceived(_camera_frames(args.camera, args.seconds), cfg)
    path, n = record_samples(observations, label, args.out, every=args.every, max_samples=args.max,
                             prefer=cfg.gestures.landmarks,
                             progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(f"wrote {n} samples of {label} to {path}")
    return 0
