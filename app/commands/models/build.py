"""`handpilot models build`: make the ONNX models from the pinned MediaPipe wheel and check the manifest."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "build"
HELP = "build models/mediapipe/*.onnx from the mediapipe 0.10.21 wheel and check models/manifest.json"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--models-dir", type=Path, default=None, help="models folder (default: app.paths.models_dir())")
    parser.add_argument("--wheel", type=Path, default=None,
                        help="use this mediapipe 0.10.21 wheel (offline machines); its .tflite files must match the pins")
    parser.add_argument("--offline", action="store_true", help="never download; use the cached wheel")
    parser.add_argument("--force", action="store_true", help="rebuild even when the artifacts already match the manifest")
    parser.add_argument("--update-manifest", action="store_true",
                        help="write the manifest from this build (after an intended converter/calibration change)")
    parser.add_argument("--json", action="store_true", help="print the build result as JSON on stdout")


def _require_build_deps() -> None:
    """onnx and flatbuffers are build-time only (the board needs neither): name them if missing."""
    import importlib.util

    from app.errors import OptionalDependencyMissing

    for module, package in (("onnx", "onnx"), ("flatbuffers", "flatbuffers")):
        if importlib.util.find_spec(module) is None:
            raise OptionalDependencyMissing(package, "`handpilot models build`",
                                            "pip install 'handpilot[models]' (onnx, flatbuffers)")


def main(args: argparse.Namespace) -> int:
    import json

    from app.modelbuild import manifest as mf
    from app.modelbuild.build import build
    from app.paths import models_dir

    root = args.models_dir or models_dir()
    existing = mf.load_manifest(root)
    if existing is not None and not (args.force or args.update_manifest):
        status = mf.check_artifacts(root, existing)
        if all(s.ok for s in status):
            print(f"[models build] all {len(status)} artifacts in {root / mf.ARTIFACT_DIR} match the manifest "
                  "(use --force to rebuild)", file=sys.stderr)
            if args.json:
                print(json.dumps({"ok": True, "rebuilt": False, "artifacts": [s.as_dict() for s in status]}, indent=1))
            return 0
    _require_build_deps()
    report = build(root, wheel=args.wheel, offline=args.offline, update_manifest=args.update_manifest)
    for line in report.mismatches:
        print(f"[models build] MISMATCH {line}", file=sys.stderr)
    if report.mismatches:
        print("[models build] the built models differ from models/manifest.json; if the change is intended, "
              "rerun with --update-manifest and commit the manifest", file=sys.stderr)
    if args.json:
        print(json.dumps({"ok": report.ok, "rebuilt": True, "written": report.written,
                          "mismatches": report.mismatches, "manifest_written": report.manifest_written}, indent=1))
    return 0 if report.ok else 1
