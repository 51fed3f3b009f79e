"""SimVehicle: the Vehicle contract (events, refusals, command deadline) on the quadcopter model."""

from __future__ import annotations

import pytest

from app.clock import ReplayClock
from app.config.sections.vehicle import SimVehicleConfig, VehicleConfig
from app.errors import VehicleError
from app.messages import CommandKind as K
from app.messages import VehicleCommand, VehicleState as S
from app.vehicles.sim import SimVehicle


def make(**kw) -> tuple[SimVehicle, ReplayClock]:
    clock = ReplayClock()
    v = SimVehicle(VehicleConfig(**kw), clock)
    v.connect(clock.now_s())
    return v, clock


def run(v: SimVehicle, clock: ReplayClock, seconds: float, dt: float = 1 / 30, cmd_factory=None) -> list:
    events = []
    for _ in range(int(round(seconds / dt))):
        clock.advance(dt)
        if cmd_factory is not None:
            v.send(cmd_factory(clock.now_s()))
        events += v.poll(clock.now_s())
    return events


def types(events) -> list[str]:
    return [e.type for e in events]


def take_off(v, clock) -> None:
    v.send(VehicleCommand(clock.now_s(), K.TAKEOFF))
    events = run(v, clock, 5.0)
    assert "takeoff_done" in types(events)


def test_connect_reports_connected_and_telemetry_landed():
    v, clock = make()
    assert types(v.poll(0.0)) == ["connected"]
    t = v.telemetry()
    assert t.state is S.LANDED and t.link_ok and t.altitude_m == 0.0 and t.battery_pct == 100.0


def test_send_before_connect_raises_typed_error():
    v = SimVehicle(VehicleConfig(), ReplayClock())
    with pytest.raises(VehicleError):
        v.send(VehicleCommand(0.0, K.HOVER))
    assert v.telemetry().state is S.DISCONNECTED


def test_takeoff_done_event_at_configured_height():
    v, clock = make(takeoff_height_m=1.5)
    v.poll(0.0)
    v.send(VehicleCommand(0.0, K.TAKEOFF))
    events = run(v, clock, 5.0)
    done = [e for e in events if e.type == "takeoff_done"]
    assert len(done) == 1
    assert 1.0 < done[0].t_s < 4.0
    assert v.telemetry().state is S.FLYING
    assert v.telemetry().altitude_m == pytest.approx(1.5, abs=0.02)


def test_takeoff_refused_in_the_air_reports_takeoff_failed():
    v, clock = make()
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.TAKEOFF))
    events = run(v, clock, 0.1)
    assert "takeoff_failed" in types(events)


def test_land_done_event_and_landed_state():
    v, clock = make()
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.LAND))
    events = run(v, clock, 5.0)
    assert types(events).count("land_done") == 1
    assert v.telemetry().state is S.LANDED and v.telemetry().altitude_m == 0.0


def test_streamed_velocity_moves_the_vehicle():
    v, clock = make()
    take_off(v, clock)
    x0 = v.telemetry().position_m[0]
    run(v, clock, 3.0, cmd_factory=lambda t: VehicleCommand(t, K.VELOCITY, vx_m_s=1.0))
    assert v.telemetry().position_m[0] - x0 > 2.0


def test_velocity_older_than_deadline_becomes_hover_never_latched():
    v, clock = make(command_timeout_s=0.5)
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.VELOCITY, vx_m_s=1.0))
    sent_at = clock.now_s()
    events = run(v, clock, 4.0)  # the loop went silent
    timeouts = [e for e in events if e.type == "command_timeout"]
    assert len(timeouts) == 1
    assert timeouts[0].t_s == pytest.approx(sent_at + 0.5)
    assert v.model.target_body == (0.0, 0.0, 0.0, 0.0)
    # It stops: the speed decays after the deadline, far less than 4 s x 1 m/s travelled.
    assert abs(v.telemetry().position_m[0]) < 1.0
    assert abs(v.model.velocity_m_s[0]) < 0.01


def test_deadline_splits_a_long_poll_exactly():
    """One poll long after the command flies the command only until its deadline."""
    a, ca = make(command_timeout_s=0.5)
    b, cb = make(command_timeout_s=0.5)
    for v, c in ((a, ca), (b, cb)):
        take_off(v, c)
        v.send(VehicleCommand(c.now_s(), K.VELOCITY, vx_m_s=1.0))
    t0 = ca.now_s()
    ca.set(t0 + 3.0)
    a.poll(ca.now_s())
    run(b, cb, 3.0, dt=0.01)
    assert a.telemetry().position_m[0] == pytest.approx(b.telemetry().position_m[0], abs=1e-3)


def test_non_finite_velocity_is_refused_and_hovers():
    v, clock = make()
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.VELOCITY, vx_m_s=1.0))
    v.send(VehicleCommand(clock.now_s(), K.VELOCITY, vx_m_s=float("nan")))
    events = run(v, clock, 0.1)
    assert "command_failed" in types(events)
    assert v.model.target_body == (0.0, 0.0, 0.0, 0.0)


def test_velocity_on_the_ground_is_ignored():
    v, clock = make()
    run(v, clock, 1.0, cmd_factory=lambda t: VehicleCommand(t, K.VELOCITY, vx_m_s=1.0, vz_m_s=1.0))
    assert v.telemetry().position_m == (0.0, 0.0, 0.0)


def test_hover_cancels_velocity():
    v, clock = make()
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.VELOCITY, vx_m_s=1.0))
    run(v, clock, 0.2)
    v.send(VehicleCommand(clock.now_s(), K.HOVER))
    events = run(v, clock, 3.0)
    assert "command_timeout" not in types(events)
    assert abs(v.model.velocity_m_s[0]) < 0.01


def test_arm_disarm_events_and_refusal_in_air():
    v, clock = make()
    v.send(VehicleCommand(0.0, K.ARM))
    v.send(VehicleCommand(0.0, K.DISARM))
    assert types(v.poll(0.0)) == ["connected", "armed", "disarmed"]
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.DISARM))
    ev = v.poll(clock.now_s())
    assert [e.type for e in ev] == ["command_failed"] and ev[0].detail["command"] == "disarm"
    assert v.telemetry().state is S.FLYING


def test_emergency_falls_and_reports_crash():
    v, clock = make()
    take_off(v, clock)
    v.send(VehicleCommand(clock.now_s(), K.EMERGENCY))
    events = run(v, clock, 2.0)
    assert types(events)[:2] == ["emergency_stop", "crashed"]
    assert v.telemetry().state is S.LANDED


def test_battery_low_once_and_failsafe_landing():
    sim = SimVehicleConfig(initial_battery_pct=21.0, battery_low_pct=20.0, battery_critical_pct=19.0,
                           hover_drain_pct_per_min=60.0)
    v, clock = make(sim=sim, takeoff_height_m=0.5)
    v.send(VehicleCommand(0.0, K.TAKEOFF))
    events = run(v, clock, 6.0)
    t = types(events)
    assert t.count("battery_low") == 1
    assert "failsafe" in t and "land_done" in t
    fs = next(e for e in events if e.type == "failsafe")
    assert fs.detail["reason"] == "battery_critical"


def test_poll_twice_at_same_time_is_harmless_and_events_drain():
    v, clock = make()
    assert types(v.poll(0.0)) == ["connected"]
    assert v.poll(0.0) == []
