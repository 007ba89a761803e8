"""Campaigns on a separately started Dask cluster (``--scheduler tcp://...``), and a worker
killed mid-run.

The scheduler and two worker processes are started as the Dask command-line tools would be
on other machines (``python -m distributed.cli.dask_scheduler`` / ``dask_worker``), on the
loopback interface only, with bounded waits, and stopped at the end of the module.
"""

from __future__ import annotations

import functools
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from campaign_gate import gated, kill_holder
from conftest import project_env

from airspeed_fdi.campaign import store
from airspeed_fdi.campaign.engine import run_campaign
from airspeed_fdi.campaign.runner import run_task
from airspeed_fdi.campaign.tasks import FlightTask, scheme_pairs
from airspeed_fdi.config import DiagnoserConfig

HERE = Path(__file__).resolve().parent
START_TIMEOUT_S = 180.0  #: bound on the cluster's start (a loaded 2-core machine)
RUN_TIMEOUT_S = 600.0


def _stop(proc: subprocess.Popen) -> None:
    """Stop a process group we started: SIGTERM, then SIGKILL after 20 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=20)


def _scheduler_address(proc: subprocess.Popen) -> str:
    """Read the scheduler's log until it says where it listens (bounded)."""
    found: list[str] = []
    lines: list[str] = []

    def read() -> None:
        for line in proc.stderr:
            lines.append(line)
            m = re.search(r"Scheduler at:\s+(tcp://127\.0\.0\.1:\d+)", line)
            if m:
                found.append(m.group(1))
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(START_TIMEOUT_S)
    if not found:
        raise AssertionError("the Dask scheduler did not start:\n" + "".join(lines))
    # keep draining its log so that it never blocks on a full pipe
    threading.Thread(target=proc.stderr.read, daemon=True).start()
    return found[0]


@pytest.fixture(scope="module")
def cluster():
    """``(address, worker process)`` of a scheduler and 2 single-threaded workers."""
    from distributed import Client

    env = project_env(PYTHONPATH=os.pathsep.join((str(HERE), str(HERE.parent))))
    sched = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--no-show"], env=env, stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL, text=True, start_new_session=True)
    workers = None
    try:
        address = _scheduler_address(sched)
        workers = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
             "127.0.0.1", "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
             "--memory-limit", "0"], env=env, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True)
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address
    finally:
        if workers is not None:
            _stop(workers)
        _stop(sched)


def _tasks() -> list[FlightTask]:
    schemes = scheme_pairs({"paper": DiagnoserConfig()})
    return [FlightTask(kind=kind, seed=seed, duration_s=240.0, backend="synthetic",
                       magnitude=None if kind == "h0" else 8.0,
                       onset_s=None if kind == "h0" else 150.0, schemes=schemes)
            for seed, kind in enumerate(["h0", "step", "h0", "step", "h0", "step"])]


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> dict:
    """The unkilled reference: every flight in this process."""
    run = run_campaign(_tasks(), tmp_path_factory.mktemp("serial"), run_task, workers=0,
                       progress=False)
    assert len(run.computed) == len(_tasks())
    return run.results


def _assert_same(results: dict, reference: dict) -> None:
    assert results.keys() == reference.keys()
    for task_id, want in reference.items():
        got = results[task_id]
        assert got.keys() == want.keys()
        for k, v in want.items():
            if "wall_s" not in k:
                np.testing.assert_array_equal(got[k], v, err_msg=f"{task_id} {k}")


@pytest.mark.slow
def test_external_scheduler_gives_the_serial_results(cluster, serial, tmp_path):
    run = run_campaign(_tasks(), tmp_path, run_task, scheduler=cluster, progress=False,
                       connect_timeout_s=60.0, batch_hours=0.14)
    assert not run.failed and run.batches == 3
    _assert_same(run.results, serial)
    stored, _ = store.load_results(tmp_path)
    _assert_same(stored, serial)


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_nothing(cluster, serial, tmp_path):
    """SIGKILL the worker process that holds flight 3 (held by a gate until the kill): Dask
    re-runs its batch elsewhere, the run completes with the unkilled run's results."""
    gate = tmp_path / "gate"
    gate.mkdir()
    killer, killed, errors = kill_holder(gate, 3, RUN_TIMEOUT_S)
    fn = functools.partial(gated, gate_dir=str(gate), hold=(3,))
    start = time.monotonic()
    run = run_campaign(_tasks(), tmp_path / "out", fn, scheduler=cluster, progress=False,
                       connect_timeout_s=60.0, batch_hours=0.05)  # one flight per batch
    killer.join(RUN_TIMEOUT_S)
    assert not errors, errors
    assert killed and killed[0] != os.getpid()
    assert time.monotonic() - start < RUN_TIMEOUT_S
    assert not run.failed, run.failed
    _assert_same(run.results, serial)
    stored, _ = store.load_results(tmp_path / "out")
    _assert_same(stored, serial)
