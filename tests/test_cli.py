"""The command line's rough edges (issue 12, point 6): every user error exits 2 with one line
naming the argument or field and what is allowed, a failed check exits 1, --version, --set,
--duration, plain-text help, formatted numbers."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, project_env

from airspeed_fdi.cli import COMMANDS, main, plain_text
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

SCENARIOS = ROOT / "models" / "scenarios"


def one_line_error(capsys, argv, pattern, code=2, prog=None):
    """Run ``airspeed-fdi argv``: exit ``code``, one stderr line matching ``pattern``."""
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == code, err
    assert len(lines) == 1 and "Traceback" not in err, err
    prog = prog or f"airspeed-fdi {argv[0]}"
    assert lines[0].startswith(f"{prog}: error: "), lines[0]
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def config_toml(tmp_path_factory) -> Path:
    """A diagnoser configuration (the defaults), so that demo skips its calibration."""
    path = tmp_path_factory.mktemp("cfg") / "diag.toml"
    path.write_text("[diagnoser]\ngamma1 = 3000.0\n")
    return path


@pytest.fixture(scope="module")
def tel():
    tr = synthetic_flight(duration=120.0, seed=4, airspeed=22.0)
    return {k: tr[k] for k in TELEMETRY_NAMES}


# ------------------------------------------------------------------ top level
def test_version_is_the_package_version(capsys):
    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"airspeed-fdi {want}"


def test_unknown_command_is_one_line(capsys):
    one_line_error(capsys, ["bogus"], r"unknown command 'bogus'; choose from demo, ",
                   prog="airspeed-fdi")


@pytest.mark.parametrize("command", list(COMMANDS))
def test_help_has_no_rest_markup(command, capsys):
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    for markup in ("``", ":func:", ":class:", ":mod:", ":meth:", "**"):
        assert markup not in text, (command, markup)


def test_plain_text_strips_roles_literals_and_emphasis():
    assert plain_text("run :func:`a.b.simulate_trace` with ``--x`` **now** "
                      ":class:`~pkg.Thing`") == "run a.b.simulate_trace with --x now pkg.Thing"


# ------------------------------------------------------------------ demo
@pytest.mark.parametrize("argv,pattern", [
    (["--duration", "-5"], r"argument --duration: must be a number > 0, got '-5'"),
    (["--duration", "0.5"], r"--duration: must be at least 1 s, got 0.5"),
    (["--onset", "-1"], r"argument --onset: must be a number >= 0, got '-1'"),
    (["--magnitude", "nan"], r"argument --magnitude: must be a finite number, got 'nan'"),
    (["--duration", "100"], r"--onset: the fault onset \(400 s\) must be before the end"),
    (["--fault", "ramp", "--rate", "0"], r"--rate: a ramp fault needs a slope"),
    (["--config", "missing.toml"], r"--config missing\.toml: cannot read diagnoser "
                                   r"configuration"),
])
def test_demo_user_errors(argv, pattern, capsys):
    one_line_error(capsys, ["demo", *argv], pattern)


def test_demo_without_fault_says_no_fault(config_toml, capsys):
    assert main(["demo", "--fault", "none", "--duration", "30", "--config",
                 str(config_toml)]) == 0
    out = capsys.readouterr().out
    assert "synthetic flight: 30 s, no fault (seed 1)" in out
    assert "pitot fault none" not in out


def test_demo_describes_a_ramp(config_toml, capsys):
    assert main(["demo", "--fault", "ramp", "--duration", "30", "--onset", "10",
                 "--magnitude", "5", "--rate", "0.25", "--config", str(config_toml)]) == 0
    assert ("pitot ramp fault to +5 m/s at 0.25 m/s^2 from 10 s"
            in capsys.readouterr().out)


# ------------------------------------------------------------------ calibrate / evaluate
@pytest.mark.parametrize("argv,pattern", [
    (["calibrate", "--duration", "-600"], r"argument --duration: must be a number > 0"),
    (["calibrate", "--flights", "0"], r"argument --flights: must be an integer > 0"),
    (["calibrate", "--workers", "-1"], r"argument --workers: must be an integer >= 0"),
    (["calibrate", "--false-alarm-rate", "-0.1"], r"argument --false-alarm-rate: must be"),
    (["calibrate", "--duration", "30", "--workers", "0"],
     r"duration_s 30.0 must exceed settle_s"),
    (["evaluate", "--h0-duration", "inf"], r"argument --h0-duration: must be a number > 0"),
    (["evaluate", "--roc-step", "0"], r"argument --roc-step: must be a number > 0"),
])
def test_campaign_argument_errors(argv, pattern, tmp_path, capsys):
    one_line_error(capsys, [*argv, "--out", tmp_path / "o"], pattern)


def test_evaluate_goal_line_is_formatted():
    from airspeed_fdi.campaign.report import goal_line

    line = goal_line("ours", {"false_alarm_per_hour_moderate": 0.0,
                              "step_smallest": 11.999200053329778,
                              "ramp_smallest_worst_slope": None,
                              "step10_median_delay_s": 1.23456,
                              "isolation_accuracy": 0.98765})
    assert line == ("      ours: false alarms 0/h (moderate), smallest step 12 m/s, ramp n/d "
                    "(worst slope), 10 m/s step delay 1.23 s (median), isolation 98.8%")


# ------------------------------------------------------------------ check (arguments)
@pytest.mark.parametrize("option", ["--rtol", "--atol", "--time-tol", "--real-time-tol"])
def test_check_refuses_negative_tolerances(option, tmp_path, capsys):
    one_line_error(capsys, ["check", tmp_path / "x.fmu", "--input", "i.csv", "--reference",
                            "r.csv", option, "-1"],
                   rf"argument {option}: must be a number >= 0, got '-1'")


def test_check_params_against_the_model_description():
    from types import SimpleNamespace

    from airspeed_fdi.check import check_params
    from airspeed_fdi.cli import UserError

    var = {"gamma1": SimpleNamespace(causality="parameter", type="Real", min="1", max=None),
           "glrt_window": SimpleNamespace(causality="parameter", type="Integer", min="3",
                                          max="10000"),
           "isolation": SimpleNamespace(causality="parameter", type="Boolean", min=None,
                                        max=None),
           "alarm": SimpleNamespace(causality="output", type="Boolean", min=None, max=None)}
    check_params([("gamma1", 2.5), ("glrt_window", 30), ("isolation", True)], var, "D.fmu")
    for params, message in [
        ([("bogus", 1)], r"--param bogus: not a parameter of D\.fmu \(one of gamma1, "
                         r"glrt_window, isolation\)"),
        ([("alarm", 1)], r"--param alarm: not a parameter"),
        ([("gamma1", -5)], r"--param gamma1=-5: must be in \[1, inf\]"),
        ([("gamma1", "abc")], r"gamma1 is Real, expected a finite number"),
        ([("glrt_window", 2)], r"--param glrt_window=2: must be in \[3, 10000\]"),
        ([("glrt_window", 2.5)], r"glrt_window is Integer, expected an integer"),
        ([("isolation", 1)], r"isolation is Boolean, expected true or false"),
    ]:
        with pytest.raises(UserError, match=message):
            check_params(params, var, "D.fmu")


def test_check_plot_shows_every_failing_variable_and_logs_statistics(tmp_path):
    from airspeed_fdi.check import compare, plot_violations, use_log_axis

    t = np.round(np.arange(200) * 0.1, 9)
    ref = {"time": t, **{f"x{i}": np.sin(t + i) for i in range(10)},
           "g1": np.exp(np.linspace(0, 20, t.size))}
    act = {k: (v if k == "time" else v * 1.5) for k, v in ref.items()}
    names = [n for n in ref if n != "time"]
    violations = compare(act, ref, dict.fromkeys(names, "Real"), names, 1e-6, 1e-9, 0.1)
    assert len(violations) == 11
    paths = plot_violations(act, ref, violations, tmp_path / "c.png", 1e-6, 1e-9)
    assert paths == [tmp_path / "c.png", tmp_path / "c-2.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert use_log_axis(ref["g1"], act["g1"])
    assert not use_log_axis(ref["x0"], act["x0"])  # crosses zero
    assert not use_log_axis(np.array([1.0, 50.0]))  # under 3 decades


# ------------------------------------------------------------------ replay (CSV)
def test_one_column_option_overrides_only_that_signal(tel, tmp_path, capsys):
    knots = dict(tel, v_pitot=tel["v_pitot"] / 0.514444)
    path = write_table_csv(tmp_path / "kt.csv", knots)
    assert main(["replay", str(path), "--out", str(tmp_path), "--no-plot",
                 "--column", "v_pitot=v_pitot:knots"]) == 0
    out = capsys.readouterr().out
    assert "v_pitot   <- csv:v_pitot [knots]" in out
    assert "v_gps     <- csv:v_gps" in out and "n_prop    <- csv:n_prop" in out
    res = np.genfromtxt(tmp_path / "kt_replay.csv", delimiter=",", names=True)
    assert res["v_pitot"][0] == pytest.approx(tel["v_pitot"][0], rel=1e-6)


def test_airspeed_in_knots_without_a_unit_is_an_error_naming_the_signal(tel, tmp_path,
                                                                        capsys):
    path = write_table_csv(tmp_path / "kt.csv", dict(tel, v_pitot=tel["v_pitot"] / 0.514444))
    one_line_error(capsys, ["replay", path, "--out", tmp_path],
                   r"kt\.csv: v_pitot from csv:v_pitot: the airspeed is 1\.\d+ times the GPS "
                   r"ground speed .* in knots \(x1\.94\)\? Declare the column's unit, e\.g\. "
                   r"--column v_pitot=COLUMN:knots")


def test_declared_unit_turns_the_unit_check_into_a_warning(tel, tmp_path):
    from airspeed_fdi.logs import read_log

    path = write_table_csv(tmp_path / "kt.csv", dict(tel, v_pitot=tel["v_pitot"] / 0.514444))
    log = read_log(path, columns={"v_pitot": "v_pitot:m/s"})
    assert any("times the GPS ground speed" in w for w in log.report.warnings)


def test_non_number_count_includes_empty_cells(tel, tmp_path):
    from airspeed_fdi.logs import read_log

    path = write_table_csv(tmp_path / "holes.csv", tel)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    j = header.index("n_prop")
    for k in range(11, 21):  # 10 empty n_prop cells on lines 11..20
        cells = lines[k - 1].split(",")
        cells[j] = ""
        lines[k - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    log = read_log(path)
    assert any(w.endswith("holes.csv:11: column 'n_prop': 10 cell(s) not a number (first "
                          "'', 10 of them empty) read as missing") for w in log.report.warnings), \
        log.report.warnings


@pytest.mark.parametrize("argv,pattern", [
    (["--rate", "0"], r"argument --rate: must be a number > 0, got '0'"),
    (["--start", "50", "--stop", "10"], r"--stop \(10 s\) must be after --start \(50 s\)"),
    (["--start", "nan"], r"argument --start: must be a finite number"),
])
def test_replay_argument_errors(argv, pattern, tel, tmp_path, capsys):
    path = write_table_csv(tmp_path / "f.csv", tel)
    one_line_error(capsys, ["replay", path, "--out", tmp_path, *argv], pattern)


# ------------------------------------------------------------------ simulate / cosim
def test_simulate_set_overrides_scenario_keys(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(SCENARIOS / "pitot_step.toml"), "--out", str(out),
                 "--duration", "20", "--set", "fault.onset_s=10"]) == 0
    truth = np.genfromtxt(out / "truth.csv", delimiter=",", names=True)
    active = truth["time"][truth["fault_active"] > 0.5]
    assert active.size and active[0] == pytest.approx(10.0, abs=0.11)


@pytest.mark.parametrize("argv,pattern", [
    (["--set", "fault.onset_s"], r"argument --set: 'fault\.onset_s': expected KEY=VALUE"),
    (["--set", "wind.bogus=1"], r"override key 'wind\.bogus': unknown field 'bogus' of "
                                r"\[wind\]"),
    (["--duration", "-1"], r"argument --duration: must be a number > 0"),
])
def test_simulate_user_errors(argv, pattern, tmp_path, capsys):
    one_line_error(capsys, ["simulate", SCENARIOS / "pitot_step.toml", "--out", tmp_path,
                            *argv], pattern)


def test_cosim_duration_is_validated(tmp_path, capsys):
    one_line_error(capsys, ["cosim", SCENARIOS / "fault_free.toml", "--out", tmp_path,
                            "--duration", "0"], r"argument --duration: must be a number > 0")


# ------------------------------------------------------------------ as a process
def test_hostile_invocations_exit_2_without_traceback(tmp_path):
    rng = np.random.default_rng(11)
    garbage = tmp_path / "garbage.ulg"
    garbage.write_bytes(b"ULog\x01\x12\x35\x01" + bytes(8) + rng.bytes(5000))
    for argv, pattern in [
        (["demo", "--duration", "-5"], r"argument --duration: must be a number > 0"),
        (["replay", str(garbage), "--out", str(tmp_path)],
         r"garbage\.ulg: cannot parse ULog: .*pyulog made no progress"),
    ]:
        proc = subprocess.run([sys.executable, "-m", "airspeed_fdi", *argv],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path,
                              env=project_env())
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, proc.stderr
        assert len(lines) == 1 and re.search(pattern, lines[0]), proc.stderr
