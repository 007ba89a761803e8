"""A flight function that holds chosen flights until released, for kill-and-resume tests.

A held flight writes ``held-<seed>`` (its process id inside) into the gate folder and waits,
bounded by :data:`HOLD_TIMEOUT_S`, for a file ``release`` there.  A test can then kill the
campaign or the worker at a known point (the flights before are stored, the held one is in
flight), whatever the speed of the machine: no sleep races the work.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

HOLD_TIMEOUT_S = 600.0  #: a held flight gives up after this long [s]


def gated(task: Any, gate_dir: str, hold: tuple[int, ...], fn: Any = None) -> dict:
    """``fn(task)`` (default: the campaign's ``run_task``), held first if ``task.seed`` is in
    ``hold`` until ``gate_dir/release`` exists."""
    if fn is None:
        from airspeed_fdi.campaign.runner import run_task as fn
    gate = Path(gate_dir)
    if task.seed in hold and not (gate / "release").exists():
        # Written whole, then renamed: a reader that sees the file sees the pid in it.
        partial = gate / f".held-{task.seed}.{os.getpid()}"
        partial.write_text(str(os.getpid()))
        os.replace(partial, gate / f"held-{task.seed}")
        deadline = time.monotonic() + HOLD_TIMEOUT_S
        while not (gate / "release").exists():
            if time.monotonic() > deadline:
                raise TimeoutError(f"flight seed {task.seed}: never released")
            time.sleep(0.01)
    return fn(task)


def wait_for(predicate: Any, timeout_s: float, what: str) -> None:
    """Poll ``predicate()`` every 10 ms until true; fail after ``timeout_s`` naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.01)


def kill_holder(gate: Path, seed: int, timeout_s: float
                ) -> tuple[threading.Thread, list[int], list[BaseException]]:
    """Start a thread that SIGKILLs the process holding flight ``seed`` (once its
    ``held-<seed>`` appears in ``gate``) and then releases the gate.  Returns the thread, the
    killed pids and the errors it met (a test asserts on both after joining it)."""
    killed: list[int] = []
    errors: list[BaseException] = []

    def run() -> None:
        try:
            wait_for(lambda: (gate / f"held-{seed}").exists(), timeout_s,
                     f"flight {seed} to start")
            pid = int((gate / f"held-{seed}").read_text())
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)
        finally:
            (gate / "release").write_text("")

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, killed, errors


def main(gate_dir: str, hold: str, *argv: str) -> int:
    """``airspeed-fdi ARGV`` with the campaign's flights gated (``hold``: comma-separated
    seeds); what the killed process of a CLI resume test runs."""
    from airspeed_fdi import cli
    from airspeed_fdi.campaign import runner

    seeds = tuple(int(s) for s in hold.split(","))
    runner.run_task = functools.partial(gated, gate_dir=gate_dir, hold=seeds,
                                        fn=runner.run_task)
    return cli.main(list(argv))


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
