"""The monitor on a tlog streamed over loopback UDP (127.0.0.1), faster than real time: the
same alarm, fault code and CSV as the offline ``airspeed-fdi replay`` of the log; the alarm
hook; Ctrl-C; a bad connection string.  Every socket, thread and process is bounded."""

import csv
import json
import selectors
import shlex
import signal
import socket
import subprocess
import sys
import time

import pytest
from monitor_helpers import make_tlog, send, tlog_messages

from airspeed_fdi.cli import main

PROC_TIMEOUT_S = 90


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    """A 240 s tlog with a 5 m/s pitot step at 200 s, and its offline replay (the CLI)."""
    d = tmp_path_factory.mktemp("stream")
    tlog = make_tlog(d / "flight.tlog")
    assert main(["replay", str(tlog), "--out", str(d / "replay"), "--no-plot"]) == 0
    summary = json.loads((d / "replay" / "flight_replay_summary.json").read_text())
    assert summary["alarms"], "the test flight must raise an alarm offline"
    with (d / "replay" / "flight_replay.csv").open() as f:
        rows = list(csv.reader(f))
    return {"tlog": tlog, "summary": summary, "csv": rows,
            "messages": [m.get_msgbuf() for m in tlog_messages(tlog)]}


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "airspeed_fdi", "monitor", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + 60
    line = ""
    while "monitoring" not in line:  # the socket is bound once this is printed
        assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read()
        if sel.select(timeout=1.0):
            line = proc.stdout.readline()
    sel.close()
    return proc


def _finish(proc):
    try:
        out, err = proc.communicate(timeout=PROC_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"monitor did not stop: {err}")
    return proc.returncode, out, err


HOOK = ("import json, os, sys; json.dump({'argv': sys.argv[1:], 'env': {k: v for k, v in "
        "os.environ.items() if k.startswith('AIRSPEED_FDI_')}}, open(sys.argv[1], 'w'))")


def test_monitor_over_udp_equals_offline_replay(faulted, tmp_path):
    port = _free_port()
    hook_out = tmp_path / "hook.json"
    hook = shlex.join([sys.executable, "-c", HOOK, str(hook_out), "$(touch pwned)"])
    proc = _start([f"udpin:127.0.0.1:{port}", "--no-ui", "--log", "live.csv",
                   "--max-idle", "1.5", "--duration", "80", "--on-alarm", hook], tmp_path)
    sent = send(port, faulted["messages"])
    code, out, err = _finish(proc)
    assert code == 0, err
    summary = json.loads((tmp_path / "live_summary.json").read_text())
    assert summary["counts"]["messages"] + summary["counts"]["before_lock"] == sent
    # the alarm time and fault code of the offline replay, exactly
    assert summary["alarms"] == [{k: a[k] for k in ("time_s", "fault_code", "fault")}
                                 for a in faulted["summary"]["alarms"]]
    assert summary["alarms"][0]["fault_code"] == 1
    # the replay CSV's columns, row by row, byte for byte
    with (tmp_path / "live.csv").open() as f:
        live = list(csv.reader(f))
    header = faulted["csv"][0]
    assert live[0][:len(header)] == header
    assert live[0][len(header):] == ["link_ok", "stale", "wall_time"]
    assert [r[:len(header)] for r in live[1:]] == faulted["csv"][1:]
    assert "ALARM pitot (fault code 1)" in out
    # the hook ran once, with the facts in its environment and its arguments untouched
    deadline = time.monotonic() + 10
    while not hook_out.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    got = json.loads(hook_out.read_text())
    env = got["env"]
    alarm = faulted["summary"]["alarms"][0]
    assert float(env["AIRSPEED_FDI_ALARM_TIME"]) == pytest.approx(alarm["time_s"], abs=1e-3)
    assert env["AIRSPEED_FDI_FAULT_CODE"] == "1" and env["AIRSPEED_FDI_FAULT"] == "pitot"
    for k in ("R1", "R2", "R3", "G1", "G2", "G3", "WALL_TIME"):
        float(env[f"AIRSPEED_FDI_{k}"])
    assert float(env["AIRSPEED_FDI_G2"]) > 0
    assert got["argv"][1] == "$(touch pwned)" and not (tmp_path / "pwned").exists()
    assert summary["on_alarm"] == {"started": 1, "failed": 0, "skipped": 0}


def test_sigint_exits_cleanly_and_keeps_the_log(faulted, tmp_path):
    port = _free_port()
    proc = _start([f"udpin:127.0.0.1:{port}", "--no-ui", "--log", "live.csv",
                   "--duration", "80"], tmp_path)
    half = faulted["messages"][: len(faulted["messages"]) // 2]
    send(port, half)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    code, out, err = _finish(proc)
    assert code == 0 and "Traceback" not in err, err
    assert "interrupted: closing the log" in out
    with (tmp_path / "live.csv").open() as f:
        rows = list(csv.reader(f))
    summary = json.loads((tmp_path / "live_summary.json").read_text())
    assert len(rows) - 1 == summary["rows"] > 1000  # every diagnosed row is in the file
    assert rows[-1][0] == f"{(summary['rows'] - 1) / 10:.9g}"  # the last row is whole
    header = faulted["csv"][0]
    assert [r[:len(header)] for r in rows[1:]] == faulted["csv"][1:len(rows)]


@pytest.mark.parametrize("connection, message", [
    ("bogus", "connection 'bogus': expected udpin:HOST:PORT"),
    ("udpin:127.0.0.1:99999", "bad address '127.0.0.1:99999'"),
    ("/dev/nonexistent-tty", "no such serial device"),
])
def test_bad_connection_is_one_line_and_exit_2(connection, message, capsys):
    assert main(["monitor", connection, "--no-ui"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_log_file_is_not_a_connection(faulted, capsys):
    assert main(["monitor", str(faulted["tlog"]), "--no-ui"]) == 2
    assert "is a file, not a serial device" in capsys.readouterr().err


def test_bad_on_alarm_command_is_refused(capsys):
    assert main(["monitor", "udpin:127.0.0.1:0", "--on-alarm", "no-such-command-xyz"]) == 2
    assert "command 'no-such-command-xyz' not found" in capsys.readouterr().err


def test_signing_key_from_a_file_on_the_command_line(faulted, tmp_path):
    from monitor_helpers import packer

    from airspeed_fdi.monitor.link import signing_key

    (tmp_path / "key.txt").write_text("correct horse battery staple\n")
    pack = packer(signing_key("correct horse battery staple"))
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None)
    msgs = [mav.decode(bytearray(b)) for b in faulted["messages"][:1500]]
    bufs = []
    for i, m in enumerate(msgs):
        bufs.append(pack(m))
        if i % 5 == 0:
            bufs.append(faulted["messages"][i])  # unsigned copy
    port = _free_port()
    proc = _start([f"udpin:127.0.0.1:{port}", "--no-ui", "--log", "live.csv",
                   "--signing-key", f"@{tmp_path / 'key.txt'}", "--max-idle", "1.0",
                   "--duration", "60"], tmp_path)
    send(port, bufs)
    code, out, err = _finish(proc)
    assert code == 0, err
    s = json.loads((tmp_path / "live_summary.json").read_text())
    assert s["counts"]["unsigned"] == 300 and s["counts"]["bad_signature"] == 0
    assert s["counts"]["messages"] + s["counts"]["before_lock"] == 1500
    assert "unsigned 300" in out
