"""Properties of the control path (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.config import config_from_dict
from app.control.mapping import SpeedLimits, channels_from_pose, dead_zone_saturate, setpoint_from_channels
from app.control.pose import hand_angles
from app.messages import (CommandKind, ControllerInput, DepthSource, GestureEvent, Hand, HandsObservation,
                          PoseAngles)
from tests.scenario.pilot import Pilot, hand_landmarks

CFG = config_from_dict({})  # the defaults; the controller under test differs only in countdown length
LIMITS = SpeedLimits.from_vehicle(CFG.vehicle)

def flying_in_control() -> Pilot:
    """A fresh controller, flying in Control mode, engaged (the real path: gestures and replies)."""
    p = Pilot(config={"bindings": {"control_countdown_s": 0.5}}, takeoff_delay_s=0.1).take_off().enter_control()
    p.show().run(0.2)
    assert p.status.engaged
    return p


weird = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                  st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e308, -1e308, 1e-308]))
landmarks = st.one_of(
    st.lists(weird, min_size=63, max_size=63).map(lambda v: np.array(v).reshape(21, 3)),
    st.tuples(st.floats(-90, 90), st.floats(-90, 90), st.floats(-180, 180), st.floats(0.01, 3.0),
              st.sampled_from(["Left", "Right"]))
    .map(lambda a: hand_landmarks(a[0], a[1], a[2], a[3], a[4])),
    st.just(None),
)
hand = st.tuples(landmarks, st.sampled_from(["Left", "Right", "", "?"]), weird, st.booleans())
tick = st.tuples(st.one_of(st.none(), st.lists(hand, max_size=2)),             # observation
                 st.floats(0.0, 0.2),                                          # dt to the next tick
                 st.floats(0.0, 0.3),                                          # observation age
                 st.lists(st.sampled_from(["TWO", "OK", "ONE", "ROCK", "FIVE", "THUMBS_UP", "junk"]), max_size=2))


def _within(c) -> bool:
    vals = (c.vx_m_s, c.vy_m_s, c.vz_m_s, c.yaw_rate_deg_s)
    caps = (LIMITS.max_speed_m_s, LIMITS.max_speed_m_s, LIMITS.max_climb_m_s, LIMITS.max_yaw_rate_deg_s)
    return all(math.isfinite(v) and abs(v) <= cap + 1e-12 for v, cap in zip(vals, caps))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(tick, min_size=1, max_size=40))
def test_commands_are_always_finite_within_limits_and_never_from_an_old_observation(ticks):
    p = flying_in_control()
    ctrl, t = p.ctrl, p.t
    last_hand_obs_t = -math.inf
    for obs_spec, dt, age, labels in ticks:
        obs = None
        if obs_spec is not None:
            hands = tuple(Hand(lm, hd, sc, depth_source=DepthSource.MEASURED if dv else DepthSource.INVALID)
                          for lm, hd, sc, dv in obs_spec)
            obs = HandsObservation(t - age, 0, hands, operator_index=0 if hands else None)
            if hands:
                last_hand_obs_t = max(last_hand_obs_t, t - age)
        out = ctrl.step(ControllerInput(t, obs, tuple(GestureEvent(t, g, 0.9) for g in labels),
                                        last_input_t_s=t if obs is not None else None))
        for c in out.commands:
            assert _within(c), c
            if c.kind == CommandKind.VELOCITY:
                assert c.vx_m_s or c.vy_m_s or c.vz_m_s or c.yaw_rate_deg_s
                # Never a non-zero setpoint computed from an old (or no) observation.
                assert t - last_hand_obs_t <= CFG.control.max_observation_age_s + 1e-9
        assert sum(c.kind in (CommandKind.VELOCITY, CommandKind.HOVER) for c in out.commands) <= 1
        st_ = out.status
        for v in (st_.channels.roll_norm, st_.channels.pitch_norm, st_.channels.yaw_norm, st_.channels.throttle_norm):
            assert math.isfinite(v) and -1.0 <= v <= 1.0
        t += dt


@given(st.floats(allow_nan=False, allow_infinity=True), st.floats(0, 45), st.floats(1, 90))
def test_dead_zone_is_symmetric(x, dz, sat):
    if dz >= sat:
        dz, sat = sat / 2, sat
    assert dead_zone_saturate(-x, dz, sat) == -dead_zone_saturate(x, dz, sat)
    # Non-finite input is no measurement: 0. Otherwise zero exactly inside the dead zone.
    assert (dead_zone_saturate(x, dz, sat) == 0.0) == (not math.isfinite(x) or abs(x) <= dz)


@given(st.floats(-89, 89), st.floats(-89, 89), st.floats(-179, 179), st.floats(0.05, 1.0))
def test_channels_are_odd_in_each_angle(roll, pitch, yaw, depth):
    c = CFG.control
    a = channels_from_pose(PoseAngles(roll, pitch, yaw, depth), c)
    b = channels_from_pose(PoseAngles(-roll, -pitch, -yaw, c.depth_min_m + c.depth_max_m - depth), c)
    assert (a.roll_norm, a.pitch_norm, a.yaw_norm, a.throttle_norm) == \
        (-b.roll_norm, -b.pitch_norm, -b.yaw_norm, -b.throttle_norm) or \
        max(abs(a.throttle_norm + b.throttle_norm), 0) < 1e-9


@given(st.integers(0, 2), st.floats(15.01, 29.9), st.floats(0.05, 5.0), st.sampled_from([-1, 1]),
       st.integers(1, 5), st.sampled_from(["Left", "Right"]))
def test_control_is_strictly_monotonic_in_each_angle_inside_the_live_band(axis, a, step, sign, level, handedness):
    """From landmarks through hand_angles, dead zone and speed level to the setpoint component."""
    b = min(a + step, 29.99)
    if b <= a:
        return
    comp = ["vy_m_s", "vx_m_s", "yaw_rate_deg_s"][axis]

    def sp(angle: float) -> float:
        kw = [{"roll_deg": angle}, {"pitch_deg": angle}, {"yaw_deg": angle}][axis]
        pose = PoseAngles(*hand_angles(hand_landmarks(handedness=handedness, **kw), handedness))
        return getattr(setpoint_from_channels(channels_from_pose(pose, CFG.control), level, LIMITS, 0.0), comp)

    lo, hi = (a, b) if sign > 0 else (-b, -a)
    assert sp(lo) < sp(hi)


@given(st.floats(0.15 + 0.06, 0.60 - 0.01), st.floats(0.001, 0.2))
def test_throttle_is_monotonic_in_depth_inside_the_live_band(d, step):
    c = CFG.control
    hi = min(d + step, c.depth_max_m - 1e-6)
    if hi <= d or abs(d - 0.375) < 0.0563 or abs(hi - 0.375) < 0.0563 or (d < 0.375 < hi):
        return
    f = lambda x: channels_from_pose(PoseAngles(0, 0, 0, x), c).throttle_norm
    assert f(d) < f(hi)


# Any mix of unusable input, tick after tick: the hand gone, a low score, no depth, NaN landmarks,
# or no new frame at all. Whatever the order (each cause alone may last less than land_after_s),
# the drone hovers from the first such tick and a LAND goes out by land_after_s after the first
# safety hover (the hand-lost hover starts hover_after_s late), never a velocity in between.
UNUSABLE = ("gone", "low", "nodepth", "nan", "skip")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(UNUSABLE), min_size=330, max_size=330))
def test_any_mix_of_unusable_input_hovers_at_once_then_lands(kinds):
    p = flying_in_control()
    p.show(pitch_deg=30).run(0.5)
    assert p.moving()
    t0 = p.t
    for i, kind in enumerate(["gone"] + kinds[1:]):
        p.frames = kind != "skip"
        if kind == "gone":
            p.hide()
        elif kind == "low":
            p.show(pitch_deg=30, score=0.1)
        elif kind == "nodepth":
            p.show(pitch_deg=30, depth_valid=False)
        elif kind == "nan":
            p.show(pitch_deg=math.nan)
        p.tick()
        if p.first(CommandKind.LAND, since=t0) is not None:
            break
    assert p.moving(since=t0) == []
    t_land = p.first(CommandKind.LAND, since=t0)
    land_by = t0 + CFG.safety.hover_after_s + CFG.safety.land_after_s + 2 / 30.0
    assert t_land is not None and t_land <= land_by, (t_land, land_by)
