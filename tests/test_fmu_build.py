"""build_fmu.py and the modelDescription completion: what the built FMUs declare."""

from __future__ import annotations

import dataclasses
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from conftest import ROOT

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.fmi.model_description import (
    ModelDescriptionError,
    base_unit,
    complete_model_description,
)
from airspeed_fdi.fmi.variables import FmuVariable, passthrough_variables

sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

SYSTEM = ("AirspeedDiagnoser", "AirframeSim")


def _xml(fmu) -> ET.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def test_unit_strings_become_si_base_units():
    assert base_unit("m/s") == ({"m": 1, "s": -1}, 1.0)
    assert base_unit("m2/s2") == ({"m": 2, "s": -2}, 1.0)
    assert base_unit("1/rad") == ({"rad": -1}, 1.0)
    assert base_unit("N.m") == ({"kg": 1, "m": 2, "s": -2}, 1.0)
    exps, factor = base_unit("1/h")
    assert exps == {"s": -1} and factor == pytest.approx(1 / 3600)
    assert base_unit("1") == ({}, 1.0)
    with pytest.raises(ValueError, match="unknown symbol 'furlong'"):
        base_unit("furlong/s")


@pytest.mark.parametrize("name", (*SYSTEM, "Passthrough"))
def test_fmpy_validate_reports_no_problem(fmu_dir, name):
    assert build_fmu.validate(fmu_dir / f"{name}.fmu") == []


@pytest.mark.parametrize("name", SYSTEM)
def test_model_description_is_as_rich_as_the_reference_fmus(fmu_dir, name):
    root = _xml(fmu_dir / f"{name}.fmu")
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    assert all(u.find("BaseUnit") is not None for u in units.values())
    exp = root.find("DefaultExperiment")
    assert (float(exp.get("startTime")), float(exp.get("stepSize"))) == (0.0, 0.1)
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == cs.get("canSerializeFMUstate") == "true"
    assert cs.get("canHandleVariableCommunicationStepSize") == \
        ("false" if name == "AirframeSim" else "true")
    assert root.get("description") and root.get("version") and root.get("author")
    for sv in root.iter("ScalarVariable"):
        kind = sv[0]
        assert sv.get("description"), sv.get("name")
        if kind.tag == "Real":
            assert kind.get("unit") in units, sv.get("name")
        if sv.get("causality") == "output":
            assert sv.get("initial") == "exact", sv.get("name")
        if sv.get("causality") in ("parameter", "input") or sv.get("initial") == "exact":
            assert kind.get("start") is not None, sv.get("name")


def test_diagnoser_parameters_are_the_config_fields_with_their_defaults(fmu_dir):
    """Start values = the calibrated configuration build_fmu.py ships (--config default)."""
    shipped = DiagnoserConfig.from_toml(Path(__file__).resolve().parents[1] / "models"
                                        / "diagnoser_banshee.toml")
    root = _xml(fmu_dir / "AirspeedDiagnoser.fmu")
    params = {sv.get("name"): sv for sv in root.iter("ScalarVariable")
              if sv.get("causality") == "parameter"}
    fields = {f.name: f for f in dataclasses.fields(DiagnoserConfig)}
    assert set(params) == set(fields)
    for name, f in fields.items():
        kind = params[name][0]
        start = kind.get("start")
        value = getattr(shipped, name)
        if isinstance(f.default, str):
            assert kind.tag == "String" and start == value
        elif isinstance(f.default, int):
            assert kind.tag == "Integer" and int(start) == value
        else:
            assert kind.tag == "Real" and float(start) == value, name
            assert kind.get("unit") == (f.metadata["unit"] or "1"), name
        thresholds = ("gamma1", "gamma2", "gamma3", "hold_fraction", "gamma_clog")
        want = "tunable" if name in thresholds or name.startswith("threshold_") else "fixed"
        assert params[name].get("variability") == want, name
        if f.metadata.get("max") is not None:
            assert float(kind.get("max")) == f.metadata["max"], name
    assert params["hold_fraction"][0].get("max") == "1.0"
    assert params["mass"][0].get("unit") == "kg"


def test_airframe_choices_are_coded_integers_listed_in_the_description(fmu_dir):
    root = _xml(fmu_dir / "AirframeSim.fmu")
    sv = next(s for s in root.iter("ScalarVariable") if s.get("name") == "fault.type")
    assert sv[0].tag == "Integer" and sv[0].get("min") == "0"
    assert "3=pitot_clog" in sv.get("description")
    names = {s.get("name") for s in root.iter("ScalarVariable")}
    assert {"speed_hold_enable", "v_air_true", "fault_active", "loss_of_control",
            "throttle", "flight.seed", "wind.speed", "autopilot.airspeed_cmd",
            "fault.onset_s", "fault.magnitude", "fault.rate", "fault.duration_s"} <= names


@pytest.mark.parametrize("name", (*SYSTEM, "Passthrough"))
def test_the_package_and_models_travel_inside_the_fmu(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as zf:
        files = set(zf.namelist())
    assert {"resources/airspeed_fdi/diagnoser.py", "resources/airspeed_fdi/plant/flight.py",
            "resources/airspeed_fdi_fmu_support.py", "resources/models/banshee.toml",
            f"binaries/linux64/{name}.so"} <= files
    assert not any("__pycache__" in f or f.endswith(".pyc") for f in files)
    assert not any(f.endswith((".fmu", ".ssp")) for f in files)


def test_completion_refuses_a_table_that_does_not_match_the_slave():
    xml = (b'<fmiModelDescription fmiVersion="2.0"><CoSimulation/><ModelVariables>'
           b'<ScalarVariable name="v_pitot" valueReference="0" causality="input" '
           b'variability="continuous"><Real start="0"/></ScalarVariable>'
           b'</ModelVariables></fmiModelDescription>')
    table = passthrough_variables()
    with pytest.raises(ModelDescriptionError, match="not registered by the slave: .*v_gps"):
        complete_model_description(xml, table, default_experiment={"stepSize": 0.1})
    wrong = (FmuVariable("v_pitot", "Real", "output", 0.0, "x", "m/s"),)
    with pytest.raises(ModelDescriptionError, match="causality 'input' in the XML"):
        complete_model_description(xml, wrong, default_experiment={"stepSize": 0.1})


def test_build_fails_loudly_when_validation_finds_a_problem(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(build_fmu, "validate", lambda fmu: ["Variable 'x' has no unit."])
    code = build_fmu.main(["--dest", str(tmp_path), "--only", "Passthrough", "--no-ssp"])
    err = capsys.readouterr().err
    assert code == 1
    assert "Passthrough: fmpy validate found 1 problem(s)" in err
    assert "Variable 'x' has no unit." in err


def test_fmu_readme_names_every_input_and_output():
    from airspeed_fdi.fmi.variables import airframe_io, diagnoser_io

    text = (ROOT / "fmu_src" / "README.md").read_text()
    for v in diagnoser_io() + airframe_io():
        assert f"`{v.name}`" in text or f" {v.name} " in text or f"`{v.name} " in text \
            or f" {v.name}`" in text, v.name
