"""Injected time: the replay clock only moves when told; the live clock is monotonic."""

from __future__ import annotations

import pytest

from app.clock import Clock, MonotonicClock, ReplayClock


def test_both_clocks_satisfy_the_protocol():
    assert isinstance(MonotonicClock(), Clock) and isinstance(ReplayClock(), Clock)


def test_replay_clock_moves_only_when_told():
    c = ReplayClock(5.0)
    assert c.now_s() == 5.0 and c.now_s() == 5.0
    assert c.advance(0.25) == 5.25
    c.sleep_until(7.0)
    assert c.now_s() == 7.0
    c.sleep_until(6.0)  # the past: no-op, never backwards
    assert c.now_s() == 7.0
    c.set(8.0)
    assert c.now_s() == 8.0


def test_replay_clock_refuses_to_go_backwards():
    c = ReplayClock(1.0)
    with pytest.raises(ValueError):
        c.advance(-0.1)
    with pytest.raises(ValueError):
        c.set(0.5)


def test_monotonic_clock_never_decreases_and_sleep_until_past_returns():
    c = MonotonicClock()
    a = c.now_s()
    c.sleep_until(a - 10.0)  # in the past: returns at once
    b = c.now_s()
    assert b >= a


def test_loop_time_comes_from_the_injected_clock(tmp_path):
    """The same trace on two replay clocks with different origins gives the same commands shifted."""
    from app.clock import ReplayClock
    from app.config.sections.vehicle import VehicleConfig
    from app.loop import ControlLoop, LoopStages
    from app.messages import CommandKind, ControlChannels, ControllerOutput, ControllerStatus, HandsObservation
    from app.messages import VehicleCommand
    from app.sources.trace import TraceSource, write_trace
    from app.vehicles.sim import SimVehicle

    p = tmp_path / "t.jsonl"
    write_trace(p, [HandsObservation(i / 10, i, ()) for i in range(10)])
    status = ControllerStatus("command", "disarmed", 1, ControlChannels(), (), "none")

    class Echo:
        def __init__(self):
            self.t = []

        def step(self, inp):
            self.t.append(inp.t_s)
            return ControllerOutput((VehicleCommand(inp.t_s, CommandKind.HOVER),), (), status)

    runs = []
    for origin in (0.0, 1000.0):
        clock = ReplayClock(origin)
        ctl = Echo()
        ControlLoop(TraceSource(p), LoopStages(controller=ctl), SimVehicle(VehicleConfig(), clock), clock,
                    tail_s=0.0).run()
        runs.append([t - origin for t in ctl.t])
    assert runs[0] == pytest.approx(runs[1], abs=1e-9)
    assert runs[0][0] == 0.0
