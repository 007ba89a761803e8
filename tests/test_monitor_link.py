"""Connection strings, signing keys and the --on-alarm hook of the monitor."""

import hashlib
import shlex
import sys
import time

import pytest

from airspeed_fdi.monitor.alarm import MAX_RUNNING, AlarmHook, AlarmHookError
from airspeed_fdi.monitor.link import LinkError, check_connection, signing_key

ALARM = {"time_s": 201.9, "fault_code": 1, "fault": "pitot", "wall_time": 1.7e9,
         "r1_level": 4.5, "r2_level": 4.9, "r3_level": 0.2, "g1": 3100.0, "g2": 150.0,
         "g3": 2.0}


@pytest.mark.parametrize("text", ["udpin:0.0.0.0:14550", "udpout:10.0.0.2:14550",
                                  "tcp:192.168.4.1:5760", "tcpin:0.0.0.0:5760", "COM3",
                                  "/dev/null"])
def test_usable_connections_pass(text):
    assert check_connection(text) == text


@pytest.mark.parametrize("text, message", [
    ("udpin:14550", "bad address '14550'"), ("tcp:host:port", "bad address 'host:port'"),
    ("serial0", "expected udpin:HOST:PORT"), ("/dev/ttyNOPE9", "no such serial device")])
def test_bad_connections_are_named(text, message):
    with pytest.raises(LinkError, match=message):
        check_connection(text)


def test_signing_key_forms(tmp_path):
    hexkey = "00" * 31 + "ff"
    assert signing_key(hexkey) == bytes(31) + b"\xff"
    assert signing_key("my passphrase") == hashlib.sha256(b"my passphrase").digest()
    (tmp_path / "key").write_text(hexkey + "\n")
    assert signing_key(f"@{tmp_path / 'key'}") == bytes(31) + b"\xff"
    with pytest.raises(LinkError, match="cannot read"):
        signing_key(f"@{tmp_path / 'missing'}")
    with pytest.raises(LinkError, match="empty key"):
        signing_key("")


def test_alarm_environment_is_numbers_formatted_here():
    env = AlarmHook.environment(ALARM)
    assert env == {"AIRSPEED_FDI_ALARM_TIME": "201.900", "AIRSPEED_FDI_FAULT_CODE": "1",
                   "AIRSPEED_FDI_FAULT": "pitot", "AIRSPEED_FDI_WALL_TIME": "1700000000.000",
                   "AIRSPEED_FDI_R1": "4.5", "AIRSPEED_FDI_R2": "4.9", "AIRSPEED_FDI_R3": "0.2",
                   "AIRSPEED_FDI_G1": "3100", "AIRSPEED_FDI_G2": "150", "AIRSPEED_FDI_G3": "2"}


def test_hook_does_not_block_and_caps_running_commands():
    hook = AlarmHook(shlex.join([sys.executable, "-c", "import time; time.sleep(1.5)"]))
    t = time.monotonic()
    started = [hook.fire(ALARM) for _ in range(MAX_RUNNING + 2)]
    assert time.monotonic() - t < 1.0  # fire() returns at once
    assert started == [True] * MAX_RUNNING + [False, False]
    assert hook.n_skipped == 2
    hook.wait(10.0)
    assert hook.running == [] and hook.n_failed == 0


def test_failing_hook_is_counted():
    hook = AlarmHook(shlex.join([sys.executable, "-c", "raise SystemExit(3)"]))
    assert hook.fire(ALARM)
    hook.wait(10.0)
    assert hook.n_started == 1 and hook.n_failed == 1


@pytest.mark.parametrize("command, message", [
    ("", "empty command"), ("'unclosed", "No closing quotation"),
    ("no-such-program-xyz --flag", "'no-such-program-xyz' not found")])
def test_unusable_hook_commands_are_refused(command, message):
    with pytest.raises(AlarmHookError, match=message):
        AlarmHook(command)
