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
    assert not (tmp_path / "out").exists()
