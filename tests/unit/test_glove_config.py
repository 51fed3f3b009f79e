"""The glove config section's rules."""

from __future__ import annotations

import pytest

from app.config import config_from_dict
from app.errors import ConfigError


def test_defaults_are_valid():
    g = config_from_dict({}).glove
    assert g.baud == 460800 and g.framing == "auto" and g.pre_frames < g.window_frames


@pytest.mark.parametrize("glove, key", [
    ({"framing": "X"}, "glove.framing"),
    ({"baud": 10}, "glove.baud"),
    ({"pre_frames": 300, "window_frames": 200}, "pre_frames"),
    ({"release_deg_s": 500.0, "threshold_deg_s": 300.0}, "release_deg_s"),
    ({"nonsense": 1}, "glove.nonsense"),
])
def test_bad_values_name_the_key(glove, key):
    with pytest.raises(ConfigError, match=key):
        config_from_dict({"glove": glove})
