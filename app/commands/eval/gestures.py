"""`handpilot eval gestures DIR --json`: perception + classifier + reject on labelled images."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "gestures"
HELP = "evaluate the camera gesture classifier on images in label folders (DIR/ONE/*.jpg, DIR/NONE/*.jpg ...)"

_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", nargs="?", type=Path, help="folder with one sub-folder of images per label")
    parser.add_argument("--shared-photos", action="store_true",
                        help="evaluate the shared photos (labels from SOURCES.md classes, see docs/gestures.md)")
    parser.add_argument("--split", choices=("heldout", "train", "all"), default="heldout",
                        help="with --shared-photos: which split (default: the held-out one, never trained on)")
    parser.add_argument("--by-source", action="store_true", help="with --shared-photos: add per-source metrics")
    parser.add_argument("--dataset-labels", action="store_true",
                        help="with --shared-photos: score against the sources' own labels, without the label audit "
                             "of the held-out Roboflow photos (app/data/yolov8_valid_label_audit.json)")
    parser.add_argument("--model", type=Path, default=None, help="classifier ONNX (default: gestures.model of the config)")
    parser.add_argument("--config", help="config YAML (thresholds, vocabulary, perception settings)")
    parser.add_argument("--cache", type=Path, default=None,
                        help="landmark cache folder (default: <models>/.cache/gestures)")
    parser.add_argument("--perception-models", default="", metavar="DIR",
                        help="folder holding mediapipe/*.onnx (default: perception.models_dir of the config)")
    parser.add_argument("--plot", type=Path, default=None, help="also write the confusion matrix PNG here")
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")


def _label_dir_photos(root: Path):
    from app.errors import HandPilotError
    from app.gestures.datasets import Photo

    if not root.is_dir():
        raise HandPilotError(f"{root} is not a folder")
    photos = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        for f in sorted(d.iterdir()):
            if f.suffix.lower() in _IMAGE_SUFFIXES:
                photos.append(Photo(f.resolve(), d.name.upper(), root.name, d.name, "eval"))
    if not photos:
        raise HandPilotError(f"no images in label sub-folders of {root} (expected e.g. {root}/ONE/*.jpg)")
    return photos


def _shared_photos(args: argparse.Namespace, model: Path, gcfg, pcfg, progress) -> dict:
    """The shared photos through the same evaluation the training command writes into metrics.json."""
    from app.errors import HandPilotError
    from app.gestures.photos import DATASET_LABELS, evaluate_photos

    progress(f"shared photos, split {args.split}; running perception (cached in {args.cache or 'models/.cache/gestures'})")
    try:
        res = evaluate_photos(model, split=args.split, cache_dir=args.cache, gcfg=gcfg, perception_cfg=pcfg,
                              progress=progress)
    except FileNotFoundError as exc:
        raise HandPilotError(f"{exc} (set HANDPILOT_DATA)") from exc
    headline = "all" + DATASET_LABELS if args.dataset_labels else "all"
    out = dict(res[headline])
    out["label_audit"] = ("off (dataset labels)" if args.dataset_labels
                          else f"applied ({res['label_audit']['file']}: {res['label_audit']['relabelled']} relabelled, "
                               f"{res['label_audit']['left_out_unclear']} left out)")
    if args.by_source:
        out["sources"] = {k: v for k, v in res.items() if isinstance(v, dict) and "n" in v and not k.startswith("all")}
    return out


def main(args: argparse.Namespace) -> int:
    import json
    import sys
    import time

    from app.config import load_config
    from app.errors import HandPilotError
    from app.gestures.classifier import resolve_model_path
    from app.gestures.evaluation import gesture_metrics, plot_confusion
    from app.gestures.photos import classify_landmarks, extract

    if (args.dir is None) == (not args.shared_photos):
        raise HandPilotError("give either DIR or --shared-photos")
    cfg = load_config(args.config)
    model = args.model or resolve_model_path(cfg.gestures.model)
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    import dataclasses

    pcfg = cfg.perception
    if args.perception_models:
        pcfg = dataclasses.replace(pcfg, models_dir=args.perception_models)
    if args.shared_photos:
        out = _shared_photos(args, model, cfg.gestures, pcfg, progress)
    else:
        photos = _label_dir_photos(args.dir)
        progress(f"{len(photos)} images; running perception (cached in {args.cache or 'models/.cache/gestures'})")
        unreadable: list = []
        res = extract(photos, cache_dir=args.cache, perception_cfg=pcfg, progress=progress, unreadable=unreadable)
        bad = {p.path for p in unreadable}
        res = [(p, lm) for p, lm in res if p.path not in bad]
        preds = classify_landmarks(model, [(p.label, lm) for p, lm in res], cfg.gestures)
        hand = [i for i in range(len(res)) if preds[i] is not None]
        out = gesture_metrics([res[i][0].label for i in hand], [preds[i] for i in hand],
                              no_hand=[res[i][0].label for i in range(len(res)) if preds[i] is None])
        # Files that are no decodable image are neither scored nor "no hand": listed on their own.
        out["unreadable"] = {"n": len(bad), "files": sorted(str(b) for b in bad)}
        if args.by_source:
            out["sources"] = {args.dir.name: dict(out)}
    if args.plot:
        plot_confusion(out["confusion"], args.plot, f"gestures on {args.dir or 'shared photos ' + args.split}")
        progress(f"wrote {args.plot}")
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        def pct(v):
            return "n/a" if v is None else f"{100 * v:.2f} %"
        print(f"images with a hand: {out['n']}   no hand: {out['no_hand']['n']}"
              + (f"   unreadable: {out['unreadable']['n']}" if out.get("unreadable", {}).get("n") else ""))
        print(f"accuracy {pct(out['accuracy'])}   accepted accuracy {pct(out['accepted_accuracy'])}   "
              f"reject rate {pct(out['reject_rate'])}   false activation {pct(out['false_activation_rate'])}")
        for label, r in out["per_class"].items():
            print(f"  {label:10s} n={r['n']:4d}  correct={r['correct']:4d}  accuracy={pct(r['accuracy'])}")
    return 0
