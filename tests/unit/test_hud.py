"""The handheld HUD draws landmarks, mode, state, level, channels and safety; headless boards skip the window."""

from __future__ import annotations

import numpy as np
import pytest

from app.hud import HudObserver, display_available, render_hud
from app.messages import ControlChannels, ControllerStatus, Frame, Hand, HandsObservation, Intrinsics


def status(action="hover", safety=("hand_lost",), roll=0.5):
    return ControllerStatus(mode="control", flight_state="flying", speed_level=3,
                            channels=ControlChannels(roll_norm=roll, pitch_norm=-0.5, yaw_norm=0.0, throttle_norm=1.0),
                            active_safety=safety, action=action)


def hand_obs():
    rng = np.random.default_rng(1)
    lm = np.column_stack([rng.uniform(-0.05, 0.05, 21), rng.uniform(-0.08, 0.02, 21), np.full(21, 0.4)])
    intr = Intrinsics(640, 480, 600.0, 600.0, 320.0, 240.0)
    return HandsObservation(t_s=1.0, frame_index=1, hands=(Hand(lm, "Right", 0.95),), intrinsics=intr, operator_index=0)


def test_render_draws_status_channels_and_hand():
    blank = render_hud(None, None, None)
    img = render_hud(None, hand_obs(), status())
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert np.count_nonzero(np.any(img != blank, axis=2)) > 2000
    # The green skeleton of the operator's hand is somewhere in the middle of the image.
    middle = img[120:400, 200:440]
    assert np.any((middle[..., 1] > 200) & (middle[..., 0] < 120))


def test_render_survives_bad_input():
    bad = HandsObservation(t_s=0.0, frame_index=0,
                           hands=(Hand(np.full((21, 3), np.nan), "Left", 0.1),), operator_index=0)
    grey = Frame(t_s=0.0, index=0, color_bgr=np.zeros((10, 10), np.uint8))
    img = render_hud(grey, bad, status(roll=float("nan")))
    assert img.ndim == 3


def test_headless_observer_writes_snapshots_without_a_window(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert display_available()[0] is False
    snap = tmp_path / "hud.png"
    hud = HudObserver(snapshot_path=snap)
    assert hud.window is False

    class H:  # the LoopHealth fields the HUD reads
        inputs = (Frame(t_s=1.0, index=1, color_bgr=np.full((480, 640, 3), 90, np.uint8)),)
        observations = (hand_obs(),)
        status = status()
        lagging = True

    hud.on_ready()
    hud.on_step(H())
    hud.on_stop()
    assert snap.is_file() and hud.frames_drawn >= 1
