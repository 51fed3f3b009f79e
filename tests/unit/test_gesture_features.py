"""Gesture features do not depend on where the hand is, how big it looks, its in-plane rotation,
or whether it is a left or right hand."""

from __future__ import annotations

import numpy as np
import pytest

from app.gestures.features import FEATURE_DIM, canonical_2d, features, in_plane_angle_deg
from app.gestures.synth import project
from app.handmodel import GESTURE_NAMES, pose_landmarks, random_shape


def _rot2d(p: np.ndarray, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    out = p.copy()
    out[:, :2] = p[:, :2] @ np.array([[c, -s], [s, c]]).T
    return out


@pytest.fixture(scope="module")
def hands():
    rng = np.random.default_rng(7)
    out = []
    for g in GESTURE_NAMES:
        p = pose_landmarks(g, rng=rng, shape=random_shape(rng), roll_deg=rng.uniform(-20, 20),
                           pitch_deg=rng.uniform(-20, 20), yaw_deg=rng.uniform(-30, 30))
        out.append(project(p))
    return out


def test_feature_vector_has_the_documented_size_and_is_finite(hands):
    for h in hands:
        f = features(h)
        assert f.shape == (FEATURE_DIM,) and f.dtype == np.float32 and np.isfinite(f).all()
        assert f[-1] == 1.0  # z present


def test_translation_and_scale_do_not_change_features(hands):
    for h in hands:
        f = features(h)
        moved = h * 2.7 + np.array([130.0, -55.0, 4.0])
        assert np.allclose(features(moved), f, atol=1e-5)


@pytest.mark.parametrize("deg", [-60, -25, 10, 45, 90, 180])
def test_in_plane_rotation_does_not_change_features(hands, deg):
    for h in hands:
        assert np.allclose(features(_rot2d(h, deg)), features(h), atol=1e-5)


def test_left_hand_gives_the_same_features_as_the_right(hands):
    for g in GESTURE_NAMES:
        r = pose_landmarks(g, yaw_deg=20, roll_deg=10)
        left = pose_landmarks(g, handedness="Left", yaw_deg=-20, roll_deg=-10)
        assert np.allclose(features(project(left)), features(project(r)), atol=1e-5), g
    for h in hands:  # and any mirror image of a 2D shape
        assert np.allclose(features(h * np.array([-1.0, 1.0, 1.0])), features(h), atol=1e-5)


def test_2d_only_input_zeroes_the_3d_part_and_keeps_the_2d_part(hands):
    h = hands[0]
    f3, f2 = features(h), features(h[:, :2])
    assert f2[-1] == 0.0
    assert np.allclose(f2[:-1][:63], f3[:63])
    nan_z = h.copy()
    nan_z[:, 2] = np.nan
    assert np.array_equal(features(nan_z), f2)
    assert np.array_equal(features(h, use_z=False), f2)


def test_canonical_shape_points_up_with_unit_palm():
    xy, scale = canonical_2d(project(pose_landmarks("FIVE", yaw_deg=50)))
    assert xy[9][0] == pytest.approx(0.0, abs=1e-9) and xy[9][1] < 0
    assert scale > 0


def test_in_plane_angle_convention():
    upright = in_plane_angle_deg(pose_landmarks("FIVE"))  # wrist → middle knuckle, not the fingers
    assert upright == pytest.approx(0.0, abs=5.0)
    # Image-clockwise (towards +x) is positive; the control stage's yaw is the opposite sign.
    assert in_plane_angle_deg(pose_landmarks("FIVE", yaw_deg=-30)) - upright == pytest.approx(30.0, abs=1e-6)


def test_bad_landmarks_are_refused():
    with pytest.raises(ValueError, match="shape"):
        features(np.zeros((20, 3)))
    bad = pose_landmarks("ONE")
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        features(bad)
