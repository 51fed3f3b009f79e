"""Stories with the glove binding profile: discrete, bounded moves; no camera hand at all."""

from __future__ import annotations

import pytest

from app.messages import CommandKind
from tests.scenario.pilot import DT_S, Pilot

GLOVE = {"bindings": {}, "source": {"kind": "glove"}}  # profile auto → glove


def glove_pilot(**cfg) -> Pilot:
    conf = {k: dict(v) for k, v in GLOVE.items()}
    for k, v in cfg.items():
        conf.setdefault(k, {}).update(v)
    return Pilot(config=conf, camera=False)


def test_arm_takeoff_move_and_forced_land():
    p = glove_pilot()
    p.run(0.5)
    assert p.status.active_safety == ()          # no hand checks for a glove
    p.gesture("OS").tick()
    assert [c.kind for _, c in p.commands()] == [CommandKind.ARM] and p.flight == "armed"
    p.gesture("TU").run(2.5)
    assert p.flight == "flying"
    p.gesture("RS").tick()
    assert p.commands()[-1][1].kind == CommandKind.LAND and p.flight == "landing"


def test_a_discrete_move_lasts_its_duration_at_the_speed_level_then_hovers():
    p = glove_pilot()
    p.gesture("TU").run(2.5)
    t0 = p.t
    p.gesture("LD").run(1.5)
    moving = p.moving(since=t0)
    assert moving and moving[-1] - moving[0] == pytest.approx(1.0, abs=DT_S + 1e-6)  # one tick of rounding
    assert all(c.vy_m_s < 0 and c.vx_m_s == 0 for t, c in p.commands(CommandKind.VELOCITY, since=t0))
    # The guard's slew limit (2 m/s²) ramps it up to level 1's 0.2 m/s.
    assert max(-c.vy_m_s for _, c in p.commands(CommandKind.VELOCITY, since=t0)) == pytest.approx(0.2)
    assert p.commands()[-1][1].kind == CommandKind.HOVER
    assert [e.type for e in p.events() if e.type.startswith("move")] == ["move_start", "move_end"]


def test_combined_labels_and_turns():
    p = glove_pilot(bindings={"turn_angle_deg": 30.0})
    p.gesture("TU").run(2.5)
    t0 = p.t
    p.gesture("HF+LD").run(0.5)
    assert p.commands()[-1][1].vx_m_s > 0           # forward
    t1 = p.t
    p.gesture("HF+DM").run(3.0)                     # turn right 30° at 12 °/s = 2.5 s
    yaw = [c.yaw_rate_deg_s for _, c in p.commands(CommandKind.VELOCITY, since=t1)]
    assert yaw and all(y > 0 for y in yaw)
    assert p.events("move_start")[-1].detail["duration_s"] == pytest.approx(2.5)


def test_hover_cancels_a_move_and_disarm_is_refused_in_the_air():
    p = glove_pilot()
    p.gesture("TU").run(2.5)
    p.gesture("UM").run(0.3)
    assert p.commands()[-1][1].vz_m_s > 0
    p.gesture("LF").tick()
    assert p.commands()[-1][1].kind == CommandKind.HOVER
    t0 = p.t
    p.gesture("CF").run(0.5)
    assert p.moving(since=t0) == [] and p.flight == "flying"
    assert p.events("gesture_ignored")[-1].detail["reason"] == "not_armed_on_ground"


def test_glove_silence_hovers_then_lands():
    p = glove_pilot()
    p.gesture("TU").run(2.5)
    p.gesture("RD").run(0.2)
    p.frames = False                                 # the glove stops sending samples
    t_last = p.last_input_t
    p.run(10.5)
    assert max(p.moving()) <= t_last + 0.5
    assert p.first(CommandKind.LAND) - t_last == pytest.approx(10.0, abs=DT_S + 1e-6)


def test_speed_level_scales_the_moves():
    p = glove_pilot(control={"speed_level": 5}, safety={"max_accel_m_s2": 50.0})
    p.gesture("TU").run(2.5)
    p.gesture("RD").run(0.5)
    assert p.commands()[-1][1].vy_m_s == pytest.approx(1.0)


def test_half_fist_reported_separately_combines_within_the_prefix_timeout():
    p = glove_pilot()
    p.gesture("TU").run(2.5)
    p.gesture("HF").run(0.5).gesture("LD").run(0.3)
    assert p.commands()[-1][1].vx_m_s > 0 and p.commands()[-1][1].vy_m_s == 0   # forward, not left
    p.run(1.0)
    p.gesture("HF").run(2.5).gesture("LD").run(0.3)                             # too late: plain LD
    assert p.events("prefix_timeout") and p.commands()[-1][1].vy_m_s < 0
