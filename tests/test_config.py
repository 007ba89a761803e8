"""DiagnoserConfig: defaults, validation naming the field, TOML round trip."""

import dataclasses

import pytest

from airspeed_fdi.config import DiagnoserConfig


def test_defaults_are_the_papers_scheme():
    c = DiagnoserConfig()
    assert (c.gamma1, c.gamma2, c.hold_fraction) == (3000.0, 100.0, 0.5)
    assert c.observer_model == "one" and c.null_scale == "h1" and c.alarm_rule == "paper"


def test_every_field_has_unit_and_description():
    for f in dataclasses.fields(DiagnoserConfig):
        assert "unit" in f.metadata and f.metadata["description"], f.name


@pytest.mark.parametrize(("field", "value", "match"), [
    ("glrt_window", 2, "glrt_window: must be >= 3"),
    ("glrt_window", 7.5, "glrt_window: expected an integer"),
    ("ekf_r", -1.0, "ekf_r: must be > 0"),
    ("ekf_q_wind_speed", -1e-3, "ekf_q_wind_speed: must be >= 0"),
    ("mass", 0.0, "mass: must be > 0"),
    ("gamma1", float("nan"), "gamma1: must be finite"),
    ("hold_fraction", 1.5, "hold_fraction: must be <= 1"),
    ("alarm_rule", "vote", "alarm_rule: 'vote' is not one of"),
    ("observer_gain", True, "observer_gain: expected a number"),
])
def test_bad_values_raise_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        DiagnoserConfig(**{field: value})


def test_toml_round_trip(tmp_path):
    c = DiagnoserConfig(gamma1=1234.5, glrt_window=30, observer_model="two")
    path = tmp_path / "c.toml"
    c.to_toml(path)
    assert DiagnoserConfig.from_toml(path) == c


def test_toml_top_level_table_and_unknown_key(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("gamma2 = 55.0\n")
    assert DiagnoserConfig.from_toml(path).gamma2 == 55.0
    path.write_text("[diagnoser]\ngamma2 = 55.0\ngama1 = 3.0\n")
    with pytest.raises(ValueError, match=r"c\.toml: unknown DiagnoserConfig key\(s\): gama1"):
        DiagnoserConfig.from_toml(path)


def test_unreadable_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("gamma1 = = 3")
    with pytest.raises(ValueError, match="broken.toml: cannot read"):
        DiagnoserConfig.from_toml(path)
