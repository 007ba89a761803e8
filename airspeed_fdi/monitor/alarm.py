"""``--on-alarm CMD``: run a command once per alarm, without a shell.

The command line is split once, at start (``shlex.split``), and run as a list with
``subprocess.Popen``: nothing from the telemetry (untrusted input) is ever part of it.  The
alarm's facts are passed as environment variables only:

| variable | value |
|---|---|
| ``AIRSPEED_FDI_ALARM_TIME`` | stream time of the alarm [s, from the first airspeed sample] |
| ``AIRSPEED_FDI_FAULT_CODE`` | 0 none, 1 pitot, 2 GPS/wind, 3 thrust model, 9 undetermined |
| ``AIRSPEED_FDI_FAULT`` | the code's name |
| ``AIRSPEED_FDI_R1``, ``_R2``, ``_R3`` | least-squares level (47) of R1..R3 at the alarm [m/s] |
| ``AIRSPEED_FDI_G1``, ``_G2``, ``_G3`` | GLRT statistics (42) at the alarm |
| ``AIRSPEED_FDI_WALL_TIME`` | UNIX time the alarm was raised [s] |

The command runs in the background (the monitor does not wait); at most
:data:`MAX_RUNNING` at once, further alarms are then counted as skipped.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import time
from typing import Any

MAX_RUNNING = 4  #: commands running at once at most
PREFIX = "AIRSPEED_FDI_"


class AlarmHookError(ValueError):
    """The --on-alarm command cannot be used (empty, unparsable or not found)."""


class AlarmHook:
    """Runs ``command`` (a command line, split once) on each alarm; see the module docstring."""

    def __init__(self, command: str) -> None:
        try:
            self.argv = shlex.split(command)
        except ValueError as exc:
            raise AlarmHookError(f"--on-alarm {command!r}: {exc}") from None
        if not self.argv:
            raise AlarmHookError("--on-alarm: empty command")
        if shutil.which(self.argv[0]) is None:
            raise AlarmHookError(f"--on-alarm: command {self.argv[0]!r} not found")
        self.running: list[subprocess.Popen] = []
        self.n_started = self.n_failed = self.n_skipped = 0

    @staticmethod
    def environment(alarm: dict[str, Any]) -> dict[str, str]:
        """The variables for one alarm (numbers formatted here, never taken as text)."""
        env = {"ALARM_TIME": f"{float(alarm['time_s']):.3f}",
               "FAULT_CODE": str(int(alarm["fault_code"])),
               "FAULT": str(alarm["fault"]),
               "WALL_TIME": f"{float(alarm['wall_time']):.3f}"}
        for i in (1, 2, 3):
            env[f"R{i}"] = f"{float(alarm[f'r{i}_level']):.6g}"
            env[f"G{i}"] = f"{float(alarm[f'g{i}']):.6g}"
        return {PREFIX + k: v for k, v in env.items()}

    def fire(self, alarm: dict[str, Any]) -> bool:
        """Start the command for ``alarm`` (non-blocking); False if skipped or failed."""
        self.reap()
        if len(self.running) >= MAX_RUNNING:
            self.n_skipped += 1
            return False
        env = dict(os.environ)
        env.update(self.environment(alarm))
        try:
            proc = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
        except OSError:
            self.n_failed += 1
            return False
        self.n_started += 1
        self.running.append(proc)
        return True

    def reap(self) -> None:
        """Collect finished commands (a non-zero exit is counted as failed)."""
        still = []
        for proc in self.running:
            code = proc.poll()
            if code is None:
                still.append(proc)
            elif code != 0:
                self.n_failed += 1
        self.running = still

    def wait(self, timeout: float) -> None:
        """Give running commands up to ``timeout`` [s] to finish (at exit); they are left
        running after that."""
        deadline = time.monotonic() + timeout
        for proc in self.running:
            try:
                proc.wait(max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                pass
        self.reap()
