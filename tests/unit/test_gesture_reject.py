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


def test_by_default_only_the_speed_level_numbers_count_sideways():
    """THREE, FOUR, FIVE only complete ROCK→N speed sequences: they count at any tilt. ONE and TWO
    complete take-off and landing (a sideways index is someone pointing): they keep the gate."""
    from app.config.sections.gestures import GesturesConfig

    labels = ("ONE", "TWO", "THREE", "FOUR", "FIVE", "NONE")
    rule = RejectRule.from_config(GesturesConfig())
    for name in ("THREE", "FOUR", "FIVE"):
        p = np.array([0.95 if lab == name else 0.01 for lab in labels])
        assert rule.decide(p, labels, pose_landmarks(name, yaw_deg=95))[0] == name
    for name in ("ONE", "TWO"):
        p = np.array([0.95 if lab == name else 0.01 for lab in labels])
        assert rule.decide(p, labels, pose_landmarks(name))[0] == name
        assert rule.decide(p, labels, pose_landmarks(name, yaw_deg=95))[0::3] == ("NONE", "orientation")


def _fist_with_thumb_tip(where: str) -> np.ndarray:
    """The canonical fist with its thumb tip moved: 'e' = tucked in at the knuckle line on the ring
    side, far from the index (ASL E), 'o' = held out beyond the index side (O / digit 0)."""
    p = pose_landmarks("FIST")
    if where == "e":
        p[4] = 0.5 * (p[13] + p[17]) + 0.05 * (p[0] - p[9])
    elif where == "o":
        p[4] = p[5] + 1.5 * (p[5] - p[17])
    return p


def test_fist_shape_gate_passes_fists_and_refuses_e_and_o_shaped_closed_hands():
    from app.gestures.reject import fist_shape_ok
    from app.gestures.synth import project
    from app.handmodel import random_shape

    assert fist_shape_ok(pose_landmarks("FIST"))
    rng = np.random.default_rng(11)
    passed = []
    for _ in range(200):
        lm = project(pose_landmarks("FIST", rng=rng, shape=random_shape(rng), roll_deg=rng.uniform(-30, 30),
                                    pitch_deg=rng.uniform(-20, 20), yaw_deg=rng.uniform(-50, 50),
                                    handedness=("Right", "Left")[int(rng.integers(2))]))
        passed.append(fist_shape_ok(lm))
    assert np.mean(passed) >= 0.97
    for where in ("e", "o"):
        lm = _fist_with_thumb_tip(where)
        assert not fist_shape_ok(lm), where
        mirrored = lm * np.array([-1.0, 1.0, 1.0])  # a left hand: the gate works in the canonical frame
        assert not fist_shape_ok(mirrored), where
        assert not fist_shape_ok(project(lm)), where
    degenerate = np.zeros((21, 3))
    assert not fist_shape_ok(degenerate)


def test_fist_shape_gate_only_judges_fist_and_can_be_switched_off():
    lm = _fist_with_thumb_tip("e")
    assert RULE.decide(probs(FIST=0.95), LABELS, pose_landmarks("FIST"))[0] == "FIST"
    label, conf, raw, reason = RULE.decide(probs(FIST=0.95), LABELS, lm)
    assert (label, raw, reason) == ("NONE", "FIST", "fist_shape") and conf == pytest.approx(0.95)
    off = RejectRule(("ONE", "TWO", "THUMBS_UP", "FIST"), fist_shape_gate=False)
    assert off.decide(probs(FIST=0.95), LABELS, lm)[0] == "FIST"
    one = pose_landmarks("ONE")
    one[4] = lm[4] - lm[0] + one[0]  # same odd thumb on a ONE: not the FIST gate's business
    assert RULE.decide(probs(ONE=0.95), LABELS, one)[0] == "ONE"


def test_config_switches_the_fist_gate():
    from app.config.sections.gestures import GesturesConfig
    import dataclasses

    assert RejectRule.from_config(GesturesConfig()).fist_shape_gate is True
    assert RejectRule.from_config(dataclasses.replace(GesturesConfig(), fist_shape_gate=False)).fist_shape_gate is False
