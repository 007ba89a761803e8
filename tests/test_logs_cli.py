"""``airspeed-fdi replay``: the command end to end, and one-line errors (exit 2, no traceback)
for user errors."""

import json

import numpy as np
import pytest

from airspeed_fdi.cli import main
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.logs.writers import write_tlog
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tr = synthetic_flight(duration=400.0, seed=8)
    tel = {k: tr[k] for k in TELEMETRY_NAMES}
    d = tmp_path_factory.mktemp("cli")
    return tel, write_tlog(d / "flight.tlog", tel)


def test_replay_with_injection_writes_everything(flight, tmp_path, capsys):
    _, path = flight
    code = main(["replay", str(path), "--inject", "step:10@300", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "v_pitot   <- VFR_HUD.airspeed" in out
    assert "injected: step +10 m/s at 300 s" in out and "isolated as pitot" in out
    stem = tmp_path / "flight_replay_step+10@300"
    for suffix in (".csv", ".png", "_summary.json", "_summary.txt"):
        assert (tmp_path / f"{stem.name}{suffix}").is_file()
    summary = json.loads((tmp_path / "flight_replay_step+10@300_summary.json").read_text())
    assert summary["fault"]["detected"] and summary["fault"]["delay_s"] < 10.0


def test_replay_a_csv_with_column_options(flight, tmp_path, capsys):
    tel, _ = flight
    renamed = {"t": tel["time"], "ias_kt": tel["v_pitot"] / 0.514444, **{
        k: tel[k] for k in TELEMETRY_NAMES if k not in ("time", "v_pitot")}}
    path = write_table_csv(tmp_path / "own.csv", renamed)
    args = ["replay", str(path), "--out", str(tmp_path), "--no-plot", "--stop", "200",
            "--column", "time=t:s", "--column", "v_pitot=ias_kt:knots"]
    for name in TELEMETRY_NAMES[2:]:
        args += ["--column", f"{name}={name}"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "v_pitot   <- csv:ias_kt [knots]" in out
    res = np.genfromtxt(tmp_path / "own_replay.csv", delimiter=",", names=True)
    assert res["v_pitot"][0] == pytest.approx(tel["v_pitot"][0], rel=1e-6)
    assert not (tmp_path / "own_replay.png").exists()


def _one_line_error(capsys, argv, pattern):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("airspeed-fdi replay: error: ")
    import re
    assert re.search(pattern, lines[0]), lines[0]


def test_user_errors_are_one_line(flight, tmp_path, capsys):
    tel, path = flight
    _one_line_error(capsys, ["replay", str(tmp_path / "missing.tlog")], "cannot read")
    (tmp_path / "empty.bin").write_bytes(b"")
    _one_line_error(capsys, ["replay", str(tmp_path / "empty.bin")], r"empty\.bin: empty file")
    noair = write_tlog(tmp_path / "noair.tlog", {k: v for k, v in tel.items()
                                                   if k != "v_pitot"})
    _one_line_error(capsys, ["replay", str(noair)], r"no airspeed found .*VFR_HUD")
    _one_line_error(capsys, ["replay", str(path), "--inject", "step8@300"],
                    r"fault 'step8@300': expected step:A@T")
    _one_line_error(capsys, ["replay", str(path), "--via-fmu", "--fmu",
                             str(tmp_path / "none.fmu"), "--out", str(tmp_path)],
                    r"none\.fmu: no diagnoser FMU there; build it with `python build_fmu.py`")
    (tmp_path / "bad.toml").write_text("[diagnoser]\nmass = -1\n")
    _one_line_error(capsys, ["replay", str(path), "--config", str(tmp_path / "bad.toml")],
                    r"DiagnoserConfig\.mass: must be > 0")
    cms = write_table_csv(tmp_path / "cms.csv", dict(tel, v_pitot=tel["v_pitot"] * 100))
    _one_line_error(capsys, ["replay", str(cms)], r"v_pitot from csv:v_pitot.*cm/s")
    _one_line_error(capsys, ["replay", str(path), "--column", "v_pitot"],
                    r"--column 'v_pitot': expected SIGNAL=COLUMN\[:UNIT\]")
    _one_line_error(capsys, ["replay", str(path), "--nprop-fit", "5"],
                    r"--nprop-fit '5': expected START:STOP")


def test_damaged_log_still_replays_with_warnings(flight, tmp_path, capsys):
    _, path = flight
    data = path.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: int(len(data) * 0.8) + 5])  # 5 bytes into a message
    assert main(["replay", str(cut), "--out", str(tmp_path), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "warning:" in out and "truncated" in out
