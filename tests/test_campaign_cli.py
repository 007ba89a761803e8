"""calibrate and evaluate end to end on a tiny synthetic campaign; resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import project_env

from airspeed_fdi.cli import main

HERE = Path(__file__).resolve().parent

TINY_CAL = ["--backend", "synthetic", "--workers", "0", "--no-progress", "--turbulence",
            "moderate", "--wind", "5", "--flights", "2", "--duration", "400"]
TINY_EV = ["--backend", "synthetic", "--workers", "0", "--no-progress", "--turbulence",
           "moderate", "--h0-flights", "1", "--h0-duration", "400", "--step-sizes", "4,10",
           "--ramp-sizes", "6", "--ramp-slopes", "0.5", "--seeds-per-size", "2", "--faults", ""]


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cal")
    assert main(["calibrate", "--out", str(out), *TINY_CAL]) == 0
    return out


def test_calibrate_writes_thresholds_the_diagnoser_reads(calibrated):
    from airspeed_fdi.config import DiagnoserConfig

    cfg = DiagnoserConfig.from_toml(calibrated / "thresholds.toml")
    cal = json.loads((calibrated / "calibration.json").read_text())
    assert [cfg.gamma1, cfg.gamma2, cfg.gamma3] == pytest.approx(cal["gammas"], rel=1e-12)
    assert cfg.alarm_rule == "two_of_three"
    assert len(cal["statistics"]["g1"]["flights"]) == 2
    for png in ("fig10_weibull_params.png", "fig9_probability_plot.png"):
        assert (calibrated / png).stat().st_size > 1000


def test_evaluate_reports_every_method(calibrated, tmp_path):
    rc = main(["evaluate", "--out", str(tmp_path), "--config",
               str(calibrated / "thresholds.toml"), *TINY_EV])
    assert rc == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert set(res["methods"]) == {"paper", "ours", "px4", "ardupilot"}
    for r in res["methods"].values():
        assert {"false_alarms", "table3", "step_delay", "confusion", "roc", "icing",
                "clogging"} <= set(r)
        assert r["false_alarms"]["moderate"]["hours"] > 0
    # a 10 m/s step is found by PX4's check after its integral and stop delay
    delays = {d["size"]: d for d in res["methods"]["px4"]["step_delay"]}
    assert delays[10.0]["detected"] == 2 and 2.0 < delays[10.0]["median"] < 10.0
    assert {d["size"] for d in res["methods"]["paper"]["step_delay"]} == {4.0, 10.0}
    report = (tmp_path / "report.md").read_text()
    assert "Table III" in report and "px4" in report
    for png in ("table3.png", "roc.png", "delay_vs_size.png", "confusion.png"):
        assert (tmp_path / png).stat().st_size > 1000


def test_evaluate_ours_without_config_is_a_user_error(tmp_path, capsys):
    assert main(["evaluate", "--out", str(tmp_path), "--scheme", "ours", *TINY_EV]) == 2
    assert "needs --config" in capsys.readouterr().err


def test_batch_hours_must_be_positive(tmp_path, capsys):
    assert main(["calibrate", "--out", str(tmp_path), *TINY_CAL, "--batch-hours", "0"]) == 2
    assert "--batch-hours 0: must be > 0 flight hours" in capsys.readouterr().err


def test_unknown_scenario_key_is_a_clear_error(tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text('[calibrate]\nscenario = { "wind.colour" = 1.0 }\n')
    rc = main(["calibrate", "--out", str(tmp_path / "o"), "--campaign", str(camp), *TINY_CAL])
    assert rc == 2
    assert "unknown scenario key(s) wind.colour" in capsys.readouterr().err


@pytest.mark.slow
def test_killed_campaign_resumes_without_recomputing(tmp_path):
    """Kill the whole run (SIGKILL) with 3 flights stored and the 4th in flight, resume, and
    get what an unkilled run gets.  The 4th flight is held by a gate, so the kill lands at
    the same point however fast or loaded the machine is."""
    from campaign_gate import wait_for

    cal = ["calibrate", "--backend", "synthetic", "--workers", "0", "--no-progress",
           "--turbulence", "moderate", "--wind", "5", "--flights", "8", "--duration", "400",
           "--batch-hours", "0.05"]  # one flight per batch file
    out, gate = tmp_path / "run", tmp_path / "gate"
    gate.mkdir()
    env = project_env(PYTHONPATH=os.pathsep.join((str(HERE), str(HERE.parent))))
    proc = subprocess.Popen([sys.executable, str(HERE / "campaign_gate.py"), str(gate), "3",
                             *cal, "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        wait_for(lambda: (gate / "held-3").exists() or proc.poll() is not None, 600,
                 "the 4th flight to start")
        assert proc.poll() is None, proc.communicate()[1].decode()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
    batches = out / "batches"
    before = {p.name: p.stat().st_mtime_ns for p in batches.glob("*.npz")}
    assert len(before) == 3, "flights 0, 1, 2 stored, the 4th in flight"
    assert not list(batches.glob("*.tmp")), "no half-written result files"
    done = subprocess.run([sys.executable, "-m", "airspeed_fdi", *cal, "--out", str(out)],
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    assert "5 run" in done.stdout and "3 already done" in done.stdout
    after = {p.name: p.stat().st_mtime_ns for p in batches.glob("*.npz")}
    assert len(after) == 8
    assert all(after[name] == mtime for name, mtime in before.items())
    whole = tmp_path / "whole"
    assert main([*cal, "--out", str(whole)]) == 0
    resumed = json.loads((out / "calibration.json").read_text())
    assert resumed == json.loads((whole / "calibration.json").read_text())
