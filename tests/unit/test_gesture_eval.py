"""`eval gestures` metric definitions, and the command on real photos (needs the perception models)."""

from __future__ import annotations

import json
import os

import pytest

from app.gestures.evaluation import gesture_metrics


def test_metric_definitions_count_rejections_as_wrong_and_report_no_hand_apart():
    true = ["ONE", "ONE", "ONE", "TWO", "NONE", "NONE", "NONE", "NONE"]
    pred = ["ONE", "NONE", "TWO", "TWO", "NONE", "NONE", "FIST", "NONE"]
    m = gesture_metrics(true, pred, no_hand=["ONE", "NONE"])
    assert set(m) == {"n", "accuracy", "accepted_accuracy", "reject_rate", "false_activation_rate", "per_class",
                      "confusion", "no_hand"}
    assert m["n"] == 8
    assert m["accuracy"] == pytest.approx(2 / 4)          # the rejected ONE counts as wrong
    assert m["accepted_accuracy"] == pytest.approx(2 / 3)  # ONE, TWO right; TWO-for-ONE wrong
    assert m["reject_rate"] == pytest.approx(1 / 4)
    assert m["false_activation_rate"] == pytest.approx(1 / 4)
    assert m["per_class"]["ONE"] == {"n": 3, "correct": 1, "accuracy": pytest.approx(1 / 3), "rejected": 1,
                                     "wrong_accepted": 1}
    assert m["per_class"]["NONE"]["false_activations"] == 1
    assert m["confusion"]["ONE"] == {"NONE": 1, "ONE": 1, "TWO": 1}
    assert m["no_hand"] == {"n": 2, "per_class": {"NONE": 1, "ONE": 1}}


def test_empty_sets_give_null_rates_not_division_errors():
    m = gesture_metrics([], [])
    assert m["n"] == 0 and m["accuracy"] is None and m["false_activation_rate"] is None


@pytest.mark.needs_models
@pytest.mark.needs_data
def test_eval_command_on_label_folders_of_real_photos(tmp_path, capsys):
    from app.cli import main as cli_main
    from app.errors import ModelError
    from app.perception.pipeline import model_paths
    from app.config import AppConfig
    from tests.conftest import require_data

    digits = require_data("photos", "sign-language-digits")
    try:
        model_paths(AppConfig().perception)
    except ModelError as exc:
        pytest.skip(f"perception models not built: {exc}")
    for cls, label in (("5", "FIVE"), ("0", "NONE")):
        d = tmp_path / "set" / label
        d.mkdir(parents=True)
        for f in sorted((digits / cls).iterdir())[:4]:
            os.symlink(f, d / f.name)
    code = cli_main(["eval", "gestures", str(tmp_path / "set"), "--json", "--cache", str(tmp_path / "cache")])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] + out["no_hand"]["n"] == 8
    assert set(out["per_class"]) <= {"FIVE", "NONE"}



@pytest.mark.needs_models
def test_eval_command_lists_unreadable_images_apart_from_no_hand(tmp_path, capsys):
    import numpy as np

    import cv2
    from app.cli import main as cli_main
    from app.config import AppConfig
    from app.errors import ModelError
    from app.perception.pipeline import model_paths

    try:
        model_paths(AppConfig().perception)
    except ModelError as exc:
        pytest.skip(f"perception models not built: {exc}")
    (tmp_path / "set" / "ONE").mkdir(parents=True)
    (tmp_path / "set" / "NONE").mkdir(parents=True)
    (tmp_path / "set" / "ONE" / "truncated.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    (tmp_path / "set" / "ONE" / "empty.jpg").write_bytes(b"")
    cv2.imwrite(str(tmp_path / "set" / "NONE" / "black.png"), np.zeros((64, 64, 3), np.uint8))
    args = ["eval", "gestures", str(tmp_path / "set"), "--json", "--cache", str(tmp_path / "cache")]
    for _ in range(2):                        # the second run must not take them from the cache
        assert cli_main(args) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["unreadable"]["n"] == 2 and all("ONE" in f for f in out["unreadable"]["files"])
        assert out["no_hand"] == {"n": 1, "per_class": {"NONE": 1}} and out["n"] == 0


def test_landmark_cache_round_trips_and_keys_on_photo_and_model_content(tmp_path):
    import numpy as np

    from app.config import AppConfig
    from app.gestures.photos import LandmarkCache, _key

    cache = LandmarkCache(tmp_path)
    lm = np.arange(63, dtype=float).reshape(21, 3) / 7
    cache.put("a", lm, "Right")
    cache.put("b", None, "")
    cache.save()
    again = LandmarkCache(tmp_path)
    assert np.allclose(again.get("a")["landmarks"], lm, atol=1e-3) and again.get("b")["landmarks"] is None
    photo = tmp_path / "p.jpg"
    photo.write_bytes(b"x")
    pcfg = AppConfig().perception
    assert _key(photo, pcfg, "m1") != _key(photo, pcfg, "m2")      # rebuilt perception models
    k = _key(photo, pcfg, "m1")
    photo.write_bytes(b"xy")
    assert _key(photo, pcfg, "m1") != k                              # a changed photo
    import os
    import shutil

    copy = tmp_path / "elsewhere" / "p.jpg"                          # same bytes, other folder, other mtime
    copy.parent.mkdir()
    shutil.copyfile(photo, copy)
    os.utime(copy, (1, 1))
    assert _key(copy, pcfg, "m1") == _key(photo, pcfg, "m1")


def test_shared_photo_labels_follow_the_documented_mapping_and_split():
    from app.gestures.datasets import list_photos
    from tests.conftest import require_data

    root = require_data("photos").parent
    photos = list_photos(root)
    by = {}
    for p in photos:
        by.setdefault((p.source, p.cls), set()).add(p.label)
    assert by[("sign-language-digits", "6")] == {"THREE"} and by[("sign-language-digits", "0")] == {"NONE"}
    assert by[("asl-letters", "F")] == {"OK"} and by[("asl-letters", "K")] == {"NONE"}
    yolo = [p for p in photos if p.source == "hand-gesture-yolov8"]
    assert {p.split for p in yolo if "/valid/" in str(p.path)} == {"heldout"}
    assert {p.split for p in yolo if "/train/" in str(p.path)} == {"train"}
    assert {p.split for p in photos if p.source == "asl-letters"} == {"heldout"}
    digits = [p for p in photos if p.source == "sign-language-digits"]
    assert 0.4 < sum(p.split == "heldout" for p in digits) / len(digits) < 0.6


def _yolo_tree(root, files):
    for split, name, cls in files:
        (root / "photos" / "hand-gesture-yolov8" / split / "images").mkdir(parents=True, exist_ok=True)
        (root / "photos" / "hand-gesture-yolov8" / split / "labels").mkdir(parents=True, exist_ok=True)
        (root / "photos" / "hand-gesture-yolov8" / split / "images" / name).write_bytes(b"jpg")
        stem = name.rsplit(".", 1)[0]
        (root / "photos" / "hand-gesture-yolov8" / split / "labels" / f"{stem}.txt").write_text(f"{cls} 0.5 0.5 0.4 0.4\n")


def test_label_audit_relabels_and_leaves_out_the_audited_split_only(tmp_path, monkeypatch):
    import json

    from app.gestures import datasets

    audit = tmp_path / "audit.json"
    audit.write_text(json.dumps({"photos": {"fist.jpg": {"dataset_class": "five", "audited": "FIST"},
                                            "blur.jpg": {"dataset_class": "five", "audited": "UNCLEAR"},
                                            "same.jpg": {"dataset_class": "five", "audited": "FIVE"}}}))
    train_audit = tmp_path / "train_audit.json"
    train_audit.write_text(json.dumps({"photos": {"fist.jpg": {"dataset_class": "five", "audited": "NONE"}}}))
    monkeypatch.setattr(datasets, "LABEL_AUDIT_FILES", {"valid": audit, "train": train_audit})
    _yolo_tree(tmp_path, [("valid", "fist.jpg", 0), ("valid", "blur.jpg", 0), ("valid", "same.jpg", 0),
                          ("valid", "ok.jpg", 2), ("train", "fist.jpg", 0)])
    got = {(p.split, p.path.name): (p.label, p.dataset_label) for p in datasets.list_photos(tmp_path)}
    assert got == {("heldout", "fist.jpg"): ("FIST", "FIVE"), ("heldout", "same.jpg"): ("FIVE", ""),
                   ("heldout", "ok.jpg"): ("ONE", ""), ("train", "fist.jpg"): ("FIVE", "")}
    raw = {(p.split, p.path.name): p.label for p in datasets.list_photos(tmp_path, audited_splits=())}
    assert raw[("heldout", "fist.jpg")] == "FIVE" and raw[("heldout", "blur.jpg")] == "FIVE" and len(raw) == 5
    both = {(p.split, p.path.name): p.label for p in datasets.list_photos(tmp_path, audited_splits=("valid", "train"))}
    assert both[("train", "fist.jpg")] == "NONE" and both[("heldout", "fist.jpg")] == "FIST"


def test_a_corrupt_label_audit_is_a_clear_error(tmp_path):
    from app.errors import HandPilotError
    from app.gestures.datasets import load_label_audit

    for text in ("{not json", '{"photos": {"a.jpg": {"dataset_class": "five"}}}', '["photos"]'):
        bad = tmp_path / "audit.json"
        bad.write_text(text)
        with pytest.raises(HandPilotError, match="label audit"):
            load_label_audit(bad)
    with pytest.raises(HandPilotError, match="unreadable"):
        load_label_audit(tmp_path / "missing.json")


def test_committed_label_audits_name_real_photos_of_their_split_with_known_labels():
    from app.gestures.datasets import LABEL_AUDIT_FILES, UNCLEAR, load_label_audit
    from app.gestures.training import DEFAULT_LABELS
    from tests.conftest import require_data

    root = require_data("photos")
    for split, path in LABEL_AUDIT_FILES.items():
        audit = load_label_audit(path)
        assert audit and set(audit.values()) <= set(DEFAULT_LABELS) | {UNCLEAR}
        names = {p.name for p in (root / "hand-gesture-yolov8" / split / "images").iterdir()}
        assert set(audit) <= names, split


def test_yolo_box_matched_rule_checks_the_found_hand_against_the_source_box(tmp_path):
    import cv2
    import numpy as np

    from app.gestures.datasets import Photo
    from app.gestures.photos import yolo_box_matched

    img_dir, lab_dir = tmp_path / "valid" / "images", tmp_path / "valid" / "labels"
    img_dir.mkdir(parents=True)
    lab_dir.mkdir(parents=True)
    img = img_dir / "a.jpg"
    cv2.imwrite(str(img), np.zeros((100, 200, 3), np.uint8))
    (lab_dir / "a.txt").write_text("0 0.5 0.5 0.4 0.6\n")   # box x 60..140, y 20..80 px
    ph = Photo(img, "FIVE", "hand-gesture-yolov8", "0", "heldout")
    inside = np.zeros((21, 3))
    inside[:, 0] = np.linspace(70, 130, 21)
    inside[:, 1] = np.linspace(25, 75, 21)
    assert yolo_box_matched(ph, inside)
    elsewhere = inside.copy()
    elsewhere[:, 0] -= 65   # centre at x 35: outside the box
    assert not yolo_box_matched(ph, elsewhere)
    tiny = np.zeros((21, 3))
    tiny[:, 0] = np.linspace(99, 101, 21)   # centre inside but IoU ~0
    tiny[:, 1] = np.linspace(49, 51, 21)
    assert not yolo_box_matched(ph, tiny)
    assert not yolo_box_matched(ph, None)
    import dataclasses

    assert not yolo_box_matched(dataclasses.replace(ph, source="asl-letters"), inside)
    (lab_dir / "a.txt").unlink()
    assert not yolo_box_matched(ph, inside)


def test_model_identity_follows_model_content_not_mtime(tmp_path, monkeypatch):
    import os

    import app.perception.pipeline as pipeline
    from app.config import AppConfig
    from app.gestures.photos import _models_identity

    model = tmp_path / "hand_landmark_full.onnx"
    model.write_bytes(b"weights-1")
    monkeypatch.setattr(pipeline, "model_paths", lambda pcfg: [model])
    pcfg = AppConfig().perception
    first = _models_identity(pcfg)
    os.utime(model, (5, 5))                      # a byte-identical rebuild
    assert _models_identity(pcfg) == first
    model.write_bytes(b"weights-2")              # other weights
    assert _models_identity(pcfg) != first
