"""Rest calibration of the gyro offsets."""

from __future__ import annotations

import numpy as np

from firmware_host.calibration import CalibrationResult, RestCalibrator, estimate_gyro_offsets
from firmware_host.emulator import DEFAULT_GYRO_OFFSET_DEG_S, GloveEmulator


def test_offsets_of_a_still_emulated_glove_are_found():
    emu = GloveEmulator(seed=1, use_default_templates=False).rest(3.0)
    _, g = emu.samples()
    res = estimate_gyro_offsets(g)
    assert res is not None
    np.testing.assert_allclose(res.gyro_offset_deg_s, DEFAULT_GYRO_OFFSET_DEG_S, atol=0.3)
    assert res.noise_deg_s < 1.5


def test_streaming_calibration_waits_for_stillness():
    emu = GloveEmulator(seed=2, use_default_templates=False)
    emu.rest(0.5).gesture("any").rest(0.3).gesture("any").rest(2.0)
    _, g = emu.samples()
    cal = RestCalibrator(rate_hz=200, still_s=1.0)
    done_at = None
    for i, s in enumerate(g):
        if cal.push(s):
            done_at = i
            break
    assert done_at is not None
    # not before the last motion ended (0.5 + 1 + 0.3 + 1 s of motion/pause) plus 1 s of stillness
    assert done_at >= int((0.5 + 1.0 + 0.3 + 1.0 + 1.0) * 200) - 50
    np.testing.assert_allclose(cal.result.gyro_offset_deg_s, DEFAULT_GYRO_OFFSET_DEG_S, atol=0.3)


def test_moving_hand_gives_no_calibration_and_nan_restarts():
    rng = np.random.default_rng(3)
    assert estimate_gyro_offsets(rng.normal(0, 50, (2000, 6, 3))) is None
    cal = RestCalibrator(still_s=0.4)
    for _ in range(60):
        cal.push(np.zeros((6, 3)))
    cal.push(np.full((6, 3), np.nan))
    assert not cal.done


def test_result_json_roundtrip_and_validation():
    r = CalibrationResult(np.ones((6, 3)), 200, 0.7)
    r2 = CalibrationResult.from_json(r.to_json())
    np.testing.assert_allclose(r2.gyro_offset_deg_s, 1.0)
    import pytest

    with pytest.raises(ValueError):
        CalibrationResult.from_json({"gyro_offset_deg_s": [[1, 2]]})
