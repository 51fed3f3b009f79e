"""The reject path: low confidence, small margin, NONE, labels outside the vocabulary, tilted hands."""

from __future__ import annotations

import numpy as np
import pytest

from app.gestures.reject import RejectRule
from app.handmodel import pose_landmarks

LABELS = ("ONE", "TWO", "THUMBS_UP", "FIST", "NEW", "NONE")
RULE = RejectRule(("ONE", "TWO", "THUMBS_UP", "FIST"), min_confidence=0.7, min_margin=0.2, max_tilt_deg=60.0)
UPRIGHT = pose_landmarks("ONE")


def probs(**kw) -> np.ndarray:
    p = np.array([kw.get(label, 0.0) for label in LABELS])
    rest = 1.0 - p.sum()
    p[-1] += rest
    return p


def test_confident_upright_gesture_is_accepted_with_its_probability():
    label, conf, raw, reason = RULE.decide(probs(ONE=0.9), LABELS, UPRIGHT)
    assert (label, raw, reason) == ("ONE", "ONE", "") and conf == pytest.approx(0.9)


def test_low_top_probability_is_rejected():
    assert RULE.decide(probs(ONE=0.65, TWO=0.05), LABELS, UPRIGHT)[0::3] == ("NONE", "low_confidence")


def test_small_margin_is_rejected():
    rule = RejectRule(("ONE", "TWO"), min_confidence=0.5, min_margin=0.2)
    assert rule.decide(probs(ONE=0.58, TWO=0.40), LABELS, UPRIGHT)[0::3] == ("NONE", "small_margin")
    assert rule.decide(probs(ONE=0.61, TWO=0.39), LABELS, UPRIGHT)[0] == "ONE"
    assert rule.decide(probs(ONE=0.55, NONE=0.45), LABELS, UPRIGHT)[0::3] == ("NONE", "small_margin")


def test_none_class_and_labels_outside_the_vocabulary_never_fire():
    assert RULE.decide(probs(NONE=0.99), LABELS, UPRIGHT)[0::3] == ("NONE", "none_class")
    label, _, raw, reason = RULE.decide(probs(NEW=0.99), LABELS, UPRIGHT)
    assert (label, raw, reason) == ("NONE", "NEW", "not_in_vocabulary")


def test_non_finite_or_mismatched_probabilities_are_rejected():
    assert RULE.decide(np.full(6, np.nan), LABELS, UPRIGHT)[0] == "NONE"
    assert RULE.decide(np.ones(3) / 3, LABELS, UPRIGHT)[0] == "NONE"


@pytest.mark.parametrize("yaw,ok", [(0, True), (45, True), (-55, True), (75, False), (-120, False), (180, False)])
def test_orientation_gate_on_the_hand_axis(yaw, ok):
    lm = pose_landmarks("ONE", yaw_deg=yaw)
    assert (RULE.decide(probs(ONE=0.95), LABELS, lm)[0] == "ONE") is ok


def test_thumbs_up_is_gated_by_the_thumb_and_thumbs_down_rejected():
    up = pose_landmarks("THUMBS_UP")
    assert RULE.decide(probs(THUMBS_UP=0.95), LABELS, up)[0] == "THUMBS_UP"
    down = pose_landmarks("THUMBS_UP", yaw_deg=180)
    assert RULE.decide(probs(THUMBS_UP=0.95), LABELS, down)[0::3] == ("NONE", "orientation")


def test_orientation_free_gesture_counts_upside_down():
    rule = RejectRule(("FIST",), orientation_free=("FIST",))
    assert rule.decide(probs(FIST=0.95), LABELS, pose_landmarks("FIST", yaw_deg=170))[0] == "FIST"


def test_plausibility_gate_refuses_garbage_and_passes_every_real_looking_hand():
    from app.gestures.reject import max_bone_ratio
    from app.gestures.synth import project
    from app.handmodel import GESTURE_NAMES, random_shape

    rng = np.random.default_rng(4)
    for g in GESTURE_NAMES:
        for _ in range(10):
            lm = project(pose_landmarks(g, rng=rng, shape=random_shape(rng), roll_deg=rng.uniform(-40, 40),
                                        pitch_deg=rng.uniform(-20, 20), yaw_deg=rng.uniform(-60, 60)))
            assert max_bone_ratio(lm) < 0.9, g
    zeros = np.zeros((21, 3))
    assert RULE.decide(probs(ONE=0.99), LABELS, zeros)[0::3] == ("NONE", "implausible_hand")
    hand = pose_landmarks("FIVE")
    flung = hand.copy()
    flung[8] += np.array([0.3, -0.2, 0.0])  # one fingertip 36 cm off: a landmark model failure
    assert RULE.decide(probs(ONE=0.99), LABELS, flung)[0::3] == ("NONE", "implausible_hand")
    # (scrambled point order passes this length test; the classifier's garbage-trained NONE class
    # catches those, see test_gesture_stage)
    nan = hand.copy()
    nan[7, 1] = np.nan
    assert RULE.decide(probs(ONE=0.99), LABELS, nan)[0::3] == ("NONE", "implausible_hand")


def test_by_default_a_sideways_fist_does_not_count():
    from app.config.sections.gestures import GesturesConfig

    rule = RejectRule.from_config(GesturesConfig())
    assert rule.decide(probs(FIST=0.95), LABELS, pose_landmarks("FIST"))[0] == "FIST"
    assert rule.decide(probs(FIST=0.95), LABELS, pose_landmarks("FIST", yaw_deg=95))[0::3] == ("NONE", "orientation")
