"""models/presets/v2_drift_banshee.toml: diagnoser v2 with the adaptation drift, calibrated.

The preset is the shipped design plus ``r2.theta_drift`` with every threshold from the tail
calibration (docs/evaluation.md, "The adaptation drift on held-out hours"): its thresholds are
its own [calibration] record, its detectors are the drift configuration's, and everything
but the thresholds, the hold level and the drift's fields is the shipped file's.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.v2_channels import v2_detector_names

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "models" / "presets" / "v2_drift_banshee.toml"
SHIPPED = ROOT / "models" / "diagnoser_banshee.toml"
REFERENCE = ROOT / "tests" / "reference"

#: what the drift's calibration may change against the shipped file
CALIBRATED = {"hold_fraction", "v2_drift_horizon_s", "v2_drift_reference_s",
              "v2_drift_average_s", "v2_drift_sigma"}


@pytest.fixture(scope="module")
def preset() -> DiagnoserConfig:
    return DiagnoserConfig.from_toml(PRESET)


def _inputs(case: str) -> dict[str, np.ndarray]:
    with open(REFERENCE / f"{case}_in.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_the_preset_runs_the_drift_at_the_stated_spans(preset: DiagnoserConfig) -> None:
    assert preset.detection == "v2"
    assert (preset.v2_drift_horizon_s, preset.v2_drift_reference_s,
            preset.v2_drift_average_s) == (60.0, 60.0, 10.0)
    assert preset.v2_drift_sigma == pytest.approx(0.874e-3, rel=0, abs=1e-12)
    assert v2_detector_names(preset)[-1] == "r2.theta_drift"


def test_every_threshold_is_its_calibration_record(preset: DiagnoserConfig) -> None:
    record = tomllib.loads(PRESET.read_text())["calibration"]
    detectors = record["detectors"]
    assert tuple(detectors) == v2_detector_names(preset)
    for name, fit in detectors.items():
        assert getattr(preset, "threshold_" + name.replace(".", "_")) == fit["threshold"], name
        assert fit["point"] <= fit["threshold"], name  # the upper confidence bound
    assert record["per_detector_per_hour"] * len(detectors) == pytest.approx(
        record["false_alarm_per_hour"], rel=1e-12)
    assert record["hours"] > 300.0


def test_everything_else_is_the_shipped_design(preset: DiagnoserConfig) -> None:
    shipped = DiagnoserConfig.from_toml(SHIPPED)
    differ = {f.name for f in dataclasses.fields(DiagnoserConfig)
              if getattr(preset, f.name) != getattr(shipped, f.name)}
    assert {n for n in differ if not n.startswith("threshold_")} <= CALIBRATED
    assert shipped.v2_drift_horizon_s == 0.0  # the default stays without the drift


def test_the_drift_alarms_on_the_thrust_loss_trace_where_the_default_does_not(
        preset: DiagnoserConfig) -> None:
    """The 50 % thrust loss of tests/reference (onset 200 s): the shipped v2 raises no alarm;
    the preset's drift raises it in R2's channel at the first sample with a full window
    (settle 150 s + reference 60 s + horizon 60 s), on the compiled kernel where numba is."""
    telemetry = _inputs("thrust_loss")
    default = Diagnoser(DiagnoserConfig.from_toml(SHIPPED)).run(telemetry, 0.1)
    assert not default["alarm"].any()
    diagnoser = Diagnoser(preset)
    out = diagnoser.run(telemetry, 0.1)
    assert not diagnoser._kernel_blocked
    alarms = np.flatnonzero(out["alarm"] > 0)
    assert alarms.size > 0
    k = alarms[0]
    full_window = preset.settle_time + preset.v2_drift_reference_s + preset.v2_drift_horizon_s
    assert telemetry["time"][k] >= full_window - 0.1 - 1e-9
    assert out["g2"][k] >= 1.0 > max(out["g1"][k], out["g3"][k])
    assert math.isfinite(out["theta_uu"][k])


def test_no_alarm_on_the_fault_free_trace(preset: DiagnoserConfig) -> None:
    out = Diagnoser(preset).run(_inputs("fault_free"), 0.1)
    assert not out["alarm"].any()


@pytest.fixture(scope="module")
def example():
    """examples/v2_drift_isolation.py, loaded once."""
    import importlib.util
    path = ROOT / "examples" / "v2_drift_isolation.py"
    spec = importlib.util.spec_from_file_location("v2_drift_isolation", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_isolation_example_ray_cosines_are_closed_form(example) -> None:
    c = example.cosines([1.0, 1.0, 0.0])  # the pitot ray itself; 60 degrees from the others
    assert c["pitot"] == pytest.approx(1.0, abs=1e-12)
    assert c["thrust"] == pytest.approx(0.5, abs=1e-12)
    assert c["gps"] == pytest.approx(0.5, abs=1e-12)
    assert example.cosines([0.0, 0.0, 0.0]) == {"pitot": 0.0, "thrust": 0.0, "gps": 0.0}


def test_a_drift_alarm_on_a_6_m_s_ramp_design_flight_is_isolated_as_pitot(example) -> None:
    """One design flight of examples/v2_drift_isolation.py (seed 7548, light): after the
    roll-back the mean residual vector lies on the pitot ray (docs/v2-design.md 9.6)."""
    kind, seed, level, r = example.one(("ramp6", 7548, "light"))
    assert r is not None
    assert r["code"] == 1  # pitot
    assert 30.0 < r["delay"] < 71.0  # within the goal's 60 s after the ramp reached 6 m/s
    assert example.cosines(r["after"])["pitot"] > 0.95
    assert abs(r["before"][0]) < 0.5  # before the roll-back the EKF had absorbed it: R1 ~ 0
