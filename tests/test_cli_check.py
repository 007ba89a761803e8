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
    assert main(_args(diagnoser_fmu, tmp_path, "--param", "gamma1=1e9")) == 1
    out = capsys.readouterr().out
    failing = int(re.search(r"FAIL fault_free_ref\.csv: (\d+) of \d+ variables", out)[1])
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
