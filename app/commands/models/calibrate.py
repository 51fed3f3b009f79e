"""`handpilot models calibrate`: re-measure the int8 calibration ranges (developers only; needs the photos)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "calibrate"
HELP = "re-measure int8 calibration ranges from the hand photos (dev only) into models/calibration/"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--models-dir", type=Path, default=None, help="models folder (default: app.paths.models_dir())")
    parser.add_argument("--data-dir", type=Path, default=None, help="shared data folder (default: $HANDPILOT_DATA)")
    parser.add_argument("--wheel", type=Path, default=None, help="use this mediapipe 0.10.21 wheel instead of PyPI")
    parser.add_argument("--offline", action="store_true", help="never download; use the cached wheel")
    parser.add_argument("--limit", type=int, default=None, help="use at most N crops (default: all)")


def main(args: argparse.Namespace) -> int:
    from app.modelbuild.calibrate import calibrate_models
    from app.paths import data_dir, models_dir

    root = args.models_dir or models_dir()
    paths = calibrate_models(root, args.data_dir or data_dir(), wheel=args.wheel, offline=args.offline,
                             limit=args.limit, progress=lambda s: print(f"[models calibrate] {s}", file=sys.stderr))
    for p in paths:
        print(p)
    print("calibration changed the int8 models: run `handpilot models build --update-manifest` and commit "
          "models/calibration/*.json with models/manifest.json", file=sys.stderr)
    return 0
