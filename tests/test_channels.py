"""Residual channels as configuration: the channel list of a DiagnoserConfig, the
[diagnoser.channels.rN] TOML tables and the legacy flat keys mapping onto one another, the
registries, bad configurations (ValueError naming the field) and a detector beside the GLRT
running on the streaming path."""

import math
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.channels import (
    DETECTOR_KINDS,
    RESIDUAL_KINDS,
    DetectorConfig,
    ResidualSample,
)
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser, kernel_available
from airspeed_fdi.synthetic import synthetic_flight

ROOT = Path(__file__).resolve().parents[1]
# the paper scheme calibrated for the Banshee (the shipped file before v2): the channel
# mapping of the paper detection
BANSHEE = ROOT / "models" / "presets" / "paper_banshee.toml"
DT = 0.1


def _toml(tmp_path, text):
    path = tmp_path / "d.toml"
    path.write_text(text)
    return path


def test_channel_list_reflects_the_flat_fields():
    c = DiagnoserConfig.from_toml(BANSHEE)
    names = [ch.name for ch in c.channels]
    assert names == ["r1", "r2", "r3"]
    assert [ch.residual for ch in c.channels] == ["wind_ekf", "thrust_observer", "gps_thrust"]
    assert [ch.needs_gps for ch in c.channels] == [True, False, True]
    assert [ch.threshold for ch in c.channels] == [c.gamma1, c.gamma2, c.gamma3]
    assert c.channels[1].whitening == (c.r2_ar1, c.r2_ar2)
    primary = c.channels[0].detectors[0]
    assert primary.kind == "cauchy_glrt"
    assert primary.params().window == c.glrt_window == 25
    assert primary.params().null_scale == c.null_scale == "refit"


def test_channel_tables_give_the_same_config_as_the_flat_keys(tmp_path):
    flat = DiagnoserConfig.from_toml(BANSHEE)
    text = BANSHEE.read_text()
    for key in ("gamma1", "gamma2", "r1_ar1", "r1_ar2", "glrt_window", "null_scale"):
        text = "\n".join(line for line in text.splitlines()
                         if not line.startswith(f"{key} "))
    text += """
[diagnoser.channels.r1]
whitening = [0.401, 0.276]
detectors = [{kind = "cauchy_glrt", threshold = 2.41e15, window = 25, null_scale = "refit"}]

[diagnoser.channels.r2]
threshold = 1.7e9
"""
    assert DiagnoserConfig.from_toml(_toml(tmp_path, text)) == flat


def test_banshee_toml_gives_identical_results_through_the_channels():
    """The shipped file loads unchanged; its config rebuilt from its own dict is equal and
    diagnoses a faulty flight identically (same records)."""
    c = DiagnoserConfig.from_toml(BANSHEE)
    again = DiagnoserConfig.from_dict(c.to_dict())
    assert again == c
    tel = synthetic_flight(300.0, DT, seed=2, fault="step", onset=200.0, magnitude=10.0)
    a, b = Diagnoser(c).run(tel, DT), Diagnoser(again).run(tel, DT)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


@pytest.mark.parametrize(("table", "match"), [
    ('[diagnoser.channels.r4]\nthreshold = 10.0\n', r"diagnoser\.channels\.r4: unknown channel"),
    ('[diagnoser.channels.r1]\ngain = 1.0\n', r"diagnoser\.channels\.r1\.gain: unknown key"),
    ('[diagnoser.channels.r1]\ndetectors = [{kind = "cusum", threshold = 5.0}]\n',
     r"channels\.r1\.detectors\[0\]\.kind: unknown detector kind 'cusum'"),
    ('[diagnoser.channels.r2]\ndetectors = [{kind = "cauchy_glrt", threshold = 5.0, '
     'window = 2}]\n', r"channels\.r2\.detectors\[0\]\.window"),
    ('[diagnoser.channels.r2]\ndetectors = [{kind = "step_glr", threshold = 5.0, '
     'sigma = -1.0}]\n', r"channels\.r2\.detectors\[0\]\..*sigma"),
    ('[diagnoser.channels.r2]\ndetectors = [{kind = "step_glr", threshold = -5.0}]\n',
     r"channels\.r2\.detectors\[0\]\.threshold: must be a positive number"),
    ('[diagnoser.channels.r1]\nwhitening = [0.1, 0.2, 0.3]\n', r"r1\.whitening"),
    ('[diagnoser.channels.r3]\nresidual = "wind_ekf"\n', r"r3\.residual"),
    ('[diagnoser.channels.r1]\nthreshold = 5.0\n[diagnoser.channels.r2]\n'
     'detectors = [{kind = "cauchy_glrt", threshold = 5.0, window = 30}]\n'
     '[diagnoser.channels.r3]\ndetectors = [{kind = "cauchy_glrt", threshold = 5.0, '
     'window = 40}]\n', r"glrt_window = 40 differs from 30"),
])
def test_bad_channel_tables_raise_naming_the_field(tmp_path, table, match):
    with pytest.raises(ValueError, match=match):
        DiagnoserConfig.from_toml(_toml(tmp_path, "[diagnoser]\n" + table))


def test_flat_key_and_channel_table_must_agree(tmp_path):
    text = "[diagnoser]\ngamma1 = 10.0\n[diagnoser.channels.r1]\nthreshold = 20.0\n"
    with pytest.raises(ValueError, match="gamma1 = 10.0 and the channel tables' 20.0"):
        DiagnoserConfig.from_toml(_toml(tmp_path, text))


@pytest.mark.parametrize(("field", "value", "match"), [
    ("ekf_r", -0.25, "DiagnoserConfig.ekf_r"),  # a negative variance
    ("glrt_window", 2, "DiagnoserConfig.glrt_window"),
    ("slope_window", 2, "DiagnoserConfig.slope_window"),
    ("alarm_rule", "any_one", "DiagnoserConfig.alarm_rule"),
])
def test_bad_flat_values_raise_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        DiagnoserConfig(**{field: value})


def test_registries_hold_the_built_in_kinds():
    assert {"wind_ekf", "thrust_observer", "gps_thrust"} <= set(RESIDUAL_KINDS)
    assert {"cauchy_glrt", "step_glr", "ramp_glr", "variance_drop"} <= set(DETECTOR_KINDS)
    s = ResidualSample(1.0, 2.0, 50.0, 47.5)
    assert [RESIDUAL_KINDS[k].value(s) for k in ("wind_ekf", "thrust_observer",
                                                  "gps_thrust")] == [1.0, 2.0, 2.5]
    assert DETECTOR_KINDS["cauchy_glrt"].compiled and not DETECTOR_KINDS["step_glr"].compiled


def test_a_step_glr_beside_the_glrt_runs_on_the_streaming_path(tmp_path):
    """A registered detector from airspeed_fdi.detectors, configured in TOML on R2: the
    diagnoser falls back to the objects, the record's g2 stays the GLRT's statistic, and the
    channel decision d2 is H1 when the step GLR reaches its threshold alone."""
    text = ("[diagnoser]\nsettle_time = 50.0\ngamma1 = 1e300\ngamma2 = 1e300\n"
            "gamma3 = 1e300\n[diagnoser.channels.r2]\ndetectors = ["
            '{kind = "step_glr", threshold = 80.0, window = 50, sigma = 0.5}]\n')
    c = DiagnoserConfig.from_toml(_toml(tmp_path, text))
    assert c.extra_detector_configs == (("r2", DetectorConfig(
        "step_glr", 80.0, (("sigma", 0.5), ("window", 50)))),)
    assert DiagnoserConfig.from_dict(c.to_dict()) == c
    tel = synthetic_flight(250.0, DT, seed=5, fault="step", onset=150.0, magnitude=8.0)
    d = Diagnoser(c)
    out = d.run(tel, DT)
    assert d._compiled() is None  # the kernel has no step GLR: the streaming path ran
    plain = Diagnoser(c.replace(extra_detectors="")).run(tel, DT)
    t = out["time"]
    # the same GLRT statistic until the step GLR's decision holds the observer
    assert np.array_equal(out["g2"][t < 150.0], plain["g2"][t < 150.0])
    assert out["g2"][-1] == d.glrts[1].statistic
    assert not out["d2"][t < 150.0].any() and out["d2"][(t >= 150.0) & (t < 155.0)].any()
    assert not plain["d2"].any()
    assert math.isfinite(d.glrts[1].statistic)


@pytest.mark.skipif(not kernel_available(), reason="needs numba")
def test_the_shipped_configuration_uses_the_kernel():
    d = Diagnoser(DiagnoserConfig.from_toml(BANSHEE))
    assert d._compiled() is not None


def test_extra_detectors_as_the_fmu_string_parameter():
    """The FMU sets extra detectors as one String parameter: JSON, canonicalised."""
    text = '[["r2", {"threshold": 80, "kind": "step_glr", "window": 50}]]'
    c = DiagnoserConfig(extra_detectors=text)
    assert c.extra_detector_configs == (("r2", DetectorConfig("step_glr", 80.0,
                                                              (("window", 50),))),)
    assert c == DiagnoserConfig(extra_detectors=c.extra_detector_configs)
    assert c.channels[1].detectors[1].kind == "step_glr" and not c.channels[1].compiled
    with pytest.raises(ValueError, match=r"DiagnoserConfig\.extra_detectors: not valid JSON"):
        DiagnoserConfig(extra_detectors="[r2")
    with pytest.raises(ValueError, match=r"extra_detectors\[0\]: unknown channel 'r9'"):
        DiagnoserConfig(extra_detectors='[["r9", {"kind": "step_glr", "threshold": 1}]]')
