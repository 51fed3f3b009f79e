"""`handpilot train gestures` regenerates the model, its metrics and model card, deterministically."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main as cli_main
from app.gestures.classifier import GestureClassifier
from app.gestures.training import TrainOptions, fit_temperature, train

FAST = dict(synth_per_class=60, use_real=False, use_photos=False, max_iter=15, hidden=(32,))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("gm")
    return train(TrainOptions(out_dir=out, **FAST)), out


def test_training_writes_model_int8_metrics_card_and_confusion_png(trained):
    res, out = trained
    for name in ("gesture_classifier.onnx", "gesture_classifier_int8.onnx", "metrics.json", "MODEL_CARD.md",
                 "confusion_calibration.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    metrics = json.loads((out / "metrics.json").read_text())
    card = (out / "MODEL_CARD.md").read_text()
    # The card shows this run's numbers, not stale ones.
    assert str(metrics["temperature"]) in card
    acc = metrics["calibration_fp32"]["top1_accuracy"]
    assert f"{100 * acc:.2f} %" in card
    assert metrics["data"]["synthetic"]["n"] == 60 * 9 + 120 + 30  # + garbage NONE (per_class // 2)
    assert "heldout_photos_fp32" not in metrics  # photos disabled in this fast build
    assert "Not evaluated (photos disabled" in card


def test_trained_model_loads_and_learns_something(trained):
    res, out = trained
    clf = GestureClassifier(res.model_path)
    assert clf.labels == res.labels and clf.labels[-1] == "NONE"
    # Far better than chance (10 classes) even with this tiny budget.
    assert res.metrics["calibration_fp32"]["top1_accuracy"] > 0.5
    p = clf.predict(np.random.default_rng(0).normal(size=(21, 3)))
    assert p.shape == (len(clf.labels),) and p.sum() == pytest.approx(1.0, abs=1e-5)


def test_training_is_deterministic(trained, tmp_path):
    res, out = trained
    again = train(TrainOptions(out_dir=tmp_path, **FAST))
    assert (tmp_path / "metrics.json").read_text() == (out / "metrics.json").read_text()
    assert (tmp_path / "gesture_classifier.onnx").read_bytes() == (out / "gesture_classifier.onnx").read_bytes()


def test_temperature_scaling_recovers_a_known_temperature():
    rng = np.random.default_rng(0)
    true_logits = rng.normal(0, 2.0, (4000, 5))
    p = np.exp(true_logits) / np.exp(true_logits).sum(1, keepdims=True)
    y = np.array([rng.choice(5, p=row) for row in p])
    assert fit_temperature(true_logits * 3.0, y) == pytest.approx(3.0, rel=0.1)


def test_cli_train_with_operator_samples_adds_a_new_label(tmp_path):
    from app.handmodel import pose_landmarks

    rng = np.random.default_rng(3)
    d = tmp_path / "samples" / "WAVE"
    d.mkdir(parents=True)
    with (d / "take1.jsonl").open("w") as fh:
        for _ in range(60):
            lm = pose_landmarks("NONE_Y", rng=rng, noise_m=0.001)  # the operator's own "WAVE" pose
            fh.write(json.dumps({"t_s": 0.0, "label": "WAVE", "landmarks": lm.tolist()}) + "\n")
    out = tmp_path / "model"
    code = cli_main(["train", "gestures", "--out", str(out), "--add", str(tmp_path / "samples"), "--no-real",
                     "--no-photos", "--synth-per-class", "40", "--epochs", "10", "--hidden", "32"])
    assert code == 0
    clf = GestureClassifier(out / "gesture_classifier.onnx")
    assert "WAVE" in clf.labels and clf.labels[-1] == "NONE"
    assert "operator:samples" in json.loads((out / "metrics.json").read_text())["data"]


def test_threshold_sweep_scores_every_grid_point_and_picks_the_lowest_cost():
    import numpy as np

    from app.gestures.reject import RejectRule
    from app.gestures.training import COST_WEIGHT, THRESHOLD_GRID, operating_points

    labels = ("ONE", "NONE")
    rule = RejectRule(("ONE",))
    # ONE rows at p = 0.92, 0.85, 0.75, 0.65; NONE rows, one of which the model calls ONE at 0.85.
    p_one = np.array([0.92, 0.85, 0.75, 0.65, 0.1, 0.2, 0.85])
    probs = np.stack([p_one, 1 - p_one], axis=1)
    y = np.array([0, 0, 0, 0, 1, 1, 1])
    op = operating_points(rule, probs, y, labels)
    assert len(op["points"]) == len(THRESHOLD_GRID)
    for p in op["points"]:
        assert p["cost"] == pytest.approx((1 - p["accuracy"]) + COST_WEIGHT * p["accepted_but_wrong"]
                                          + COST_WEIGHT * p["false_activation"], abs=1e-5)
    best = min(p["cost"] for p in op["points"])
    picked = [p for p in op["points"] if (p["min_confidence"], p["min_margin"]) ==
              (op["picked"]["min_confidence"], op["picked"]["min_margin"])][0]
    assert picked["cost"] == best
    # 0.9 rejects the false ONE (p 0.85): FA 0, accuracy 1/4 → cost 0.75; 0.95 rejects all ONEs (cost 1)
    assert op["picked"]["min_confidence"] == 0.9


def test_negative_augmentation_copies_are_refused_before_any_work(tmp_path):
    import pytest

    from app.gestures.training import TrainOptions, train

    for field in ("real_copies", "photo_copies"):
        with pytest.raises(ValueError, match=field):
            train(TrainOptions(out_dir=tmp_path / "out", **{field: -1}))
    for folds in (-1, 1):                    # one fold would train on nothing it could score
        with pytest.raises(ValueError, match="photo_cv_folds"):
            train(TrainOptions(out_dir=tmp_path / "out", photo_cv_folds=folds))
    assert not (tmp_path / "out").exists()


def test_cli_recipe_switches_reach_the_training_options(tmp_path, monkeypatch):
    import app.gestures.training as training

    seen = []

    def fake_train(opts, progress):
        seen.append(opts)
        raise ValueError("stop here")       # the CLI turns it into a clear error, exit 2

    monkeypatch.setattr(training, "train", fake_train)
    base = ["train", "gestures", "--out", str(tmp_path / "m")]
    assert cli_main(base + ["--asl-exclude", "z,j", "--train-label-audit", "--no-none-cleaning",
                            "--photo-cv", "3"]) != 0
    assert cli_main(base) != 0
    assert cli_main(base + ["--asl-exclude", "Z7"]) != 0    # refused before training starts
    assert len(seen) == 2
    switched, default = seen
    assert switched.asl_excluded_letters == ("Z", "J") and switched.use_train_label_audit
    assert switched.clean_none_sources == () and switched.photo_cv_folds == 3
    assert default.asl_excluded_letters == () and not default.use_train_label_audit
    assert default.clean_none_sources == ("hand-gesture-yolov8",) and default.photo_cv_folds == 0


def test_photo_cross_validation_without_photos_is_reported_not_fatal(tmp_path):
    from app.gestures.training import TrainOptions, train

    empty = tmp_path / "data"
    empty.mkdir()
    res = train(TrainOptions(out_dir=tmp_path / "out", data_root=empty, photo_cv_folds=2,
                             **{**FAST, "use_photos": True}))
    assert "skipped" in res.metrics["photo_cv"]
    assert (tmp_path / "out" / "gesture_classifier.onnx").is_file()
    assert "Skipped in this build" in (tmp_path / "out" / "MODEL_CARD.md").read_text()
    plain = train(TrainOptions(out_dir=tmp_path / "plain", data_root=empty, **{**FAST, "use_photos": True}))
    # Cross-validating does not change the model: same ONNX bytes, options digest included.
    assert plain.model_path.read_bytes() == res.model_path.read_bytes()


def test_asl_ai_reader_maps_letters_and_can_leave_out_letters(tmp_path):
    import numpy as np

    from app.gestures.datasets import ASL_ASPECT, read_asl_ai

    rng = np.random.default_rng(3)
    for letter, n in (("A", 2), ("K", 3), ("Z", 4), ("V", 1)):
        d = tmp_path / "landmarks" / "asl-ai" / "raw_gestures" / letter
        d.mkdir(parents=True)
        for i in range(n):
            np.save(d / f"{i}.npy", rng.uniform(0.2, 0.8, 63))
    assert sorted(read_asl_ai(tmp_path).labels) == ["FIST", "FIST", "NONE", "NONE", "NONE", "NONE", "NONE", "NONE", "NONE", "TWO"]
    s = read_asl_ai(tmp_path, exclude=("Z",))
    assert len(s) == 6                                   # Z's 4 frames are not read at all
    assert sorted(s.labels) == ["FIST", "FIST", "NONE", "NONE", "NONE", "TWO"]
    assert not any(":Z:" in g for g in s.group)
    assert np.allclose(s.landmarks[:, 0], 0.0)           # wrist-relative
    raw = np.load(tmp_path / "landmarks" / "asl-ai" / "raw_gestures" / "A" / "0.npy").reshape(21, 3)
    assert np.allclose(s.landmarks[0, 1, 0], (raw[1, 0] - raw[0, 0]) * ASL_ASPECT)


def test_photo_cross_validation_never_scores_a_photo_with_a_model_that_saw_it(tmp_path, monkeypatch):
    import app.gestures.datasets as datasets
    import app.gestures.photos as photos
    import app.gestures.training as training
    from app.gestures.datasets import LandmarkSet, Photo
    from app.gestures.synth import synth_set
    from app.handmodel import pose_landmarks

    rng = np.random.default_rng(5)
    fake = []
    for i in range(12):
        label = ("FIVE", "ONE", "NONE")[i % 3]
        pose = "NONE_Y" if label == "NONE" else label
        lm = pose_landmarks(pose, rng=rng, palm_center_m=(0.0, 0.0, 0.5))
        px = np.column_stack([300 + 600 * lm[:, 0] / lm[:, 2], 240 + 600 * lm[:, 1] / lm[:, 2], 600 * (lm[:, 2] - lm[0, 2])])
        fake.append((Photo(tmp_path / f"p{i}.jpg", label, "sign-language-digits", "x", "train"), px))
    photo_rows = LandmarkSet(np.array([lm for _, lm in fake]), np.array([p.label for p, _ in fake], dtype=object),
                             np.full(len(fake), "photos:sign-language-digits", dtype=object),
                             np.array([f"photo:{p.source}:{p.path.name}" for p, _ in fake], dtype=object))
    labels = ("ONE", "FIVE", "NONE")
    data = LandmarkSet.concat([synth_set(list(labels), 40, 1), photo_rows])
    monkeypatch.setattr(datasets, "list_photos", lambda root, audited_splits=(): [p for p, _ in fake])
    monkeypatch.setattr(photos, "extract", lambda ph, **kw: [(p, lm) for p, lm in fake])
    seen: list[set] = []
    real_fit = training.fit_recipe

    def spy(d, opts, progress=lambda s: None):
        seen.append(set(d.group))
        return real_fit(d, opts, progress)

    monkeypatch.setattr(training, "fit_recipe", spy)
    opts = TrainOptions(out_dir=tmp_path, labels=labels, max_iter=5, hidden=(16,), data_root=tmp_path)
    res = training.photo_cross_validation(opts, 3, data=data)
    assert len(seen) == 3 and res["n_photos"] == 12 and res["all"]["n"] == 12
    import zlib
    for k, groups in enumerate(seen):
        fold = {f"photo:sign-language-digits:p{i}.jpg" for i in range(12) if zlib.crc32(f"p{i}.jpg".encode()) % 3 == k}
        assert fold and not (fold & groups)                      # the fold was out of its fit
        assert (set(photo_rows.group) - fold) <= groups          # every other photo was in
    assert res["all"]["cost"] == training.recipe_cost(res["all"])
    with pytest.raises(ValueError, match="at least 2 folds"):
        training.photo_cross_validation(opts, 1, data=data)
