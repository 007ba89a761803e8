"""``airspeed-fdi check`` exit codes with the real diagnoser FMU: a failed comparison exits 1
and plots every failing variable; a parameter the FMU refuses is a user error (exit 2)."""

import re
from pathlib import Path

from airspeed_fdi.cli import main

REFERENCE = Path(__file__).parent / "reference"


def _args(fmu, tmp_path, *extra):
    return ["check", str(fmu), "--input", str(REFERENCE / "fault_free_in.csv"),
            "--reference", str(REFERENCE / "fault_free_ref.csv"),
            "--plot", str(tmp_path / "check.png"), *extra]


def test_failed_check_exits_1_and_plots_every_failing_variable(diagnoser_fmu, tmp_path,
                                                               capsys):
    # the first 60 s (input rows at t_0..t_599, reference rows t_0..t_600), with the
    # detectors settled after 5 s instead of 150 s and the paper's scheme with its own
    # thresholds instead of the FMU's calibrated v2: alarm, holds and estimates follow, most
    # outputs differ
    inp, ref = tmp_path / "in.csv", tmp_path / "ref.csv"
    inp.write_text("\n".join((REFERENCE / "fault_free_in.csv").read_text()
                             .splitlines()[:601]) + "\n")
    ref.write_text("\n".join((REFERENCE / "fault_free_ref.csv").read_text()
                             .splitlines()[:602]) + "\n")
    args = _args(diagnoser_fmu, tmp_path, "--param", "settle_time=5", "--param",
                 "detection=paper", "--param", "gamma1=3000", "--param", "gamma2=100",
                 "--param", "gamma3=100")
    args[3], args[5] = str(inp), str(ref)
    assert main(args) == 1
    out = capsys.readouterr().out
    failing = int(re.search(r"FAIL ref\.csv: (\d+) of \d+ variables", out)[1])
    assert failing > 8  # more than one page
    pages = sorted(tmp_path.glob("check*.png"))
    assert len(pages) == -(-failing // 8)
    assert f"({failing} failing variables)" in out


def test_parameter_refused_by_the_fmu_exits_2_naming_it(diagnoser_fmu, tmp_path, capsys):
    assert main(_args(diagnoser_fmu, tmp_path, "--param", "alarm_rule=bogus")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "alarm_rule" in err[0] and "paper, two_of_three" in err[0], err


def test_parameter_outside_the_model_description_bounds_exits_2(diagnoser_fmu, tmp_path,
                                                                capsys):
    assert main(_args(diagnoser_fmu, tmp_path, "--param", "glrt_window=2")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["airspeed-fdi check: error: --param glrt_window=2: must be in [3, inf] "
                   "(the FMU's min/max)"]
