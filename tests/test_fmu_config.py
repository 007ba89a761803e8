"""Shipped defaults: the paper preset, ``build_fmu.py --config``, the SSP parameter set."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from conftest import ROOT, project_env

from airspeed_fdi.config import DiagnoserConfig

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def _starts(fmu: Path) -> dict[str, str]:
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    return {sv.get("name"): sv[0].get("start") for sv in root.iter("ScalarVariable")
            if sv.get("causality") == "parameter"}


def test_paper_preset_is_the_library_default_and_its_toml() -> None:
    paper = DiagnoserConfig.paper()
    assert paper == DiagnoserConfig()
    assert DiagnoserConfig.from_toml(ROOT / "models" / "presets" / "paper.toml") == paper
    assert (paper.gamma1, paper.gamma2, paper.hold_fraction, paper.alarm_rule) == \
        (3000.0, 100.0, 0.5, "paper")


def test_build_with_config_sets_the_start_values(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", str(tmp_path),
                           "--only", "AirspeedDiagnoser", "--no-ssp", "--config",
                           "models/presets/paper.toml"],  # relative to the working folder
                          capture_output=True, text=True, env=project_env(), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    starts = _starts(tmp_path / "AirspeedDiagnoser.fmu")
    paper = DiagnoserConfig.paper()
    assert float(starts["gamma1"]) == paper.gamma1 and starts["alarm_rule"] == "paper"
    assert float(starts["ekf_q_wind_speed"]) == paper.ekf_q_wind_speed


def test_build_with_a_bad_config_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[diagnoser]\ngamma1 = -5.0\n")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", str(tmp_path),
                           "--only", "AirspeedDiagnoser", "--no-ssp", "--config", str(bad)],
                          capture_output=True, text=True, env=project_env(), cwd=ROOT)
    assert proc.returncode == 2
    assert "--config" in proc.stderr and "gamma1: must be >= 1.0, got -5.0" in proc.stderr


def test_ssp_carries_the_diagnoser_parameter_set(system_ssp: Path,
                                                 diagnoser_fmu: Path) -> None:
    shipped = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")
    with zipfile.ZipFile(system_ssp) as zf:
        ssd = ET.fromstring(zf.read("SystemStructure.ssd"))
        bindings = [(c.get("name"), b.get("source")) for c in ssd.iter(f"{SSD}Component")
                    for b in c.iter(f"{SSD}ParameterBinding")]
        assert bindings == [("diagnoser", "resources/diagnoser.ssv")]
        ssv = ET.fromstring(zf.read("resources/diagnoser.ssv"))
    values = {p.get("name"): p[0].get("value") for p in ssv.iter(f"{SSV}Parameter")}
    assert set(values) == set(shipped.to_dict())
    assert float(values["gamma1"]) == shipped.gamma1 and values["alarm_rule"] == \
        shipped.alarm_rule
    starts = _starts(diagnoser_fmu)
    assert float(starts["gamma2"]) == float(values["gamma2"])
