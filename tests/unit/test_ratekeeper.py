"""Rate keeper: schedule, lag detection with hysteresis, statistics (durations injected)."""

from __future__ import annotations

import pytest

from app.ratekeeper import RateKeeper


def test_ticks_are_evenly_spaced_at_the_rate():
    rk = RateKeeper(30.0)
    ticks = [rk.next_tick_s()]
    for _ in range(30):
        ticks.append(rk.advance(ticks[-1] + 0.001))
    assert ticks[-1] == pytest.approx(1.0)
    assert rk.skipped_ticks == 0


def test_overrun_skips_missed_ticks_instead_of_bursting():
    rk = RateKeeper(10.0)  # period 0.1 s
    assert rk.advance(0.35) == pytest.approx(0.35)  # ticks at 0.1, 0.2, 0.3 were missed
    assert rk.skipped_ticks == 3
    assert rk.advance(0.36) == pytest.approx(0.45)


def test_lagging_event_when_mean_step_exceeds_budget_once():
    rk = RateKeeper(30.0, window_steps=10, budget_fraction=0.9)  # budget 30 ms
    for i in range(10):
        assert rk.record(0.020, i) is None
    events = [rk.record(0.045, 10 + i) for i in range(10)]
    fired = [e for e in events if e is not None]
    assert len(fired) == 1  # raised once, not every step
    ev = fired[0]
    assert ev.type == "lagging" and ev.source == "loop"
    assert ev.detail["budget_ms"] == pytest.approx(30.0)
    assert ev.detail["mean_step_ms"] > 30.0
    # Mean after k slow steps = (20(10-k)+45k)/10 > 30 first at k = 5 (32.5 ms): fires at step index 14.
    assert ev.t_s == 14
    assert rk.lagging


def test_lag_recovers_with_hysteresis():
    rk = RateKeeper(30.0, window_steps=5, budget_fraction=0.9)
    for i in range(5):
        rk.record(0.050, i)
    assert rk.lagging
    # Just under the budget is not enough to recover (hysteresis at 80 %: 24 ms).
    assert all(rk.record(0.028, 10 + i) is None for i in range(10))
    assert rk.lagging
    out = [rk.record(0.010, 20 + i) for i in range(5)]
    assert [e.type for e in out if e] == ["lag_recovered"]
    assert not rk.lagging


def test_no_lag_before_the_window_is_full():
    rk = RateKeeper(30.0, window_steps=30)
    assert all(rk.record(0.1, i) is None for i in range(29))
    assert rk.record(0.1, 29).type == "lagging"


def test_stats_percentiles_and_max():
    rk = RateKeeper(30.0, window_steps=5)
    for i in range(100):
        rk.record((i + 1) / 1000.0, i)
    s = rk.stats_ms()
    assert s["step_p50_ms"] == pytest.approx(50.0)
    assert s["step_p99_ms"] == pytest.approx(99.0)
    assert s["step_max_ms"] == pytest.approx(100.0)
    assert s["steps"] == 100


def test_non_finite_duration_counts_as_a_whole_period():
    rk = RateKeeper(10.0, window_steps=1, budget_fraction=0.5)
    assert rk.record(float("nan"), 0).type == "lagging"


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan")])
def test_bad_rate_rejected(rate):
    with pytest.raises(ValueError):
        RateKeeper(rate)
