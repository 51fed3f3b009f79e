"""Property tests: feature invariances for any hand, and the debounce rules for any label stream."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.gestures.debounce import Debouncer
from app.gestures.features import features
from app.gestures.synth import project
from app.handmodel import GESTURE_NAMES, pose_landmarks, random_shape

gesture = st.sampled_from(GESTURE_NAMES)


def _similar(lm: np.ndarray, rot_deg: float, mirror: bool, scale: float, dx: float, dy: float) -> np.ndarray:
    """The same hand turned in the image plane, optionally mirrored, scaled and moved."""
    c, s = np.cos(np.radians(rot_deg)), np.sin(np.radians(rot_deg))
    moved = lm.copy()
    moved[:, :2] = lm[:, :2] @ np.array([[c, -s], [s, c]]).T
    if mirror:
        moved[:, 0] *= -1
    return moved * scale + np.array([dx, dy, 0.0])


@settings(max_examples=60, deadline=None)
@given(g=gesture, seed=st.integers(0, 2**31 - 1), roll=st.floats(-25, 25), pitch=st.floats(-25, 25),
       yaw=st.floats(-60, 60), dx=st.floats(-500, 500), dy=st.floats(-500, 500), scale=st.floats(0.2, 5.0),
       rot=st.floats(-180, 180), mirror=st.booleans())
def test_features_ignore_position_size_rotation_and_mirroring(g, seed, roll, pitch, yaw, dx, dy, scale, rot, mirror):
    rng = np.random.default_rng(seed)
    lm = project(pose_landmarks(g, rng=rng, shape=random_shape(rng), roll_deg=roll, pitch_deg=pitch, yaw_deg=yaw))
    f = features(lm)
    moved = _similar(lm, rot, mirror, scale, dx, dy)
    assert np.allclose(features(moved), f, atol=2e-4)


@settings(max_examples=60, deadline=None)
@given(g=st.sampled_from(["FIST", "NONE_O", "NONE_X", "THUMBS_UP", "ONE"]), seed=st.integers(0, 2**31 - 1),
       dx=st.floats(-500, 500), dy=st.floats(-500, 500), scale=st.floats(0.2, 5.0), rot=st.floats(-180, 180),
       mirror=st.booleans())
def test_fist_shape_gate_ignores_position_size_rotation_and_mirroring(g, seed, dx, dy, scale, rot, mirror):
    from app.gestures.reject import fist_geometry, fist_shape_ok

    rng = np.random.default_rng(seed)
    lm = project(pose_landmarks(g, rng=rng, shape=random_shape(rng), yaw_deg=float(rng.uniform(-40, 40))))
    moved = _similar(lm, rot, mirror, scale, dx, dy)
    assert np.allclose(fist_geometry(moved), fist_geometry(lm), atol=1e-6)
    assert fist_shape_ok(moved) == fist_shape_ok(lm)

labels = st.lists(st.sampled_from(["ONE", "TWO", "NONE"]), min_size=1, max_size=120)


@settings(max_examples=200, deadline=None)
@given(stream=labels, dt=st.floats(0.01, 0.1), hold=st.floats(0.0, 0.5), dropout=st.floats(0.0, 0.2))
def test_debounce_never_fires_early_and_never_twice_in_one_hold(stream, dt, hold, dropout):
    deb = Debouncer(hold_s=hold, dropout_s=dropout)
    last_seen: dict[str, float] = {}
    run_start: dict[str, float] = {}
    fired_in_run: set[str] = set()
    for i, label in enumerate(stream):
        t = i * dt
        if label != "NONE":
            # an independent model of a "run": consecutive sightings no more than `dropout` apart
            if label not in last_seen or t - last_seen[label] > dropout + 1e-9:
                run_start[label] = t
                fired_in_run.discard(label)
            last_seen[label] = t
        for ev in deb.update(t, label, 0.9):
            assert ev.label == label != "NONE"
            assert ev.t_s - run_start[label] >= hold - 1e-6     # held long enough
            assert label not in fired_in_run                    # once per run
            fired_in_run.add(label)
