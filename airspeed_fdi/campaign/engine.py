"""Run a campaign's flights on Dask in batches, one columnar result file per batch, resumable.

* ``workers=0``: run in this process, one batch after the other (tests, debugging).
* ``workers=N``: a local cluster of N single-threaded worker processes (forked from this
  process on Linux: :data:`LOCAL_START_METHOD`).
* ``scheduler="tcp://HOST:PORT"``: an existing Dask cluster (any number of machines).

Flights go to the workers in *batches* (:func:`plan_batches`): one Dask task flies a list of
flights and returns their summaries packed column-wise (:func:`airspeed_fdi.campaign.store.pack`),
so the per-task costs of Dask (scheduling, transfer, the client's atomic file write) are paid
once per batch of seconds of work, not once per flight.  Batches are sized from the task list
and the number of workers, shrinking towards the end so that the workers finish together
(:func:`plan_batches`).

Finished flights are found in the store and skipped; each batch is written by the client as
soon as it arrives (atomically), so killing the campaign loses at most the batches in flight,
and a killed worker's batch is re-run by Dask on another worker.  A corrupt result file is
reported, moved to ``corrupt/`` and its flights re-run.  A flight that raises is recorded in
``errors/<id>.txt``; the others go on.  The progress bar counts flight hours (so its ETA is
in wall-clock time per flight hour) and shows flights done.

Each batch also reports where and how long it ran (:class:`BatchTiming`: the CPU time of
its thread and worker process, the time it waited for a core) and each flight its CPU time
(``CampaignRun.batch_log``, ``CampaignRun.flight_cpu_s``): on a shared machine the wall clock
measures the other users' load, these do not (``benchmarks/bench_campaign.py``).
"""

from __future__ import annotations

import logging
import math
import os
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign import store
from airspeed_fdi.campaign.tasks import FlightTask

TaskFn = Callable[[FlightTask], Mapping[str, Any]]

#: flight hours per batch at least, but one flight: the floor of the last batches (0.25 fh,
#: ~0.1 s of work: the workers finish within that of each other; Dask's per-task cost is
#: ~5-10 ms)
MIN_BATCH_HOURS = 0.25
MAX_BATCH_HOURS = 5.0  #: flight hours per batch at most (a kill loses little)
#: Dask settings of the local cluster (scheduler, nannies, workers; for ``--scheduler``
#: clusters set them there, e.g. ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False dask
#: worker ...``): no statistical profiler (it sampled the flying thread every 10 ms, ~15 %
#: on top of the flights), and the periodic housekeeping of an idle cluster slowed from
#: 0.04 to 0.01 CPU-s per second in the calling process and from 0.02 to 0.004 in each
#: worker (event-loop tick 20 ms -> 0.5 s, system monitor 0.5 -> 2 s, memory monitor 0.1 ->
#: 1 s; no work stealing: the batches wait in the scheduler's queue until a worker is free)
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                       "distributed.admin.tick.interval": "500ms",
                       "distributed.admin.system-monitor.interval": "2s",
                       "distributed.worker.memory.monitor-interval": "1s",
                       "distributed.scheduler.work-stealing": False}
#: how the local cluster's nannies start their worker processes: ``fork`` on Linux (a copy
#: of this process, its imports included: the cluster is up in 0.1-0.6 s instead of 1.6-3.2 s
#: and shuts down in 0.06-0.12 s instead of 0.7-1.8 s on a loaded 2-core machine, see
#: docs/campaigns.md "Start-up"), else Dask's default (``spawn``: a fresh interpreter that
#: imports everything again; also what a nanny uses to restart a killed worker).  A method
#: the user chose for Dask (the environment variable :data:`START_METHOD_ENV`, e.g. ``spawn``
#: where the calling process runs threads that must not be forked) is kept instead.
LOCAL_START_METHOD: str | None = "fork" if sys.platform == "linux" else None
#: Dask's own environment variable for ``distributed.worker.multiprocessing-method``
START_METHOD_ENV = "DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD"


def local_start_method() -> str | None:
    """The start method the local cluster sets: None (Dask's configuration decides) when the
    user set :data:`START_METHOD_ENV`, else :data:`LOCAL_START_METHOD`."""
    return None if os.environ.get(START_METHOD_ENV) else LOCAL_START_METHOD


@dataclass
class CampaignRun:
    """What a call of :func:`run_campaign` found and did."""

    results: dict[str, dict[str, Any]] = field(default_factory=dict)  #: id -> result
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  #: id -> one-line error
    corrupt: list[str] = field(default_factory=list)  #: messages about moved-aside files
    wall_s: float = 0.0
    hours_computed: float = 0.0
    batches: int = 0  #: batches run by this call
    #: (seconds since the call started, flight hours finished) after each batch
    timeline: list[tuple[float, float]] = field(default_factory=list)
    #: one :class:`BatchTiming` per batch run by this call, in the order they finished
    batch_log: list[BatchTiming] = field(default_factory=list)
    #: id -> CPU time of the flight's own thread [s] (flights run by this call)
    flight_cpu_s: dict[str, float] = field(default_factory=dict)
    #: wall clock (``time.time()``) when each phase of the call ended [s]: ``start``,
    #: ``loaded`` (stored results read), ``cluster`` (Dask client ready), ``submitted``,
    #: ``results`` (the last batch stored), ``closed`` (cluster shut down), ``end``
    phases: dict[str, float] = field(default_factory=dict)
    #: CPU time of the calling process during the call [s] (with a local cluster: its
    #: scheduler and nannies too, and storing the batches)
    client_cpu_s: float = 0.0


@dataclass(frozen=True)
class BatchTiming:
    """Where and how long one batch ran (clocks of the worker that ran it).

    ``cpu_s`` is the CPU time of the thread that flew the batch, ``process_cpu_s`` that of
    the whole worker process meanwhile (Dask's own threads included), ``wait_s`` the time the
    flying thread was ready to run but waited for a core (Linux ``schedstat``; NaN
    elsewhere): the share of the wall time that other load on the machine took.
    """

    worker: str  #: ``host:pid`` of the worker process
    start: float  #: wall clock (``time.time()``) at the start [s]
    stop: float  #: ... and at the end [s]
    cpu_s: float
    process_cpu_s: float
    wait_s: float
    flights: int
    #: wall clock when the worker process was started [s] (NaN if unknown)
    process_start: float = math.nan
    first_id: str = ""  #: task id of the batch's first flight

    @property
    def wall_s(self) -> float:
        return self.stop - self.start


def _run_queue_wait_s() -> float:
    """Time this thread has spent runnable but waiting for a CPU [s] (NaN if unknown)."""
    try:
        with open(f"/proc/self/task/{threading.get_native_id()}/schedstat") as fh:
            return int(fh.read().split()[1]) * 1e-9
    except (OSError, ValueError, IndexError):
        return math.nan


_PROCESS_START: dict[int, float] = {}  #: pid -> start (a forked worker has its own pid)


def _process_start() -> float:
    """Wall clock when this process was started [s] (Linux ``/proc``; NaN elsewhere), looked
    up once per process: its age (``/proc/uptime`` less the start tick of
    ``/proc/self/stat``) before ``time.time()``, on the same clock as the batches' stamps."""
    pid = os.getpid()
    if pid not in _PROCESS_START:
        try:
            with open("/proc/self/stat") as fh:  # field 22 (after the ")" of the name: 20)
                ticks = int(fh.read().rsplit(")", 1)[1].split()[19])
            with open("/proc/uptime") as fh:
                uptime = float(fh.read().split()[0])
            age = uptime - ticks / os.sysconf("SC_CLK_TCK")
            _PROCESS_START[pid] = time.time() - age
        except (OSError, ValueError, IndexError):
            _PROCESS_START[pid] = math.nan
    return _PROCESS_START[pid]


def _user_error(message: str) -> Exception:
    from airspeed_fdi.cli import UserError

    return UserError(message)


def plan_batches(tasks: list[FlightTask], workers: int,
                 batch_hours: float | None = None) -> list[list[FlightTask]]:
    """Consecutive tasks grouped into batches (each holds at least one flight).

    Default (guided): each batch gets the flight hours still to plan / (2 x workers),
    clamped to [:data:`MIN_BATCH_HOURS`, :data:`MAX_BATCH_HOURS`], so the batches shrink
    towards the end of the campaign: the workers finish together (the last batches are
    small) while the early ones amortise Dask's per-task costs.  A given ``batch_hours``
    makes every batch that size.
    """
    if batch_hours is not None and not (batch_hours > 0.0 and math.isfinite(batch_hours)):
        raise ValueError(f"batch_hours must be a positive number of flight hours, got "
                         f"{batch_hours!r}")
    remaining = sum(t.hours for t in tasks)
    batches: list[list[FlightTask]] = []
    i = 0
    while i < len(tasks):
        size = batch_hours if batch_hours is not None else min(
            MAX_BATCH_HOURS, max(MIN_BATCH_HOURS, remaining / (2.0 * max(1, workers))))
        batch, hours = [tasks[i]], tasks[i].hours
        i += 1
        while i < len(tasks) and hours + tasks[i].hours <= size * (1.0 + 1e-9):
            hours += tasks[i].hours
            batch.append(tasks[i])
            i += 1
        batches.append(batch)
        remaining -= hours
    return batches


def run_batch(fn: TaskFn, tasks: list[FlightTask]) -> dict[str, Any]:
    """Fly a batch (what a Dask worker runs): packed results and the failures.

    Returns ``{"packed": store.pack(...) of the flights that worked (with their ``task``
    JSON), "failed": [(task id, one-line error, traceback)], "timing": BatchTiming,
    "flight_cpu_s": {task id: CPU time of the flight [s]}}``.
    """
    start, cpu0, proc0 = time.time(), time.thread_time(), time.process_time()
    wait0 = _run_queue_wait_s()
    ids, results, failed, flight_cpu = [], [], [], {}
    for task in tasks:
        c0 = time.thread_time()
        try:
            result = dict(fn(task))
        except Exception as exc:  # noqa: BLE001 - recorded, campaign goes on
            line = f"{type(exc).__name__}: {exc}".splitlines()[0]
            failed.append((task.task_id, line, traceback.format_exc()))
            continue
        finally:
            flight_cpu[task.task_id] = time.thread_time() - c0
        result["task"] = task.to_json()
        ids.append(task.task_id)
        results.append(result)
    packed = store.pack(ids, results) if ids else None
    timing = BatchTiming(worker=f"{socket.gethostname()}:{os.getpid()}", start=start,
                         stop=time.time(), cpu_s=time.thread_time() - cpu0,
                         process_cpu_s=time.process_time() - proc0,
                         wait_s=_run_queue_wait_s() - wait0, flights=len(tasks),
                         process_start=_process_start(),
                         first_id=tasks[0].task_id if tasks else "")
    return {"packed": packed, "failed": failed, "timing": timing,
            "flight_cpu_s": flight_cpu}


def _progress(tasks: list[FlightTask], n_total: int, n_done: int, enabled: bool):
    from tqdm import tqdm

    bar = tqdm(total=round(sum(t.hours for t in tasks), 3), unit="fh", disable=not enabled,
               desc="flight hours", file=sys.stderr, dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} fh [{elapsed}<{remaining}, "
                          "{rate_fmt}] {postfix}")
    bar.set_postfix_str(f"flights {n_done}/{n_total}")
    return bar


def connect(workers: int, scheduler: str | None, timeout_s: float = 10.0):
    """A Dask client: to ``scheduler`` if given, else a local cluster of ``workers``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise _user_error(f"--scheduler {scheduler}: cannot reach the Dask scheduler "
                              f"({type(exc).__name__}: {exc})") from exc
    import dask

    # the scheduler always serves HTTP (None does not stop it): loopback, any free port.
    # LOCAL_WORKER_CONFIG: no statistical profiler, slower idle housekeeping; the workers
    # forked (LOCAL_START_METHOD) while these settings hold, so they hold there too
    settings = dict(LOCAL_WORKER_CONFIG)
    method = local_start_method()
    if method is not None:
        settings["distributed.worker.multiprocessing-method"] = method
    with dask.config.set(settings):
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                   silence_logs=logging.ERROR)
        except (RuntimeError, OSError, ValueError) as exc:
            chosen = os.environ.get(START_METHOD_ENV)
            hint = f" with {START_METHOD_ENV}={chosen!r}" if chosen else ""
            raise _user_error(f"--workers {workers}: the local Dask cluster did not "
                              f"start{hint} ({type(exc).__name__}: {exc})") from exc
    return Client(cluster)


def run_campaign(tasks: Iterable[FlightTask], outdir: str | Path, fn: TaskFn,
                 workers: int = 2, scheduler: str | None = None, progress: bool = True,
                 log: Callable[[str], None] | None = None,
                 connect_timeout_s: float = 10.0,
                 batch_hours: float | None = None) -> CampaignRun:
    """Run every task not yet finished in ``outdir``; returns all results (old and new).

    Args:
        tasks: the campaign (duplicates by id are run once).
        outdir: output directory; results go to ``outdir/batches/<id>.npz``.
        fn: the per-flight function (module level, so that Dask can pickle it).
        workers: 0 = in this process, N = local cluster of N processes.
        scheduler: address of an existing Dask scheduler (overrides ``workers``).
        progress: show the tqdm bar on stderr.
        log: where to print warnings (default stderr).
        connect_timeout_s: how long to wait for ``scheduler`` [s].
        batch_hours: flight hours per batch (default: see :func:`plan_batches`).
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    outdir = Path(outdir)
    (outdir / store.BATCH_DIR).mkdir(parents=True, exist_ok=True)
    unique: dict[str, FlightTask] = {}
    for task in tasks:
        unique.setdefault(task.task_id, task)
    all_tasks = list(unique.values())
    run = CampaignRun()
    start = time.perf_counter()
    run.phases["start"] = time.time()
    cpu0 = time.process_time()
    stored, run.corrupt = store.load_results(outdir, log)
    run.phases["loaded"] = time.time()
    pending = []
    for task in all_tasks:
        if task.task_id in stored:
            run.results[task.task_id] = stored[task.task_id]
            run.skipped.append(task.task_id)
        else:
            pending.append(task)
    bar = _progress(pending, len(all_tasks), len(run.skipped), progress)
    done = len(run.skipped)

    def finish(batch: list[FlightTask], out: Mapping[str, Any]) -> None:
        nonlocal done
        if out["packed"] is not None:
            store.write_batch(outdir, out["packed"])
            for task_id, r in store.unpack(out["packed"]):
                run.results[task_id] = r
                run.computed.append(task_id)
                store.clear_error(outdir, task_id)
        for task_id, line, tb in out["failed"]:
            store.write_error(outdir, task_id, f"{unique[task_id].to_json()}\n\n{tb}")
            run.failed[task_id] = line
        run.hours_computed += sum(t.hours for t in batch if t.task_id in run.results)
        run.batches += 1
        if out.get("timing") is not None:
            run.batch_log.append(out["timing"])
            run.flight_cpu_s.update(out["flight_cpu_s"])
        run.timeline.append((time.perf_counter() - start, run.hours_computed))
        done += len(batch)
        bar.update(sum(t.hours for t in batch))
        bar.set_postfix_str(f"flights {done}/{len(all_tasks)}")

    try:
        if pending:
            if scheduler or workers > 0:
                _run_dask(pending, fn, workers, scheduler, finish, connect_timeout_s,
                          batch_hours, run.phases)
            else:
                for batch in plan_batches(pending, 1, batch_hours):
                    finish(batch, run_batch(fn, batch))
                run.phases["results"] = time.time()
    finally:
        bar.close()
        run.wall_s = time.perf_counter() - start
        run.phases["end"] = time.time()
        run.client_cpu_s = time.process_time() - cpu0
    return run


def _run_dask(pending: list[FlightTask], fn: TaskFn, workers: int, scheduler: str | None,
              finish: Callable[[list[FlightTask], Mapping[str, Any]], None],
              timeout_s: float, batch_hours: float | None,
              phases: dict[str, float]) -> None:
    from distributed import as_completed

    client = connect(workers, scheduler, timeout_s)
    phases["cluster"] = time.time()
    try:
        n_workers = len(client.scheduler_info().get("workers", {})) or max(1, workers)
        futures = {}
        for batch in plan_batches(pending, n_workers, batch_hours):
            key = f"flights-{store.batch_id(t.task_id for t in batch)}"
            futures[client.submit(run_batch, fn, batch, key=key, pure=False)] = batch
        phases["submitted"] = time.time()
        for fut in as_completed(futures):
            batch = futures[fut]
            try:
                out = fut.result()
            except Exception as exc:  # noqa: BLE001 - the whole batch failed (KilledWorker)
                tb = "".join(traceback.format_exception(exc))
                line = f"{type(exc).__name__}: {exc}".splitlines()[0]
                out = {"packed": None, "failed": [(t.task_id, line, tb) for t in batch]}
            finish(batch, out)
            fut.release()
        phases["results"] = time.time()
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
        phases["closed"] = time.time()
