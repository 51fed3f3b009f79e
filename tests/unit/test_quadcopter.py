"""The kinematic quadcopter: dynamics and state rules."""

from __future__ import annotations

import math

import pytest

from app.config.sections.vehicle import SimVehicleConfig
from app.messages import VehicleState as S
from app.vehicles.quadcopter import QuadcopterModel


def flying(cfg: SimVehicleConfig | None = None, height_m: float = 1.0) -> QuadcopterModel:
    m = QuadcopterModel(cfg or SimVehicleConfig())
    assert m.takeoff(height_m)
    for _ in range(1000):
        m.step(0.02)
        if m.state is S.FLYING:
            return m
    raise AssertionError("take-off never completed")


def test_starts_landed_on_the_ground_full_battery():
    m = QuadcopterModel(SimVehicleConfig())
    assert m.state is S.LANDED
    assert m.position_m == (0.0, 0.0, 0.0)
    assert m.battery_pct == 100.0


def test_takeoff_climbs_to_height_without_overshoot_then_flying():
    m = QuadcopterModel(SimVehicleConfig(takeoff_climb_m_s=0.8))
    assert m.takeoff(1.2)
    assert m.state is S.TAKING_OFF
    m.step(0.5)
    assert 0.3 < m.altitude_m < 0.5  # ~0.8 m/s
    for _ in range(300):
        m.step(0.02)
        assert m.altitude_m <= 1.2 + 1e-9
    assert m.state is S.FLYING
    assert m.altitude_m == pytest.approx(1.2, abs=0.011)
    assert m.velocity_m_s[2] == 0.0


def test_velocity_is_first_order_with_time_constant():
    tau = 0.3
    m = flying(SimVehicleConfig(velocity_time_constant_s=tau))
    m.set_velocity_body(1.0, 0.0, 0.0, 0.0)
    m.step(tau)
    assert m.velocity_m_s[0] == pytest.approx(1 - math.exp(-1), rel=1e-6)
    m.step(3 * tau)
    assert m.velocity_m_s[0] == pytest.approx(1 - math.exp(-4), rel=1e-6)


def test_velocity_limits_clamp_horizontal_vector_vertical_and_yaw():
    cfg = SimVehicleConfig(max_speed_m_s=2.0, max_climb_m_s=1.0, max_yaw_rate_deg_s=90.0)
    m = flying(cfg)
    m.set_velocity_body(30.0, 40.0, -9.0, 1000.0)
    vx, vy, vz, yaw = m.target_body
    assert math.hypot(vx, vy) == pytest.approx(2.0)
    assert vx / vy == pytest.approx(0.75)  # direction kept
    assert vz == -1.0 and yaw == 90.0


def test_non_finite_setpoints_become_zero():
    m = flying()
    m.set_velocity_body(float("nan"), float("inf"), 0.3, float("-inf"))
    assert m.target_body == (0.0, 0.0, 0.3, 0.0)


def test_body_velocity_is_rotated_by_yaw_clockwise_from_above():
    m = flying(SimVehicleConfig(max_yaw_rate_deg_s=90.0))
    m.set_velocity_body(0.0, 0.0, 0.0, 90.0)
    for _ in range(200):
        m.step(0.01)
        if m.yaw_deg >= 89.0:
            break
    m.set_velocity_body(0, 0, 0, 0)
    m.step(3.0)
    yaw = m.yaw_deg
    assert 60 < yaw < 150  # nose turned clockwise, towards the east (yaw-rate lag overshoots)
    x0, y0, _ = m.position_m
    m.set_velocity_body(1.0, 0.0, 0.0, 0.0)
    m.step(5.0)
    x1, y1, _ = m.position_m
    dn, de = x1 - x0, y1 - y0
    assert math.degrees(math.atan2(de, dn)) == pytest.approx(yaw, abs=3.0)  # forward = along the nose


def test_yaw_wraps_to_plus_minus_180():
    m = flying(SimVehicleConfig(max_yaw_rate_deg_s=360.0))
    m.set_velocity_body(0, 0, 0, 360.0)
    for _ in range(500):
        m.step(0.01)
        assert -180.0 < m.yaw_deg <= 180.0


def test_cannot_descend_through_the_ground_while_flying():
    m = flying(height_m=0.5)
    m.set_velocity_body(0.0, 0.0, -1.0, 0.0)
    m.step(5.0)
    assert m.altitude_m == 0.0
    assert m.velocity_m_s[2] >= 0.0
    assert m.state is S.FLYING


def test_ceiling_stops_climb():
    m = flying(SimVehicleConfig(max_altitude_m=2.0))
    m.set_velocity_body(0, 0, 1.0, 0)
    m.step(10.0)
    assert m.altitude_m == 2.0


def test_landing_descends_and_completes_at_ground_motors_off():
    m = flying(SimVehicleConfig(land_descent_m_s=0.5), height_m=1.0)
    m.set_velocity_body(1.0, 0, 0, 0)
    m.step(1.0)
    assert m.land()
    assert m.state is S.LANDING
    assert m.target_body == (0.0, 0.0, 0.0, 0.0)  # landing drops the velocity target
    m.step(1.0)
    assert m.altitude_m == pytest.approx(0.5, abs=0.02)
    m.step(1.5)
    assert m.state is S.LANDED
    assert m.altitude_m == 0.0
    assert m.velocity_m_s == (0.0, 0.0, 0.0)


def test_velocity_ignored_unless_flying():
    m = QuadcopterModel(SimVehicleConfig())
    m.set_velocity_body(1.0, 0, 1.0, 0)
    m.step(1.0)
    assert m.position_m == (0.0, 0.0, 0.0)
    assert m.takeoff(1.0)
    m.set_velocity_body(1.0, 0, 0, 0)  # during take-off: ignored
    m.step(0.5)
    assert m.position_m[0] == 0.0
    m = flying()
    m.land()
    m.set_velocity_body(1.0, 0, 0, 0)
    m.step(0.5)
    assert abs(m.position_m[0]) < 1e-9


def test_takeoff_only_from_the_ground():
    m = flying()
    assert not m.takeoff(2.0)
    assert m.state is S.FLYING
    assert not QuadcopterModel(SimVehicleConfig()).takeoff(float("nan"))
    assert not QuadcopterModel(SimVehicleConfig()).takeoff(-1.0)
    a = QuadcopterModel(SimVehicleConfig())
    assert a.arm() and a.state is S.ARMED
    assert a.takeoff(1.0) and a.state is S.TAKING_OFF


def test_arm_disarm_rules():
    m = QuadcopterModel(SimVehicleConfig())
    assert m.disarm()              # already disarmed: nothing to refuse
    assert m.arm() and m.arm()     # idempotent
    assert m.disarm() and m.state is S.LANDED
    f = flying()
    assert not f.arm()
    assert not f.disarm()          # never stop motors in the air by disarming
    assert f.state is S.FLYING


def test_emergency_drops_to_ground_and_ends_landed():
    m = flying(height_m=2.0)
    m.emergency_stop()
    assert m.state is S.EMERGENCY
    assert not m.land() and not m.takeoff(1.0)
    m.step(0.3)
    assert m.altitude_m < 2.0 - 0.5 * 9.81 * 0.3 ** 2 + 0.05
    m.step(2.0)
    assert m.state is S.LANDED and m.altitude_m == 0.0
    assert m.last_impact_m_s == pytest.approx(math.sqrt(2 * 9.81 * 2.0), rel=0.05)


def test_emergency_on_ground_stops_motors():
    m = QuadcopterModel(SimVehicleConfig())
    m.arm()
    m.emergency_stop()
    assert m.state is S.LANDED


def test_battery_drains_with_flight_time_and_more_with_thrust():
    cfg = SimVehicleConfig(hover_drain_pct_per_min=6.0)
    ground = QuadcopterModel(cfg)
    ground.step(60.0)
    assert ground.battery_pct == 100.0
    hover = flying(cfg)
    b0 = hover.battery_pct
    hover.step(60.0)
    assert b0 - hover.battery_pct == pytest.approx(6.0, rel=0.01)
    assert hover.flight_time_s > 60.0
    busy = flying(cfg)
    b0 = busy.battery_pct
    for i in range(60):  # a second of hard accelerations back and forth each second
        busy.set_velocity_body(2.0 if i % 2 else -2.0, 0, 0, 0)
        busy.step(1.0)
    assert b0 - busy.battery_pct > 6.0 * 1.01


def test_critical_battery_lands_by_itself():
    cfg = SimVehicleConfig(initial_battery_pct=6.0, battery_critical_pct=5.0, hover_drain_pct_per_min=20.0)
    m = flying(cfg, height_m=0.5)
    for _ in range(200):
        m.step(0.05)
        if m.state is not S.FLYING:
            break
    assert m.state is S.LANDING
    assert m.autonomous_reason == "battery_critical"
    assert not QuadcopterModel(SimVehicleConfig(initial_battery_pct=4.0)).takeoff(1.0)


def test_step_rejects_negative_or_nan_dt():
    m = QuadcopterModel(SimVehicleConfig())
    with pytest.raises(ValueError):
        m.step(-0.1)
    with pytest.raises(ValueError):
        m.step(float("nan"))


def test_long_step_equals_many_short_steps():
    a, b = flying(), flying()
    for m in (a, b):
        m.set_velocity_body(1.0, 0.5, 0.2, 30.0)
    a.step(1.0)
    for _ in range(100):
        b.step(0.01)
    assert a.position_m == pytest.approx(b.position_m, abs=1e-9)
    assert a.yaw_deg == pytest.approx(b.yaw_deg, abs=1e-9)
