"""Landmarks of labelled photos through our own perception stage, cached; photo evaluation.

The perception stage (app.perception.pipeline) runs in static-image mode, one hand per photo.
Results are cached in models/.cache/gestures/ (gitignored) keyed by the photo's content and by
the perception model files' content and settings, so re-training and re-evaluating do not re-run
the detector.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from app.digest import sha256_file
from app.gestures.datasets import LandmarkSet, Photo, list_photos

NONE = "NONE"


def default_cache_dir() -> Path:
    from app.paths import models_dir

    return models_dir() / ".cache" / "gestures"


def _perception_config(base=None):
    """The app's perception settings (or `base`), in static-image mode with one hand per photo."""
    if base is None:
        from app.config import AppConfig

        base = AppConfig().perception
    return dataclasses.replace(base, static_image_mode=True, max_hands=1)


def _models_identity(pcfg) -> str:
    """Which perception model files produce the landmarks: their content, so a rebuilt model with
    other weights invalidates the cache while a byte-identical rebuild (`models build` is
    deterministic) does not."""
    try:
        from app.perception.pipeline import model_paths

        return "|".join(f"{p.name}:{sha256_file(p)}" for p in model_paths(pcfg))
    except Exception:  # missing models: extraction will fail later with the clear ModelError
        return "missing"


def _key(path: Path, pcfg, models_id: str) -> str:
    # The photo's bytes, not its path or mtime: a fresh checkout of the data (new mtimes) or the
    # data in another folder (HANDPILOT_DATA) reuses the landmarks; a changed photo does not.
    text = (f"{sha256_file(path)}|{pcfg.model}|{pcfg.precision}|"
            f"{pcfg.palm_min_score}|{pcfg.presence_threshold}|{models_id}")
    return hashlib.sha1(text.encode()).hexdigest()


class LandmarkCache:
    """path-key → (21, 3) landmarks px (NaN rows = no hand) and the hand's handedness."""

    def __init__(self, cache_dir: Path | None) -> None:
        self.dir = Path(cache_dir) if cache_dir else default_cache_dir()
        self.file = self.dir / "photo_landmarks.json"
        self.entries: dict[str, dict] = {}
        if self.file.is_file():
            try:
                self.entries = json.loads(self.file.read_text())
            except ValueError:
                self.entries = {}
        self.dirty = False

    def get(self, key: str):
        return self.entries.get(key)

    def put(self, key: str, landmarks: np.ndarray | None, handedness: str) -> None:
        self.entries[key] = {"landmarks": None if landmarks is None else np.round(landmarks, 3).tolist(),
                             "handedness": handedness}
        self.dirty = True

    def save(self) -> None:
        if self.dirty:
            self.dir.mkdir(parents=True, exist_ok=True)
            tmp = self.file.with_suffix(".tmp")
            tmp.write_text(json.dumps(self.entries))
            tmp.replace(self.file)
            self.dirty = False


def extract(photos: Iterable[Photo], *, cache_dir: Path | None = None, perception_cfg=None,
            progress: Callable[[str], None] = lambda s: None,
            unreadable: list[Photo] | None = None) -> list[tuple[Photo, np.ndarray | None]]:
    """(photo, (21, 3) landmarks in pixels with relative z, or None when no hand was found or the
    file is no decodable image); the latter are also appended to `unreadable` when it is given."""
    import cv2

    photos = list(photos)
    pcfg = _perception_config(perception_cfg)
    cache = LandmarkCache(cache_dir)
    perception = None
    out: list[tuple[Photo, np.ndarray | None]] = []
    todo = 0
    models_id = _models_identity(pcfg)
    for i, ph in enumerate(photos):
        key = _key(ph.path, pcfg, models_id)
        hit = cache.get(key)
        if hit is None:
            if perception is None:
                from app.perception.pipeline import build_perception

                perception = build_perception(pcfg)  # ModelError when the models are not built
            from app.messages import Frame

            img = cv2.imread(str(ph.path), cv2.IMREAD_COLOR)
            if img is None:
                # Not an image OpenCV can decode (truncated, empty, another format): no landmarks, not
                # cached (a repaired file is read again), and named so it is not mistaken for "no hand".
                progress(f"unreadable image {ph.path}: skipped")
                if unreadable is not None:
                    unreadable.append(ph)
                out.append((ph, None))
                continue
            obs = perception.process(Frame(t_s=0.0, index=i, color_bgr=img))
            hand = obs.operator
            lm = None if hand is None or hand.landmarks_px is None else np.asarray(hand.landmarks_px, float)
            cache.put(key, lm, hand.handedness if hand is not None else "")
            hit = cache.get(key)
            todo += 1
            if todo % 100 == 0:
                progress(f"perception on photos: {todo} new ({i + 1}/{len(photos)})")
                cache.save()
        lm = None if hit["landmarks"] is None else np.asarray(hit["landmarks"], dtype=np.float64)
        out.append((ph, lm))
    cache.save()
    return out


def photo_landmarks(root: Path, *, split: str, cache_dir: Path | None = None, perception_cfg=None,
                    progress: Callable[[str], None] = lambda s: None,
                    audited_splits: tuple[str, ...] = ("valid",)) -> tuple[LandmarkSet, dict]:
    """Training samples from the photos of one split (hands only) and a provenance summary."""
    photos = [p for p in list_photos(root, audited_splits=audited_splits) if p.split == split]
    res = extract(photos, cache_dir=cache_dir, perception_cfg=perception_cfg, progress=progress)
    lms = [lm for _, lm in res if lm is not None]
    kept = [ph for ph, lm in res if lm is not None]
    n = len(kept)
    s = LandmarkSet(np.array(lms).reshape(n, 21, 3), np.array([p.label for p in kept], dtype=object),
                    np.array([f"photos:{p.source}" for p in kept], dtype=object),
                    np.array([f"photo:{p.source}:{p.path.name}" for p in kept], dtype=object))
    info = {"n": n, "no_hand": len(res) - n, "split": split,
            "per_source": {src: sum(1 for p in kept if p.source == src) for src in sorted({p.source for p in photos})}}
    return s, info


def classify_landmarks(model_path: Path, items: list[tuple[str, np.ndarray | None]], gcfg=None) -> list[str | None]:
    """Full camera decision (features → classifier → reject incl. orientation) per item; None = no hand."""
    from app.config.sections.gestures import GesturesConfig
    from app.gestures.classifier import GestureClassifier
    from app.gestures.reject import RejectRule

    gcfg = gcfg or GesturesConfig()
    clf = GestureClassifier(model_path, use_z=gcfg.use_depth)
    rule = RejectRule.from_config(gcfg)
    out: list[str | None] = []
    for _, lm in items:
        if lm is None:
            out.append(None)
            continue
        label, _, _, _ = rule.decide(clf.predict(lm), clf.labels, lm)
        out.append(label)
    return out


def yolo_box_matched(photo: Photo, landmarks: np.ndarray | None) -> bool:
    """The Roboflow "box-matched" rule (docs/gestures.md): the hand our perception found is the
    labelled one — the centre of its landmark box lies inside the source box and the boxes overlap
    with IoU ≥ 0.25. Uses neither the label nor the prediction. False when anything is missing."""
    import cv2

    if landmarks is None or photo.source != "hand-gesture-yolov8":
        return False
    lab = photo.path.parent.parent / "labels" / (photo.path.stem + ".txt")
    try:
        rows = [line.split() for line in lab.read_text().splitlines() if line.strip()]
        img = cv2.imread(str(photo.path), cv2.IMREAD_UNCHANGED)
    except OSError:
        return False
    if len(rows) != 1 or img is None:
        return False
    h, w = img.shape[:2]
    cx, cy, bw, bh = (float(v) for v in rows[0][1:5])
    bx0, by0, bx1, by1 = (cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h
    xy = np.asarray(landmarks, dtype=np.float64)[:, :2]
    if not np.isfinite(xy).all():
        return False
    lx0, ly0 = xy.min(axis=0)
    lx1, ly1 = xy.max(axis=0)
    mx, my = (lx0 + lx1) / 2, (ly0 + ly1) / 2
    if not (bx0 <= mx <= bx1 and by0 <= my <= by1):
        return False
    iw = max(0.0, min(bx1, lx1) - max(bx0, lx0))
    ih = max(0.0, min(by1, ly1) - max(by0, ly0))
    inter = iw * ih
    union = (bx1 - bx0) * (by1 - by0) + (lx1 - lx0) * (ly1 - ly0) - inter
    return union > 0 and inter / union >= 0.25


BOX_MATCHED = "hand-gesture-yolov8 (box-matched)"
DATASET_LABELS = " (dataset labels)"  # suffix of the entries scored against the sources' own labels


def evaluate_photos(model_path: Path, *, root: Path | None = None, split: str = "heldout",
                    cache_dir: Path | None = None, gcfg=None, perception_cfg=None,
                    progress: Callable[[str], None] = lambda s: None) -> dict:
    """Metrics on the shared photos of `split` ("heldout", "train" or "all"), overall ("all") and per photo source, with the
    audited labels (datasets.load_label_audit); "all (dataset labels)" and
    "hand-gesture-yolov8 (dataset labels)" score the same predictions against the original labels."""
    from app.gestures.evaluation import gesture_metrics
    from app.paths import data_dir

    root = root or data_dir()
    raw = [p for p in list_photos(root, audited_splits=()) if split in ("all", p.split)]
    if not raw:
        raise FileNotFoundError(f"no photos found under {root / 'photos'}")
    audited = {p.path: p for p in list_photos(root) if split in ("all", p.split)}
    res = extract(raw, cache_dir=cache_dir, perception_cfg=perception_cfg, progress=progress)
    preds = classify_landmarks(model_path, [(p.label, lm) for p, lm in res], gcfg)

    def metrics(idx: list[int], labels: list[str]) -> dict:
        hand = [k for k, i in enumerate(idx) if preds[i] is not None]
        return gesture_metrics([labels[k] for k in hand], [preds[idx[k]] for k in hand],  # type: ignore[misc]
                               no_hand=[labels[k] for k, i in enumerate(idx) if preds[i] is None])

    out: dict = {}
    for src in [None] + sorted({p.source for p in raw}):
        idx = [i for i, (p, _) in enumerate(res) if (src is None or p.source == src) and p.path in audited]
        out["all" if src is None else src] = metrics(idx, [audited[res[i][0].path].label for i in idx])
    for src in (None, "hand-gesture-yolov8"):
        idx = [i for i, (p, _) in enumerate(res) if src is None or p.source == src]
        if idx:
            out[("all" if src is None else src) + DATASET_LABELS] = metrics(idx, [res[i][0].label for i in idx])
    matched = [i for i, (p, lm) in enumerate(res) if p.path in audited and yolo_box_matched(p, lm)]
    if matched:  # a subset with its own rule
        out[BOX_MATCHED] = metrics(matched, [audited[res[i][0].path].label for i in matched])
    changed = [p for p in audited.values() if p.dataset_label]
    out["label_audit"] = {"relabelled": len(changed), "left_out_unclear": len(raw) - len(audited),
                          "file": "app/data/yolov8_valid_label_audit.json"}
    out["split"] = split
    return out
