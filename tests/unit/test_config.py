"""Configuration: validation errors name the key and the allowed range; defaults ship as YAML."""

from __future__ import annotations

import dataclasses

import pytest

from app.cli import main as cli_main
from app.config import config_from_dict, load_config
from app.config.schema import AppConfig
from app.errors import ConfigError
from app.paths import PACKAGE_DIR

DEFAULT_YAML = PACKAGE_DIR / "config" / "default.yaml"


def test_defaults_are_valid_and_frozen():
    cfg = load_config(None)
    assert cfg.loop.control_rate_hz == 30.0 and cfg.vehicle.kind == "sim"
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.loop.control_rate_hz = 10.0  # type: ignore[misc]


def test_unknown_key_names_the_dotted_key_and_the_known_ones():
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"loop": {"control_rate": 30}})
    msg = str(exc.value)
    assert "loop.control_rate" in msg and "unknown key" in msg and "control_rate_hz" in msg
    with pytest.raises(ConfigError, match="colour: unknown key"):
        config_from_dict({"colour": {}})


def test_wrong_type_names_key_and_range():
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"loop": {"control_rate_hz": "fast"}})
    msg = str(exc.value)
    assert "loop.control_rate_hz" in msg and "expected a number" in msg and "5.0..200.0" in msg
    with pytest.raises(ConfigError, match="vehicle.sim.max_speed_m_s: expected a number"):
        config_from_dict({"vehicle": {"sim": {"max_speed_m_s": True}}})
    with pytest.raises(ConfigError, match="loop.lag_window_steps: expected an integer"):
        config_from_dict({"loop": {"lag_window_steps": 2.5}})


def test_out_of_range_names_key_and_allowed_range_with_unit():
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"loop": {"control_rate_hz": 1000}})
    msg = str(exc.value)
    assert "loop.control_rate_hz" in msg and "out of range" in msg and "5.0..200.0 Hz" in msg
    with pytest.raises(ConfigError, match=r"vehicle.command_timeout_s: .*0.05..2.0 s"):
        config_from_dict({"vehicle": {"command_timeout_s": 5.0}})


def test_choices_and_nan_rejected():
    with pytest.raises(ConfigError, match="vehicle.kind: 'drone' is not allowed; allowed: one of 'sim'"):
        config_from_dict({"vehicle": {"kind": "drone"}})
    with pytest.raises(ConfigError, match="finite"):
        config_from_dict({"loop": {"replay_tail_s": float("nan")}})


def test_cross_field_rule_in_sim_vehicle():
    with pytest.raises(ConfigError, match="vehicle.sim: battery_critical_pct"):
        config_from_dict({"vehicle": {"sim": {"battery_low_pct": 10.0, "battery_critical_pct": 15.0}}})


def test_yaml_file_errors_name_the_file(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("loop:\n  control_rate_hz: 0.5\n")
    with pytest.raises(ConfigError, match=r"c.yaml: loop.control_rate_hz"):
        load_config(p)
    p.write_text("loop: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")


def test_partial_file_overrides_only_its_keys(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("vehicle:\n  sim:\n    max_speed_m_s: 3.5\n")
    cfg = load_config(p)
    assert cfg.vehicle.sim.max_speed_m_s == 3.5
    assert cfg.vehicle.sim.max_climb_m_s == AppConfig().vehicle.sim.max_climb_m_s


def test_shipped_default_yaml_matches_the_dataclass_defaults():
    """default.yaml writes out every setting with its default value (comments may lag behind)."""
    import yaml

    from app.config import config_to_dict

    hint = "app/config/default.yaml is out of date: run `handpilot config show --update`"
    written = yaml.safe_load(DEFAULT_YAML.read_text())
    assert written == config_to_dict(AppConfig()), hint
    assert load_config(DEFAULT_YAML) == AppConfig(), hint


def test_config_check_command_exit_codes(tmp_path, capsys):
    good = tmp_path / "good.yaml"
    good.write_text("loop:\n  control_rate_hz: 50\n")
    assert cli_main(["config", "check", str(good)]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle:\n  max_speed_m_s: 99\n")
    assert cli_main(["config", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "vehicle.max_speed_m_s" in err and "0.05..10.0 m/s" in err


def test_config_show_prints_loadable_yaml_and_the_reference(tmp_path, capsys):
    over = tmp_path / "o.yaml"
    over.write_text("loop:\n  control_rate_hz: 45\n")
    assert cli_main(["config", "show", "--config", str(over)]) == 0
    out = capsys.readouterr().out
    shown = tmp_path / "shown.yaml"
    shown.write_text(out)
    assert load_config(shown).loop.control_rate_hz == 45.0
    assert cli_main(["config", "show", "--doc"]) == 0
    doc = capsys.readouterr().out
    assert "| `vehicle.sim.velocity_time_constant_s` | `0.3` | s | 0.01..5.0 |" in doc
