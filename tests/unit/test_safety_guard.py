from __future__ import annotations

import math

import pytest

from app.control.mapping import SpeedLimits
from app.messages import Setpoint
from app.safety.guard import OutputGuard


def guard(**kw) -> OutputGuard:
    args = dict(deadline_s=0.2, max_accel_m_s2=2.0, max_yaw_accel_deg_s2=240.0)
    args.update(kw)
    return OutputGuard(SpeedLimits(1.0, 0.5, 60.0), **args)


def test_watchdog_replaces_an_old_setpoint_with_hover():
    g = guard(max_accel_m_s2=50.0)
    assert g.apply(Setpoint(0.0, vx_m_s=0.5), 0.0).vx_m_s == 0.0  # first tick: no elapsed time, no slew step
    sp = Setpoint(1.0, vx_m_s=0.5)
    g.apply(sp, 1.0)
    assert g.apply(sp, 1.1).vx_m_s > 0
    out = g.apply(sp, 1.21)
    assert out.is_zero() and g.last_reason == "watchdog"
    assert g.apply(None, 1.3).is_zero()
    assert g.apply(Setpoint(9.0, vx_m_s=0.5), 1.4).is_zero()   # from the future: not trusted either


def test_non_finite_becomes_zero_and_values_are_clamped():
    g = guard(max_accel_m_s2=50.0, max_yaw_accel_deg_s2=5000.0)
    g.apply(None, 0.0)
    out = g.apply(Setpoint(0.1, vx_m_s=math.nan, vy_m_s=math.inf, vz_m_s=-7.0, yaw_rate_deg_s=1e9), 0.1)
    assert out.is_finite()
    assert (out.vx_m_s, out.vy_m_s, out.vz_m_s, out.yaw_rate_deg_s) == (0.0, 0.0, -0.5, 60.0)


def test_slew_limits_speeding_up_but_never_slowing_down():
    g = guard()
    g.apply(None, 0.0)
    t, v = 0.0, 0.0
    for _ in range(10):
        t += 1 / 30
        v = g.apply(Setpoint(t, vx_m_s=1.0), t).vx_m_s
    assert v == pytest.approx(10 * 2.0 / 30)          # 2 m/s² for 1/3 s
    t += 1 / 30
    assert g.apply(Setpoint(t, vx_m_s=0.0), t).vx_m_s == 0.0   # stop at once
    # Across zero: down to zero immediately, then limited on the other side.
    for _ in range(10):
        t += 1 / 30
        g.apply(Setpoint(t, vy_m_s=0.5), t)
    t += 1 / 30
    assert g.apply(Setpoint(t, vy_m_s=-0.5), t).vy_m_s == pytest.approx(-2.0 / 30)


def test_a_stalled_loop_does_not_earn_a_big_slew_step():
    g = guard()
    g.apply(None, 0.0)
    assert g.apply(Setpoint(5.0, vx_m_s=1.0), 5.0).vx_m_s == pytest.approx(2.0 * 0.1)
