"""Window features and the stored band-pass."""

from __future__ import annotations

import numpy as np
import pytest

from app.glove.features import BANDPASS_SOS, BiquadCascade, bandpass, feature_length, window_features


def test_streaming_and_batch_band_pass_agree():
    rng = np.random.default_rng(0)
    x = rng.normal(0, 50, (400, 18))
    f = BiquadCascade(channels=18)
    stream = np.stack([f.step(v) for v in x])
    np.testing.assert_allclose(stream, bandpass(x), atol=1e-9)


def test_band_pass_matches_scipy_design():
    scipy_signal = pytest.importorskip("scipy.signal")
    sos = scipy_signal.butter(2, [0.5, 20], btype="bandpass", fs=200, output="sos")
    np.testing.assert_allclose(sos, BANDPASS_SOS, atol=1e-12)
    x = np.random.default_rng(1).normal(size=(300, 3))
    np.testing.assert_allclose(bandpass(x), scipy_signal.sosfilt(sos, x, axis=0), atol=1e-9)


def test_band_pass_removes_a_constant_offset():
    y = bandpass(np.full((2000, 1), 125.0))
    assert abs(y[-1, 0]) < 0.5


def test_features_have_the_declared_length_and_are_finite():
    w = np.zeros((200, 6, 3))
    f = window_features(w, w, w)
    assert f.shape == (feature_length(),) and f.dtype == np.float32
    assert np.all(np.isfinite(f))
    rng = np.random.default_rng(2)
    g = rng.normal(0, 100, (200, 6, 3))
    f2 = window_features(g, rng.normal(0, 1, (200, 6, 3)), g)
    assert np.all(np.isfinite(f2))
