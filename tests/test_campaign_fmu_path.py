"""The campaign's FMU path: a sample of tasks through AirspeedDiagnoser.fmu gives the same
statistics as the library path (issue: both paths, same statistics)."""

import json
from pathlib import Path

from airspeed_fdi.cli import main

SMALL = Path(__file__).resolve().parents[1] / "models" / "campaigns" / "small.toml"


def test_via_fmu_sample_matches_the_library(diagnoser_fmu, tmp_path):
    out = tmp_path / "cal"
    code = main(["calibrate", "--out", str(out), "--campaign", str(SMALL),
                 "--turbulence", "moderate", "--flights", "1", "--duration", "300",
                 "--workers", "0", "--no-progress", "--via-fmu-sample", "1",
                 "--fmu", str(diagnoser_fmu)])
    assert code == 0
    (task,) = json.loads((out / "fmu_check.json").read_text())["tasks"]
    assert task["max_abs_diff_g1"] == 0.0
    assert task["fmu_max_g"] == task["library_max_g"]
    assert task["fmu_weibull_g1"] == task["library_weibull_g1"]
    assert "Library vs FMU path" in (out / "calibration.md").read_text()
