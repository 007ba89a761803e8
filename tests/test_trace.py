"""The one path that runs an FMU on a trace (airspeed_fdi.cosim.trace): one default FMU,
a missing input column is an error naming it and the file, the diagnoser's records equal the
library's, and logs, campaigns and check all go through it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.cli import main
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.cosim.trace import DIAGNOSER_FMU, diagnose_trace, simulate_trace
from airspeed_fdi.csvio import read_csv, write_csv
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

REFERENCE = Path(__file__).resolve().parent / "reference"
DT = 0.1


def test_one_default_fmu_path():
    from airspeed_fdi.campaign import fmu_check
    from airspeed_fdi.logs import fmu as logs_fmu

    assert DIAGNOSER_FMU == Path("build/fmus/AirspeedDiagnoser.fmu")
    assert logs_fmu.DEFAULT_FMU is DIAGNOSER_FMU and fmu_check.DEFAULT_FMU is DIAGNOSER_FMU


@pytest.fixture(scope="module")
def trace() -> dict[str, np.ndarray]:
    data = read_csv(REFERENCE / "pitot_step_in.csv")
    return {k: v[:600] for k, v in data.items()}


def test_missing_input_column_names_the_column_and_the_file(diagnoser_fmu, trace):
    inputs = {k: v for k, v in trace.items() if k != "n_prop"}
    with pytest.raises(ValueError, match=r"input trace flight\.csv: no column 'n_prop' "
                                         r"\(every input of AirspeedDiagnoser\.fmu needs one\)"):
        simulate_trace(diagnoser_fmu, inputs, source="flight.csv")
    out = simulate_trace(diagnoser_fmu, inputs, outputs=["r2"], required=())  # on purpose
    assert out["r2"].size == trace["time"].size + 1


def test_check_refuses_an_input_file_without_a_column(diagnoser_fmu, trace, tmp_path, capsys):
    path = write_csv(tmp_path / "no_nprop_in.csv",
                     {k: v for k, v in trace.items() if k != "n_prop"})
    rc = main(["check", str(diagnoser_fmu), "--input", str(path), "--reference",
               str(REFERENCE / "pitot_step_ref.csv")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "no_nprop_in.csv" in err and "no column 'n_prop'" in err


def test_diagnose_trace_gives_the_library_records(diagnoser_fmu, trace):
    config = DiagnoserConfig(gamma1=800.0, alarm_rule="two_of_three")
    tel = {**trace, "gps_valid": trace["gps_valid"].astype(bool)}
    want = Diagnoser(config).run(tel, dt=DT)
    got = diagnose_trace(tel, DT, config, diagnoser_fmu)
    np.testing.assert_array_equal(got["time"], trace["time"])
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(np.asarray(got[name], dtype=float),
                                      np.asarray(want[name], dtype=float), err_msg=name)


def test_campaign_and_log_paths_run_the_same_trace_identically(diagnoser_fmu, trace):
    from airspeed_fdi.campaign.fmu_check import run_fmu as campaign_run
    from airspeed_fdi.logs.fmu import run_fmu as logs_run

    tel = {**trace, "gps_valid": trace["gps_valid"].astype(bool)}
    config = DiagnoserConfig()
    a = campaign_run(diagnoser_fmu, tel, config)
    b = logs_run({k: tel[k] for k in ("time", *INPUT_NAMES)}, DT, config, diagnoser_fmu)
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
