"""Stories of an operator flying with the RGB-D bindings, 30 Hz ticks, injected time."""

from __future__ import annotations

import math

import pytest

from app.messages import CommandKind, Telemetry, VehicleState
from tests.scenario.pilot import DT_S, Pilot, flying_telemetry

V, H, L, TO, EM = CommandKind.VELOCITY, CommandKind.HOVER, CommandKind.LAND, CommandKind.TAKEOFF, CommandKind.EMERGENCY


def kinds(p: Pilot, since: float = -math.inf, skip_hover: bool = True) -> list[str]:
    return [c.kind.value for _, c in p.commands(since=since) if not (skip_hover and c.kind == H)]


def test_takeoff_sequence_ok_then_one_takes_off_and_hovers():
    p = Pilot().show()
    p.run(0.3).gesture("OK").run(0.6)
    assert p.status.prefix == ("OK",) and p.commands() == []
    p.gesture("ONE").tick()
    assert kinds(p) == ["takeoff"]              # from disarmed: TAKEOFF alone, the vehicle arms itself
    assert p.flight == "taking_off"
    p.run(1.5)
    assert p.commands(H) == [] and p.commands(V) == []  # nothing continuous while the vehicle takes off
    p.run(0.6)
    assert p.flight == "flying"
    # From now on: exactly one HOVER per tick in Command mode.
    t_fly = p.events("flight_state_change")[-1].t_s
    p.run(1.0)
    per_tick = [len(out.commands) for t, out in p.log if t > t_fly]
    assert per_tick and set(per_tick) == {1} and {c.kind for _, c in p.commands(since=t_fly + DT_S)} == {H}
    assert [e.type for e in p.events("gesture_accepted")] == ["gesture_accepted"]


def test_a_prefix_times_out_after_two_seconds_and_the_late_gesture_is_ignored():
    p = Pilot().show().run(0.2)
    p.gesture("OK").run(2.1)
    assert p.status.prefix == ()
    assert len(p.events("prefix_timeout")) == 1
    p.gesture("ONE").run(0.5)
    assert p.commands() == [] and p.flight == "disarmed"
    assert p.events("gesture_ignored")[-1].detail["label"] == "ONE"


def test_a_wrong_second_gesture_cancels_the_prefix():
    p = Pilot().show().run(0.2)
    p.gesture("OK").run(0.3).gesture("FIST").run(0.3).gesture("ONE").run(0.3)
    assert p.flight == "disarmed"
    assert [e.type for e in p.events() if e.type.startswith("prefix")] == ["prefix_started", "prefix_cancelled"]


def test_speed_change_scales_the_continuous_setpoints():
    p = Pilot().take_off().enter_control()
    p.show(pitch_deg=40).run(1.5)                # full forward stick (beyond the 30° saturation)
    assert p.commands()[-1][1].vx_m_s == pytest.approx(0.2)   # level 1 = 1/5 of 1.0 m/s
    p.show().run(0.3).gesture("TWO").run(0.2)    # back to Command mode
    assert p.mode == "command"
    p.gesture("ROCK").run(0.5).gesture("FOUR").run(0.2)
    assert p.status.speed_level == 4 and p.events("speed_level")[-1].detail == {"level": 4}
    p.enter_control().show(pitch_deg=40).run(1.5)
    assert p.commands()[-1][1].vx_m_s == pytest.approx(0.8)


def test_safe_mode_pins_level_one():
    p = Pilot(config={"control": {"safe_mode": True}}).take_off()
    p.gesture("ROCK").run(0.3).gesture("FIVE").run(0.2)
    assert p.status.speed_level == 1
    assert p.events("gesture_ignored")[-1].detail["reason"] == "safe_mode"


def test_control_mode_countdown_then_neutral_then_motion():
    p = Pilot().take_off()
    p.show(roll_deg=25)                          # not neutral: the drone must not move
    p.gesture("THUMBS_UP").run(2.0)
    assert p.mode == "command" and 2.9 < p.status.countdown_s < 3.1
    p.run(3.1)
    assert p.mode == "control" and p.moving() == []
    assert not p.status.engaged
    p.show().run(0.3)                            # operator finds the neutral pose
    assert p.status.engaged and p.moving() == []
    p.show(roll_deg=25).run(1.0)                 # roll right → fly right
    assert p.commands()[-1][1].vy_m_s > 0 and p.commands()[-1][1].vx_m_s == 0
    assert [e.type for e in p.events() if e.type.startswith("countdown")] == ["countdown_start", "countdown_end"]


def test_countdown_is_cancelled_when_the_hand_is_lost():
    p = Pilot().take_off()
    p.gesture("THUMBS_UP").run(1.0).hide().run(1.0).show().run(4.0)
    assert p.mode == "command"
    assert p.events("countdown_cancelled")[0].detail["reason"] == "hand_lost"


def test_hand_lost_hover_within_half_a_second_then_land_at_ten_seconds():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30, yaw_deg=-25).run(1.0)
    assert p.moving()
    t_last_hand = p.last_hand_t
    p.hide().run(14.0)
    # Zero velocity from the first tick without a hand, no non-zero velocity after it.
    assert max(p.moving()) <= t_last_hand
    first_hover = p.first(H, since=t_last_hand + 1e-6)
    assert first_hover is not None and first_hover - t_last_hand <= 0.5
    t_lost = p.events("hand_lost")[0].t_s
    assert 0.5 <= t_lost - t_last_hand <= 0.5 + DT_S + 1e-6
    t_land = p.first(L)
    assert 10.0 <= t_land - t_last_hand <= 10.0 + DT_S + 1e-6
    assert p.flight == "disarmed"                # the vehicle reported land_done


def test_hand_back_during_the_hover_resumes_after_neutral():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(roll_deg=-30).run(0.5)
    assert p.commands()[-1][1].vy_m_s < 0
    p.hide().run(2.0)
    assert p.status.action == "hover" and p.events("hand_lost")
    t_back = p.t
    p.show(roll_deg=-30).run(1.0)               # hand back, still tilted: hover until neutral
    assert p.moving(since=t_back) == [] and p.mode == "control"
    assert p.events("safety_cleared")[-1].detail == {"event": "hand_lost"}
    p.show().run(0.3).show(roll_deg=-30).run(0.5)
    assert p.moving(since=t_back) and p.commands()[-1][1].vy_m_s < 0
    assert p.first(L) is None


def test_low_confidence_in_control_mode_hovers():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.5)
    assert p.moving()
    t0 = p.t
    p.show(pitch_deg=30, score=0.3).run(1.0)
    assert p.moving(since=t0) == [] and "confidence_low" in p.status.active_safety
    assert p.status.action == "hover"
    p.show(pitch_deg=30, score=0.9).run(0.1)
    assert "confidence_low" not in p.status.active_safety


def test_invalid_depth_in_control_mode_hovers():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.5)
    t0 = p.t
    p.show(pitch_deg=30, depth_valid=False).run(0.5)
    assert p.moving(since=t0) == [] and "depth_invalid" in p.status.active_safety


def test_loop_lag_warns_and_sustained_lag_hovers():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.3)
    p.event("lagging").run(1.0)
    assert p.status.action == "warn" and p.moving(since=p.t - 0.5)   # a warning does not stop control
    p.run(2.2)
    assert "loop_lagging_sustained" in p.status.active_safety and p.status.action == "hover"
    t0 = p.t
    p.run(0.5)
    assert p.moving(since=t0) == []
    p.event("lag_recovered").run(0.1)
    assert p.status.action == "none"


def test_stale_input_hovers_then_lands():
    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.3)
    t_last = p.last_input_t
    p.frames = False                              # the camera stops delivering frames
    p.run(11.0)
    assert max(p.moving()) <= t_last + 0.2        # the watchdog: never older than its deadline
    assert p.events("input_stale")[0].t_s - t_last == pytest.approx(0.5, abs=DT_S + 1e-6)
    assert p.first(L) - t_last == pytest.approx(10.0, abs=DT_S + 1e-6)


def test_link_lost_hovers_and_link_restored_clears():
    p = Pilot().take_off()
    p.event("link_lost").run(0.2)
    assert p.status.action == "hover" and p.first(L) is None
    p.event("link_restored").run(0.1)
    assert p.status.action == "none"


def test_battery_low_lands():
    p = Pilot().take_off()
    p.telemetry = flying_telemetry(p.t, battery_pct=9.0)
    p.run(0.1)
    assert p.first(L) is not None and p.events("battery_low")
    p.run(4.0)
    p.telemetry = Telemetry(p.t, VehicleState.LANDED, battery_pct=9.0)
    p.gesture("OK").run(0.2).gesture("ONE").run(0.2)
    assert p.events("gesture_ignored")[-1].detail["reason"] == "refused_by_safety"


def test_geofence_lands():
    p = Pilot().take_off()
    p.telemetry = flying_telemetry(p.t, altitude_m=12.0)
    p.run(0.1)
    assert p.first(L) is not None and "geofence" in p.status.active_safety


def test_emergency_binding_lands_by_default():
    cfg = {"bindings": {"extra": [{"sequence": ["FIST", "ROCK"], "action": "emergency", "modes": ["command", "control"]}]}}
    p = Pilot(config=cfg).take_off()
    p.gesture("FIST").run(0.3).gesture("ROCK").tick()
    assert kinds(p, skip_hover=True)[-1] == "land" and p.first(EM) is None
    assert "emergency_gesture" in p.status.active_safety


def test_emergency_binding_stops_the_motors_only_when_explicitly_allowed():
    cfg = {"bindings": {"extra": [{"sequence": ["FIST", "ROCK"], "action": "emergency", "modes": ["command", "control"]}]},
           "safety": {"allow_stop_motors": True, "emergency_stop_motors": True}}
    p = Pilot(config=cfg).take_off().enter_control()
    p.gesture("FIST").run(0.3).gesture("ROCK").tick()
    assert p.first(EM) is not None and p.first(L) is None
    p.run(0.2)
    assert p.flight == "disarmed" and len(p.commands(EM)) == 1


def test_the_default_rgbd_bindings_have_no_emergency():
    p = Pilot()
    assert all(b.action != "emergency" for b in p.cfg.bindings.resolved())


def test_takeoff_that_is_never_confirmed_lands():
    p = Pilot(respond=False).show().run(0.2)
    p.gesture("OK").run(0.2).gesture("ONE").run(10.5)
    assert p.first(L) is not None and "takeoff_timeout" in p.status.active_safety


def test_vehicle_failsafe_lands_and_landed_telemetry_disarms():
    p = Pilot().take_off()
    p.event("failsafe").run(0.1)
    assert p.first(L) is not None
    p.telemetry = Telemetry(p.t, VehicleState.LANDED)
    p.run(0.6)
    assert p.flight == "disarmed" and p.status.active_safety == ()


def test_garbage_time_stamps_cannot_disable_the_hand_lost_timer():
    from app.messages import ControllerInput, HandsObservation

    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.5)
    assert p.moving()
    t0 = p.t
    # Frames keep coming but carry NaN / future time stamps and no usable hand.
    for i in range(30):
        bad_t = [math.nan, math.inf, p.t + 100.0][i % 3]
        out = p.ctrl.step(ControllerInput(p.t, HandsObservation(bad_t, 0, ()), last_input_t_s=bad_t))
        p.log.append((p.t, out))
        p.t += DT_S
    assert p.moving(since=t0) == []
    assert "hand_lost" in p.status.active_safety and "input_stale" in p.status.active_safety
    # A NaN tick time keeps the last good time.
    out = p.ctrl.step(ControllerInput(math.nan, None))
    assert out.status.t_s == pytest.approx(p.t - DT_S) and any(e.type == "bad_tick_time" for e in out.events)


def test_malformed_hands_are_no_hand_not_a_crash():
    import numpy as np

    from app.messages import ControllerInput, Hand, HandsObservation

    p = Pilot().take_off().enter_control()
    p.show().run(0.2).show(pitch_deg=30).run(0.3)
    t0 = p.t
    bad_hands = [Hand(np.zeros((20, 3)), "Right", 0.9), Hand([["a"] * 3] * 21, "Right", 0.9),
                 Hand(None, "Right", 0.9), Hand(np.zeros((21, 3)), "Right", None),  # type: ignore[arg-type]
                 Hand(np.full((21, 3), 0.3), "Right", 0.9, depth_valid=np.ones((21, 2), bool))]
    for i in range(30):
        h = bad_hands[i % len(bad_hands)]
        out = p.ctrl.step(ControllerInput(p.t, HandsObservation(p.t, 0, (h,), operator_index=0), last_input_t_s=p.t))
        p.log.append((p.t, out))
        p.t += DT_S
    assert p.moving(since=t0) == []
    assert p.status.flight_state == "flying"
