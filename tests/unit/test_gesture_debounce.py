"""Debounce with an injected clock: hold time, hysteresis (short dropouts), release before re-firing."""

from __future__ import annotations

import pytest

from app.clock import ReplayClock
from app.gestures.debounce import Debouncer

DT = 1 / 30  # frame period of a 30 fps camera


def run(deb: Debouncer, clock: ReplayClock, labels: list[str], conf: float = 0.9):
    events = []
    for label in labels:
        events += deb.update(clock.now_s(), label, conf)
        clock.advance(DT)
    return events


def test_gesture_fires_once_after_it_is_held_for_hold_s():
    clock, deb = ReplayClock(10.0), Debouncer(hold_s=0.3, dropout_s=0.1)
    events = run(deb, clock, ["ONE"] * 30)
    assert len(events) == 1
    ev = events[0]
    assert ev.label == "ONE" and ev.confidence == pytest.approx(0.9) and ev.source == "camera"
    assert ev.t_s - 10.0 == pytest.approx(0.3, abs=DT)
    assert ev.t_s - 10.0 >= 0.3 - 1e-9


def test_too_short_a_hold_never_fires():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.3, dropout_s=0.1)
    assert run(deb, clock, ["ONE"] * 8 + ["NONE"] * 10 + ["ONE"] * 8) == []


def test_a_short_dropout_neither_resets_the_hold_nor_refires():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.3, dropout_s=0.1)
    # held 5 frames, one NONE frame (33 ms < 100 ms), held again: fires at 0.3 s after the start
    events = run(deb, clock, ["ONE"] * 5 + ["NONE"] + ["ONE"] * 5)
    assert [e.label for e in events] == ["ONE"]
    assert events[0].t_s == pytest.approx(9 * DT)  # the first ONE frame 0.3 s after the start
    # after firing, flicker inside the tolerance does not fire it again
    assert run(deb, clock, ["NONE", "TWO", "ONE", "ONE", "NONE", "ONE"] * 5) == []


def test_the_same_gesture_fires_again_only_after_a_release():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.3, dropout_s=0.1)
    first = run(deb, clock, ["OK"] * 15)
    again = run(deb, clock, ["OK"] * 60)
    released = run(deb, clock, ["NONE"] * 4)       # 133 ms > 100 ms: the hold ends
    second = run(deb, clock, ["OK"] * 15)
    assert (len(first), len(again), len(released), len(second)) == (1, 0, 0, 1)


def test_switching_gestures_fires_the_new_one_from_its_own_first_frame():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.3, dropout_s=0.1)
    run(deb, clock, ["OK"] * 15)
    t_switch = clock.now_s()
    events = run(deb, clock, ["ONE"] * 15)
    assert [e.label for e in events] == ["ONE"]
    assert events[0].t_s - t_switch == pytest.approx(0.3, abs=DT + 1e-9)


def test_missing_frames_longer_than_the_tolerance_end_the_hold():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.3, dropout_s=0.1)
    assert len(run(deb, clock, ["FIVE"] * 12)) == 1
    clock.advance(0.5)                              # no frames at all for 0.5 s (hand out of view)
    assert len(run(deb, clock, ["FIVE"] * 12)) == 1  # a new hold: fires again


def test_none_never_fires_and_confidence_is_the_mean_over_the_hold():
    clock, deb = ReplayClock(), Debouncer(hold_s=0.1, dropout_s=0.05)
    assert run(deb, clock, ["NONE"] * 30) == []
    events = []
    for c in (0.8, 1.0, 0.9, 0.7):
        events += deb.update(clock.now_s(), "TWO", c)
        clock.advance(DT)
    assert len(events) == 1 and events[0].confidence == pytest.approx(0.85)  # mean of the 4 frames


def test_time_going_backwards_resets():
    deb = Debouncer(hold_s=0.3, dropout_s=0.1)
    for i in range(5):
        deb.update(5.0 + i * DT, "ONE", 0.9)
    assert deb.update(0.0, "ONE", 0.9) == []        # a new recording starts: the hold restarts at 0
    assert deb.update(0.1, "ONE", 0.9) == []
    assert deb.update(0.2, "ONE", 0.9) == []
    assert len(deb.update(0.3, "ONE", 0.9)) == 1


def test_zero_hold_fires_on_the_first_frame_and_bad_settings_are_refused():
    deb = Debouncer(hold_s=0.0, dropout_s=0.0)
    assert len(deb.update(0.0, "FIST", 1.0)) == 1
    with pytest.raises(ValueError):
        Debouncer(hold_s=-1.0)
