"""Scenario and aircraft-model loading: hostile files name field and file; overrides; CLI."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from airspeed_fdi.cli import main as cli_main
from airspeed_fdi.plant import MODELS_DIR, Scenario, load_scenario
from airspeed_fdi.plant.faults import FaultSpec
from airspeed_fdi.plant.scenario import SCENARIOS_DIR

GOOD = """name = "t"
aircraft = "banshee"
[flight]
duration_s = 100.0
[wind]
speed = 5.0
turbulence = "light"
[fault]
type = "pitot_step"
onset_s = 50.0
magnitude = 6.5
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_good_scenario_loads(tmp_path):
    sc = load_scenario(_write(tmp_path, GOOD))
    assert sc.fault.magnitude == 6.5 and sc.flight.sample_time_s == 0.1
    assert sc.aircraft.airframe.wing_area == 2.0


@pytest.mark.parametrize("text, field", [
    (GOOD.replace('speed = 5.0', 'speed = 5.0\ngustiness = 2'), "gustiness"),
    (GOOD + "\n[weather]\nrain = 1\n", "weather"),
    (GOOD.replace('type = "pitot_step"', 'type = "pitot_melt"'), "type"),
    (GOOD.replace("onset_s = 50.0", "onset_s = 500.0"), "onset_s"),
    (GOOD + "\n[airframe]\nmass_empty = -5.0\n", "mass_empty"),
    (GOOD + "\n[airframe]\nwingspan = 3.0\n", "wingspan"),
    (GOOD.replace('turbulence = "light"', 'turbulence = "awful"'), "turbulence"),
    (GOOD.replace("duration_s = 100.0", 'duration_s = "long"'), "duration_s"),
    (GOOD.replace('aircraft = "banshee"', 'aircraft = "concorde"'), "concorde.toml"),
    ("name = [", "cannot read TOML"),
])
def test_hostile_scenarios_name_the_field_and_the_file(tmp_path, text, field):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=field) as info:
        load_scenario(path)
    assert str(path) in str(info.value) or "concorde" in str(info.value)


def test_unknown_fault_type_lists_the_choices(tmp_path):
    path = _write(tmp_path, GOOD.replace('"pitot_step"', '"magnetos"'))
    with pytest.raises(ValueError, match=r"s\.toml \[fault\].*type.*pitot_clog"):
        load_scenario(path)


def test_a_hostile_aircraft_model_names_its_own_file(tmp_path):
    models = tmp_path / "models"
    (models / "scenarios").mkdir(parents=True)
    text = (MODELS_DIR / "banshee.toml").read_text().replace("mass_empty = 65.0",
                                                             "mass_empty = -65.0")
    (models / "banshee.toml").write_text(text)
    path = _write(models / "scenarios", GOOD)
    with pytest.raises(ValueError, match=r"banshee\.toml \[airframe\].*mass_empty.*> 0"):
        load_scenario(path)


def test_missing_file():
    with pytest.raises(ValueError, match="nowhere.toml: file not found"):
        load_scenario("/nowhere.toml")


def test_overrides_replace_and_roundtrip(tmp_path):
    sc = load_scenario(_write(tmp_path, GOOD))
    new = sc.with_overrides({"fault.magnitude": 8.0, "seed": 3, "airframe.fuel_mass": 4.0})
    assert new.fault.magnitude == 8.0 and new.flight.seed == 3
    assert new.aircraft.airframe.fuel_mass == 4.0 and sc.fault.magnitude == 6.5
    again = Scenario.from_dict(new.to_dict(), source="roundtrip")
    assert again.to_dict() == new.to_dict() and again.aircraft.airframe == \
        new.aircraft.airframe
    with pytest.raises(ValueError, match="fault.size"):
        sc.with_overrides({"fault.size": 1.0})
    with pytest.raises(ValueError, match="onset_s"):
        sc.replace(fault=FaultSpec(type="pitot_step", onset_s=1e4, magnitude=1.0))
    with pytest.raises(ValueError, match="magnitude"):
        sc.with_overrides({"fault.magnitude": 0.0})
    assert "pitot_step" in sc.to_toml()


def test_every_shipped_scenario_validates():
    paths = sorted(SCENARIOS_DIR.glob("*.toml"))
    kinds = {load_scenario(p).fault.type for p in paths}
    assert {"none", "pitot_step", "pitot_ramp", "pitot_clog", "icing", "gps_bias",
            "thrust_loss", "engine_failure"} <= kinds


def test_cli_simulate_writes_csv_and_png(tmp_path, capsys):
    scen = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    assert cli_main(["simulate", str(scen), "--out", str(out), "--duration", "60",
                     "--plot"]) == 0
    assert (out / "telemetry.csv").exists() and (out / "truth.csv").exists()
    assert (out / "flight.png").stat().st_size > 10_000
    assert "summary.json" in {p.name for p in out.iterdir()}


def test_cli_reports_a_bad_scenario_in_one_line(tmp_path, capsys):
    scen = _write(tmp_path, GOOD.replace("onset_s = 50.0", "onset_s = 5000.0"))
    assert cli_main(["simulate", str(scen), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "onset_s" in err and str(scen) in err and "Traceback" not in err


def test_models_dir_copy_is_self_contained(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(MODELS_DIR, models, ignore=shutil.ignore_patterns("README.md"))
    sc = load_scenario(models / "scenarios" / "fault_free.toml")
    assert str(models) in sc.aircraft.source
