"""`handpilot train gestures [--add DIR ...]`: rebuild the camera gesture classifier and its model card."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "gestures"
HELP = "train the camera gesture classifier (deterministic) and regenerate its model card and metrics"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: <models>/gestures, the one the app loads)")
    parser.add_argument("--add", type=Path, action="append", default=[], metavar="DIR",
                        help="operator samples (<DIR>/<LABEL>/*.jsonl from `handpilot gestures record`); "
                             "labels not in the vocabulary become new classes; repeatable")
    parser.add_argument("--data", type=Path, default=None, help="third-party data folder (default: app.paths.data_dir())")
    parser.add_argument("--seed", type=int, default=20261212)
    parser.add_argument("--synth-per-class", type=int, default=2500, help="synthetic samples per class")
    parser.add_argument("--epochs", type=int, default=60)
    parser.add_argument("--hidden", default="128,64", help="hidden layer sizes, comma separated")
    parser.add_argument("--photo-copies", type=int, default=None,
                        help="augmented copies of every training photo (default: TrainOptions.photo_copies)")
    parser.add_argument("--photo-cv", type=int, default=0, metavar="K",
                        help="also cross-validate the recipe on the training-split photos in K folds (K more fits; "
                             "metrics.json 'photo_cv')")
    parser.add_argument("--asl-exclude", default="", metavar="LETTERS",
                        help="asl-ai letters not to train on, e.g. Z (recipe experiments; docs/gestures.md)")
    parser.add_argument("--train-label-audit", action="store_true",
                        help="train on the audited Roboflow train/ labels (app/data/yolov8_train_label_audit.json)")
    parser.add_argument("--no-none-cleaning", action="store_true",
                        help="do not drop Roboflow training photos that the teacher confidently calls NONE")
    parser.add_argument("--no-real", action="store_true", help="do not use the real landmark datasets")
    parser.add_argument("--no-photos", action="store_true",
                        help="do not run perception on the shared photos (training split and held-out evaluation)")
    parser.add_argument("--cache", type=Path, default=None, help="landmark cache folder (default: <models>/.cache/gestures)")
    parser.add_argument("--perception-models", default="", metavar="DIR",
                        help="folder holding mediapipe/*.onnx for the photo landmarks (default: the app's models folder)")


def _letters(text: str) -> tuple[str, ...]:
    """--asl-exclude "Z", "z,j" or "Z J" → ("Z", "J"); anything but letters A–Z is refused."""
    from app.errors import HandPilotError

    letters = tuple(c for c in text.upper() if c not in ", ")
    bad = [c for c in letters if not ("A" <= c <= "Z")]
    if bad:
        raise HandPilotError(f"--asl-exclude: ASL letters A-Z only, got {text!r}")
    return letters


def main(args: argparse.Namespace) -> int:
    import sys
    import time

    from app.errors import HandPilotError
    from app.gestures.datasets import read_sample_dir
    from app.gestures.training import DEFAULT_LABELS, TrainOptions, train
    from app.paths import models_dir

    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    labels = list(DEFAULT_LABELS)
    for d in args.add:
        for label in sorted(set(read_sample_dir(d).labels)):
            if label not in labels:
                labels.insert(len(labels) - 1, label)  # NONE stays last
                progress(f"new label {label} from {d}")
    try:
        hidden = tuple(int(v) for v in args.hidden.split(",") if v.strip())
    except ValueError as exc:
        raise HandPilotError(f"--hidden: expected comma-separated integers, got {args.hidden!r}") from exc
    out = args.out or (models_dir() / "gestures")
    opts = TrainOptions(out_dir=out, data_root=args.data, seed=args.seed, synth_per_class=args.synth_per_class,
                        hidden=hidden, max_iter=args.epochs, use_real=not args.no_real, use_photos=not args.no_photos,
                        add_dirs=tuple(args.add), labels=tuple(labels), cache_dir=args.cache,
                        perception_models_dir=args.perception_models, photo_cv_folds=args.photo_cv,
                        asl_excluded_letters=_letters(args.asl_exclude),
                        use_train_label_audit=args.train_label_audit,
                        **({"clean_none_sources": ()} if args.no_none_cleaning else {}),
                        **({} if args.photo_copies is None else {"photo_copies": args.photo_copies}))
    try:
        res = train(opts, progress)
    except ValueError as exc:
        raise HandPilotError(str(exc)) from exc
    m = res.metrics
    progress(f"wrote {res.model_path}, {res.int8_path}, metrics.json, MODEL_CARD.md in {out}")
    held = m.get("heldout_photos_fp32", {}).get("all")
    if held:
        progress(f"held-out photos: n={held['n']} accuracy={held['accuracy']} accepted_accuracy={held['accepted_accuracy']} "
                 f"false_activation_rate={held['false_activation_rate']} no_hand={held['no_hand']['n']}")
    progress(f"training took {time.perf_counter() - t0:.1f} s")
    return 0
