"""models/manifest.json: what each built artifact must hash to, and where it came from.

The manifest is committed; the artifacts are not (third-party models). `handpilot models build`
recreates them and compares; `check_artifacts` lets `handpilot doctor` (or the perception
runtime at start-up) confirm that the files on disk are the ones this checkout was tested with.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.errors import ModelError
from app.modelbuild.source import sha256_file

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = 1
ARTIFACT_DIR = "mediapipe"  # artifacts live in <models_root>/mediapipe/


def manifest_path(models_root: Path) -> Path:
    return models_root / MANIFEST_NAME


def dumps(manifest: dict[str, Any]) -> str:
    """Canonical text (sorted keys, fixed indent), so the same content is the same bytes."""
    return json.dumps(manifest, indent=1, sort_keys=True) + "\n"


def load_manifest(models_root: Path) -> dict[str, Any] | None:
    path = manifest_path(models_root)
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ModelError(f"{path} is unreadable: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT or not isinstance(doc.get("artifacts"), dict):
        raise ModelError(f"{path}: not a format-{MANIFEST_FORMAT} HandPilot model manifest")
    return doc


@dataclass(frozen=True)
class ArtifactStatus:
    file: str
    ok: bool
    reason: str  # "ok", "missing", "sha256 mismatch (...)", ...

    def as_dict(self) -> dict[str, Any]:
        return {"file": self.file, "ok": self.ok, "reason": self.reason}


def check_artifacts(models_root: Path, manifest: dict[str, Any] | None = None) -> list[ArtifactStatus]:
    """Compare every artifact the manifest lists with the file on disk (size, then sha256)."""
    manifest = manifest if manifest is not None else load_manifest(models_root)
    if manifest is None:
        raise ModelError(f"no model manifest at {manifest_path(models_root)}")
    out = []
    for name, entry in sorted(manifest["artifacts"].items()):
        path = models_root / ARTIFACT_DIR / name
        if not path.is_file():
            out.append(ArtifactStatus(name, False, "missing (run `handpilot models build`)"))
            continue
        size = path.stat().st_size
        if size != entry.get("size_bytes"):
            out.append(ArtifactStatus(name, False, f"size {size} bytes, manifest says {entry.get('size_bytes')}"))
            continue
        digest = sha256_file(path)
        if digest != entry.get("sha256"):
            out.append(ArtifactStatus(name, False, f"sha256 {digest[:12]}… differs from the manifest's "
                                                   f"{str(entry.get('sha256'))[:12]}… (modified or built differently)"))
            continue
        out.append(ArtifactStatus(name, True, "ok"))
    return out
