"""The trace checker: tolerance tubes, then the FMU against every reference trace (the CI
use case), and a deliberately perturbed parameter that it must catch."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.check import compare, compare_discrete, compare_real, read_csv, write_csv
from airspeed_fdi.cli import main
from airspeed_fdi.signals import OUTPUT_NAMES

REFERENCE = Path(__file__).resolve().parent / "reference"
CASES = ("fault_free", "pitot_step", "pitot_clog", "gps_bias", "thrust_loss")
T = np.round(np.arange(0.0, 10.0, 0.1), 10)


# ---------------------------------------------------------------- tubes
def test_real_tube_accepts_within_and_reports_first_and_largest_violation():
    ref = np.sin(T)
    assert compare_real("y", T, ref + 0.9e-3, ref, rtol=0.0, atol=1e-3) is None
    y = ref.copy()
    y[30] += 0.01
    y[70] -= 0.05
    v = compare_real("y", T, y, ref, rtol=0.0, atol=1e-3)
    assert (v.first_time, v.max_time, v.count, v.points) == (3.0, 7.0, 2, T.size)
    assert v.max_deviation == pytest.approx(0.05)


def test_real_tube_relative_part_scales_with_the_reference():
    ref = np.full(T.size, 1000.0)
    assert compare_real("g", T, ref * (1 + 0.9e-6), ref, rtol=1e-6, atol=0.0) is None
    assert compare_real("g", T, ref * (1 + 1.1e-6), ref, rtol=1e-6, atol=0.0) is not None


def test_real_time_tolerance_widens_the_tube_around_a_jump():
    ref = np.where(T >= 5.0, 1.0, 0.0)
    late = np.where(T >= 5.1, 1.0, 0.0)  # the same jump one sample later
    assert compare_real("y", T, late, ref, 0.0, 1e-9) is not None
    assert compare_real("y", T, late, ref, 0.0, 1e-9, time_tol=0.1) is None


def test_nan_equals_nan_only():
    ref = np.zeros(T.size)
    ref[10] = math.nan
    assert compare_real("y", T, ref.copy(), ref, 0.0, 1e-9) is None
    y = ref.copy()
    y[20] = math.nan
    v = compare_real("y", T, y, ref, 0.0, 1e-9)
    assert v.first_time == 2.0 and v.max_deviation == math.inf


def test_discrete_switch_may_move_within_the_time_tolerance_only():
    ref = (T >= 5.0).astype(float)
    one_late = (T >= 5.1).astype(float)
    two_late = (T >= 5.2).astype(float)
    assert compare_discrete("alarm", T, one_late, ref, time_tol=0.1) is None
    v = compare_discrete("alarm", T, two_late, ref, time_tol=0.1)
    assert v is not None and v.first_time == 5.1 and v.count == 1
    codes = np.where(T >= 5.0, 1.0, 0.0)
    wrong = np.where(T >= 5.0, 2.0, 0.0)  # right time, wrong value: always a violation
    assert compare_discrete("fault_code", T, wrong, codes, time_tol=0.1).count == 50


def test_compare_refuses_different_time_grids():
    ref = {"time": T, "y": np.zeros(T.size)}
    act = {"time": T[:-1], "y": np.zeros(T.size - 1)}
    with pytest.raises(ValueError, match="time grid"):
        compare(act, ref, {"y": "Real"}, ["y"], 1e-6, 1e-9, 0.1)


def test_csv_round_trip_is_exact(tmp_path):
    cols = {"time": T, "x": np.exp(T) / 3.0, "flag": T > 3.0}
    back = read_csv(write_csv(tmp_path / "a.csv", cols))
    assert np.array_equal(back["x"], cols["x"])
    assert back["flag"].tolist() == [float(f) for f in cols["flag"]]


def test_csv_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x\n0.0,1.0\n0.1,oops\n")
    with pytest.raises(ValueError, match=r"bad.csv:3: a field is not a number"):
        read_csv(bad)
    bad.write_text("t,x\n0.0,1.0\n")
    with pytest.raises(ValueError, match="first column must be 'time'"):
        read_csv(bad)


# ---------------------------------------------------------------- the FMU vs references
@pytest.mark.parametrize("case", CASES)
def test_fmu_matches_reference_trace(diagnoser_fmu, case, capsys):
    code = main(["check", str(diagnoser_fmu), "--input", str(REFERENCE / f"{case}_in.csv"),
                 "--reference", str(REFERENCE / f"{case}_ref.csv")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert out.startswith(f"PASS {case}_ref.csv: {len(OUTPUT_NAMES)} variables x 3002 points")


@pytest.mark.parametrize("case", ["pitot_step", "thrust_loss"])
def test_fmu_set_to_the_paper_preset_matches_its_references(diagnoser_fmu, case, tmp_path,
                                                            capsys):
    """The shipped (v2) FMU with every parameter that models/presets/paper_banshee.toml sets
    differently (detection = "paper" among them) reproduces tests/reference/paper_banshee
    from the first sample on (row 0 holds the start values, which are the shipped ones):
    the paper's scheme stays one parameter set away in the same FMU."""
    import json

    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.signals import BY_NAME

    models = REFERENCE.parents[1] / "models"
    shipped = DiagnoserConfig.from_toml(models / "diagnoser_banshee.toml").to_dict()
    paper = DiagnoserConfig.from_toml(models / "presets" / "paper_banshee.toml").to_dict()
    params = [f"{k}={json.dumps(v)}" for k, v in paper.items() if v != shipped[k]]
    assert 'detection="paper"' in params and 'alarm_rule="two_of_three"' in params
    record = tmp_path / f"{case}_paper.csv"
    args = ["check", str(diagnoser_fmu), "--input", str(REFERENCE / f"{case}_in.csv"),
            "--reference", str(record), "--update"]
    for item in params:
        args += ["--param", item]
    assert main(args) == 0, capsys.readouterr().out
    ours = {k: v[1:] for k, v in read_csv(record).items()}
    theirs = {k: v[1:] for k, v in read_csv(REFERENCE / "paper_banshee"
                                            / f"{case}_ref.csv").items()}
    kinds = {name: BY_NAME[name].kind for name in OUTPUT_NAMES}
    assert not compare(ours, theirs, kinds, OUTPUT_NAMES, rtol=1e-6, atol=1e-9, time_tol=0.1)
    assert theirs["alarm"].max() == 1.0  # the paper's scheme finds both faults


def test_reference_traces_are_minutes_long_at_10_hz():
    for case in CASES:
        ref = read_csv(REFERENCE / f"{case}_ref.csv")
        inp = read_csv(REFERENCE / f"{case}_in.csv")
        assert inp["time"][-1] - inp["time"][0] >= 240.0, case
        assert np.allclose(np.diff(inp["time"]), 0.1, rtol=0, atol=1e-9), case
        assert ref["time"].size == inp["time"].size + 1, case


def test_perturbed_parameter_fails_with_a_report_naming_the_variable(diagnoser_fmu, tmp_path,
                                                                    capsys):
    plot = tmp_path / "failure.png"
    code = main(["check", str(diagnoser_fmu), "--input", str(REFERENCE / "pitot_step_in.csv"),
                 "--reference", str(REFERENCE / "pitot_step_ref.csv"),
                 "--param", "observer_gain=0.6", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert code == 1
    assert out.startswith("FAIL pitot_step_ref.csv")
    failing = {line.split()[0] for line in out.splitlines()[2:] if line and
               not line.startswith("wrote")}
    assert {"r2", "u_hat", "v_thrust"} <= failing
    assert "r1" not in failing  # the wind EKF does not depend on the observer gain
    assert plot.is_file() and plot.stat().st_size > 10_000


def test_vars_and_tolerances_select_what_is_compared(diagnoser_fmu, capsys):
    args = ["check", str(diagnoser_fmu), "--input", str(REFERENCE / "pitot_step_in.csv"),
            "--reference", str(REFERENCE / "pitot_step_ref.csv"), "--param",
            "observer_gain=0.6"]
    assert main([*args, "--vars", "r1", "wind_speed", "pitot_scale"]) == 0
    assert main([*args, "--vars", "r2", "--atol", "1e3"]) == 0
    capsys.readouterr()


def test_update_regenerates_a_reference_deliberately(diagnoser_fmu, tmp_path, capsys):
    ref = tmp_path / "new_ref.csv"
    inp = REFERENCE / "fault_free_in.csv"
    assert main(["check", str(diagnoser_fmu), "--input", str(inp), "--reference", str(ref),
                 "--update", "--param", "gamma1=2000"]) == 0
    assert main(["check", str(diagnoser_fmu), "--input", str(inp), "--reference", str(ref),
                 "--param", "gamma1=2000"]) == 0
    assert "PASS new_ref.csv" in capsys.readouterr().out


def test_user_errors_exit_2_with_one_line(diagnoser_fmu, tmp_path, capsys):
    bad = tmp_path / "in.csv"
    bad.write_text("time,v_pitot,airspeed\n0.0,50.0,1.0\n0.1,50.0,1.0\n")
    code = main(["check", str(diagnoser_fmu), "--input", str(bad), "--reference",
                 str(REFERENCE / "fault_free_ref.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "'airspeed'" in err and err.count("\n") == 1
    assert main(["check", str(tmp_path / "none.fmu"), "--input", str(bad),
                 "--reference", str(bad)]) == 2
