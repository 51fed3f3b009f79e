from __future__ import annotations

from app.config.sections.safety import SafetyConfig
from app.messages import Event, Telemetry, VehicleState
from app.safety import events as ev
from app.safety.checks import HandStatus, SafetyChecks

HAND = HandStatus(True, 0.9, True)
NO_HAND = HandStatus(False, 0.0, False)


def run(c: SafetyChecks, t: float, hand=HAND, *, disarmed=False, control=False, last_input=None, tel=None,
        airborne=True):
    return c.evaluate(t, airborne=airborne, disarmed=disarmed, control_mode=control, hand=hand,
                      last_input_t_s=t if last_input is None else last_input, telemetry=tel)


def test_hand_lost_then_long():
    c = SafetyChecks(SafetyConfig(), hand_checks=True)
    c.note_hand(1.0)
    assert run(c, 1.0) == frozenset()
    assert run(c, 1.49, NO_HAND) == frozenset()
    assert run(c, 1.5, NO_HAND) == {ev.HAND_LOST}
    assert run(c, 11.0, NO_HAND) == {ev.HAND_LOST, ev.HAND_LOST_LONG}
    c.note_hand(11.1)
    assert run(c, 11.1) == frozenset()


def test_no_hand_checks_on_the_ground_or_for_the_glove():
    c = SafetyChecks(SafetyConfig(), hand_checks=True)
    assert run(c, 0.0, NO_HAND, disarmed=True) == frozenset()
    assert run(c, 20.0, NO_HAND, disarmed=True) == frozenset()
    g = SafetyChecks(SafetyConfig(), hand_checks=False)
    assert run(g, 0.0, NO_HAND) == frozenset() and run(g, 20.0, NO_HAND, control=True) == frozenset()


def test_input_stale_from_the_newest_input_time():
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    assert run(c, 5.0, last_input=4.6) == frozenset()
    assert run(c, 5.0, last_input=4.5) == {ev.INPUT_STALE}
    assert run(c, 15.0, last_input=5.0) == {ev.INPUT_STALE, ev.INPUT_STALE_LONG}
    # No input ever: counted from the first evaluation.
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    c.evaluate(0.0, airborne=False, disarmed=False, control_mode=False, hand=NO_HAND, last_input_t_s=None, telemetry=None)
    assert ev.INPUT_STALE in c.evaluate(0.6, airborne=False, disarmed=False, control_mode=False, hand=NO_HAND,
                                        last_input_t_s=None, telemetry=None)


def test_confidence_and_depth_only_in_control_mode():
    c = SafetyChecks(SafetyConfig(), hand_checks=True)
    low = HandStatus(True, 0.2, False)
    c.note_hand(0.0)
    assert run(c, 0.0, low) == frozenset()
    assert run(c, 0.0, low, control=True) == {ev.CONFIDENCE_LOW, ev.DEPTH_INVALID}
    assert run(c, 0.0, HandStatus(True, float("nan"), True), control=True) == {ev.CONFIDENCE_LOW}


def test_lagging_until_recovered_and_sustained():
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    c.on_event(Event(1.0, "lagging"))
    assert run(c, 1.0) == {ev.LOOP_LAGGING}
    assert run(c, 4.0) == {ev.LOOP_LAGGING, ev.LOOP_LAGGING_SUSTAINED}
    c.on_event(Event(4.1, "lag_recovered"))
    assert run(c, 4.1) == frozenset()


def test_link_battery_geofence():
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    c.on_event(Event(1.0, "link_lost"))
    assert run(c, 1.0) == {ev.LINK_LOST}
    c.on_event(Event(2.0, "link_restored"))
    assert run(c, 2.0) == frozenset()
    assert run(c, 2.1, tel=Telemetry(2.1, VehicleState.FLYING, link_ok=False)) == {ev.LINK_LOST}
    assert run(c, 3.0, tel=Telemetry(3.0, VehicleState.FLYING, battery_pct=14.0)) == {ev.BATTERY_LOW}
    assert run(c, 3.1, tel=Telemetry(3.1, VehicleState.FLYING, battery_pct=17.0)) == {ev.BATTERY_LOW}  # hysteresis
    assert run(c, 3.2, tel=Telemetry(3.2, VehicleState.FLYING, battery_pct=95.0)) == frozenset()
    c.on_event(Event(3.3, "battery_low"))
    assert run(c, 3.3) == {ev.BATTERY_LOW}
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    assert run(c, 1.0, tel=Telemetry(1.0, VehicleState.FLYING, altitude_m=10.5)) == {ev.GEOFENCE}
    assert run(c, 1.0, tel=Telemetry(1.0, VehicleState.FLYING, position_m=(25.0, 25.0, 1.0))) == {ev.GEOFENCE}
    assert run(c, 1.0, tel=Telemetry(1.0, VehicleState.FLYING, position_m=(5.0, 5.0, 1.0), altitude_m=2.0)) == frozenset()
    assert run(c, 1.0, tel=Telemetry(1.0, VehicleState.FLYING, altitude_m=float("nan"))) == frozenset()


def test_latched_events_clear_only_when_disarmed():
    c = SafetyChecks(SafetyConfig(), hand_checks=False)
    c.latch(ev.EMERGENCY_GESTURE)
    c.on_event(Event(0.0, "failsafe"))
    assert run(c, 1.0) == {ev.EMERGENCY_GESTURE, ev.VEHICLE_FAILSAFE}
    assert run(c, 100.0, last_input=100.0) == {ev.EMERGENCY_GESTURE, ev.VEHICLE_FAILSAFE}
    assert run(c, 101.0, disarmed=True) == frozenset()
