"""`handpilot eval glove DATA_DIR --json [--protocol loso|within|xsess] [--model PATH]`."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "glove"
HELP = "evaluate the glove cascade on a dataset folder (cross-validated, or a given model as is) and print JSON"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data_dir", type=Path, help="folder in the lu2023 layout (Subject*/session*/glove*_*.dat)")
    parser.add_argument("--protocol", choices=("loso", "within", "xsess"), default="loso",
                        help="loso: leave one subject out; xsess: leave one session out; within: trials split "
                             "5-fold within subjects (ignored with --model)")
    parser.add_argument("--model", type=Path, default=None,
                        help="evaluate this model folder on the data as is (no retraining)")
    parser.add_argument("--json", action="store_true", help="print the JSON result only")
    parser.add_argument("--png", type=Path, default=None, help="also write the confusion matrix as a PNG")


def main(args: argparse.Namespace) -> int:
    import sys
    import time

    from app.errors import HandPilotError
    from app.glove.evaluation import dumps, evaluate_offline, save_confusion_png

    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    if args.model is None:
        try:
            import sklearn  # noqa: F401
        except ImportError as exc:
            from app.errors import OptionalDependencyMissing

            raise OptionalDependencyMissing("scikit-learn", "cross-validated glove evaluation",
                                            "pip install 'handpilot[train]', or pass --model") from exc
    try:
        res = evaluate_offline(args.data_dir, args.protocol, model_dir=args.model, progress=progress)
    except FileNotFoundError as exc:
        raise HandPilotError(str(exc)) from exc
    if args.png:
        save_confusion_png(res, args.png, f"glove recognition ({res['protocol']}): {res['recognition_accuracy']:.4f}")
    if not args.json:
        print(f"recognition {res['recognition_accuracy']:.4f}, detection (balanced) "
              f"{res['detection_balanced_accuracy']:.4f}, window latency p50 {res['window_latency_ms_p50']} ms "
              f"({res['protocol']})", file=sys.stderr)
    print(dumps(res))
    return 0
