from __future__ import annotations

import math

import pytest

from app.config import config_from_dict
from app.control.mapping import (SpeedLimits, channels_from_pose, dead_zone_saturate, depth_to_throttle,
                                 effective_level, is_neutral, setpoint_from_channels)
from app.errors import ConfigError
from app.messages import ControlChannels, PoseAngles


def test_dead_zone_and_saturation_defaults():
    assert dead_zone_saturate(15.0, 15, 30) == 0.0
    assert dead_zone_saturate(-15.0, 15, 30) == 0.0
    assert dead_zone_saturate(22.5, 15, 30) == pytest.approx(0.5)
    assert dead_zone_saturate(-22.5, 15, 30) == pytest.approx(-0.5)
    assert dead_zone_saturate(30.0, 15, 30) == 1.0
    assert dead_zone_saturate(-80.0, 15, 30) == -1.0
    assert dead_zone_saturate(math.nan, 15, 30) == 0.0
    assert dead_zone_saturate(math.inf, 15, 30) == 0.0


def test_throttle_closer_is_descend():
    assert depth_to_throttle(0.15, 0.15, 0.60) == pytest.approx(-1.0)
    assert depth_to_throttle(0.60, 0.15, 0.60) == pytest.approx(1.0)
    assert depth_to_throttle(0.375, 0.15, 0.60) == pytest.approx(0.0)
    assert depth_to_throttle(0.05, 0.15, 0.60) == -1.0 and depth_to_throttle(2.0, 0.15, 0.60) == 1.0
    assert math.isnan(depth_to_throttle(math.nan, 0.15, 0.60))
    cfg = config_from_dict({}).control
    # Dead zone 0.25 on the normalised throttle: 0.375 ± 0.056 m is neutral.
    assert channels_from_pose(PoseAngles(0, 0, 0, 0.42), cfg).throttle_norm == 0.0
    assert channels_from_pose(PoseAngles(0, 0, 0, 0.60), cfg).throttle_norm == 1.0
    assert channels_from_pose(PoseAngles(0, 0, 0, 0.15), cfg).throttle_norm == -1.0
    assert channels_from_pose(PoseAngles(0, 0, 0, math.nan), cfg).throttle_norm == 0.0


def test_channel_mapping_and_speed_levels():
    limits = SpeedLimits(1.0, 0.5, 60.0)
    ch = ControlChannels(roll_norm=1.0, pitch_norm=-0.5, yaw_norm=0.25, throttle_norm=-1.0)
    for level in range(1, 6):
        sp = setpoint_from_channels(ch, level, limits, 3.0)
        k = level / 5
        assert (sp.vx_m_s, sp.vy_m_s, sp.vz_m_s, sp.yaw_rate_deg_s) == pytest.approx((-0.5 * k, 1.0 * k, -0.5 * k, 15 * k))
        assert sp.t_s == 3.0
    assert effective_level(4, safe_mode=True) == 1 and effective_level(9, False) == 5 and effective_level(0, False) == 1


def test_neutral_means_every_channel_inside_its_dead_zone():
    assert is_neutral(ControlChannels())
    assert not is_neutral(ControlChannels(yaw_norm=0.01))


def test_config_rejects_inverted_ranges():
    with pytest.raises(ConfigError, match="dead_zone_deg"):
        config_from_dict({"control": {"dead_zone_deg": 30, "saturation_deg": 20}})
    with pytest.raises(ConfigError, match="depth_min_m"):
        config_from_dict({"control": {"depth_min_m": 0.7, "depth_max_m": 0.6}})
    with pytest.raises(ConfigError, match="control.filter"):
        config_from_dict({"control": {"filter": "kalman"}})
