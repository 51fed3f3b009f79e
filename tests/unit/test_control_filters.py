from __future__ import annotations

import math

import pytest

from app.config import config_from_dict
from app.control.filters import OneEuroFilter, PoseFilter, WindowEmaFilter
from app.messages import PoseAngles


def test_window_rejects_a_spike_and_smooths():
    f = WindowEmaFilter(5, 2.0, 0.5)
    for _ in range(4):
        assert f.update(10.0) == pytest.approx(10.0)
    # A single 100° spike in a window of tens: 2σ rejection drops it completely.
    assert f.update(100.0) == pytest.approx(10.0)


def test_window_mean_then_ema_reference_numbers():
    """A 0 → 10 step: the 2σ rule treats the first two 10s as outliers (the reference chain's
    price for spike immunity: two samples, 67 ms at 30 fps), then the EMA halves the gap per sample."""
    f = WindowEmaFilter(5, 2.0, 0.5)
    outs = [f.update(x) for x in [0.0] * 5 + [10.0] * 6]
    assert outs == pytest.approx([0.0] * 7 + [5.0, 7.5, 8.75, 9.375])
    f.reset()
    assert f.update(3.0) == 3.0


def test_one_euro_follows_a_constant_and_lags_a_step_less_when_fast():
    slow = OneEuroFilter(1.0, 0.0, 1.0)
    fast = OneEuroFilter(1.0, 1.0, 1.0)
    t = 0.0
    for _ in range(30):
        slow.update(0.0, t), fast.update(0.0, t)
        t += 1 / 30
    for _ in range(3):
        a, b = slow.update(20.0, t), fast.update(20.0, t)
        t += 1 / 30
    assert 0 < a < b <= 20.0
    # A duplicate time stamp holds the estimate instead of dividing by zero.
    assert fast.update(50.0, t - 1 / 30) == pytest.approx(b)


def test_pose_filter_skips_nan_and_restarts_after_a_gap():
    cfg = config_from_dict({}).control
    pf = PoseFilter(cfg)
    out = pf.update(PoseAngles(10, 20, 30, 0.4), 0.0)
    assert out == PoseAngles(10, 20, 30, 0.4)
    out = pf.update(PoseAngles(math.nan, 20, 30, math.nan), 0.033)
    assert out.roll_deg == pytest.approx(10) and out.palm_depth_m == pytest.approx(0.4)
    # After more than filter_reset_gap_s without a value, nothing old is returned.
    out = pf.update(PoseAngles(math.nan, -20, 30, math.nan), 1.0)
    assert math.isnan(out.roll_deg) and math.isnan(out.palm_depth_m)
    assert out.pitch_deg == pytest.approx(-20)       # restarted: no memory of +20


@pytest.mark.parametrize("kind", ["window_ema", "one_euro", "none"])
def test_every_filter_kind_converges_on_a_constant(kind):
    pf = PoseFilter(config_from_dict({"control": {"filter": kind}}).control)
    for i in range(60):
        out = pf.update(PoseAngles(12, -7, 3, 0.3), i / 30)
    assert (out.roll_deg, out.pitch_deg, out.yaw_deg, out.palm_depth_m) == pytest.approx((12, -7, 3, 0.3), abs=1e-3)
