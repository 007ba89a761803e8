"""Run a campaign's tasks on Dask, one result file per task, resumable.

* ``workers=0``: run in this process, one task after the other (tests, debugging).
* ``workers=N``: a local cluster of N single-threaded worker processes.
* ``scheduler="tcp://HOST:PORT"``: an existing Dask cluster.

Finished tasks are found by their result files and skipped; each new result is written as soon
as it arrives (the client writes, atomically), so killing the campaign loses at most the tasks
in flight.  A corrupt result file is reported, moved to ``corrupt/`` and its task re-run.  A
task that raises is recorded in ``errors/<id>.txt``; the others go on.  The progress bar counts
flight hours (so its ETA is in wall-clock time per flight hour) and shows tasks done.
"""

from __future__ import annotations

import logging
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign import store
from airspeed_fdi.campaign.tasks import FlightTask

TaskFn = Callable[[FlightTask], Mapping[str, Any]]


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


def _user_error(message: str) -> Exception:
    from airspeed_fdi.cli import UserError

    return UserError(message)


def _load_finished(tasks: list[FlightTask], outdir: Path, run: CampaignRun,
                   log: Callable[[str], None]) -> list[FlightTask]:
    pending = []
    for task in tasks:
        path = store.result_path(outdir, task.task_id)
        if not path.exists():
            pending.append(task)
            continue
        try:
            run.results[task.task_id] = store.read_result(path)
            run.skipped.append(task.task_id)
        except store.CorruptResult as exc:
            dest = store.quarantine(outdir, path)
            msg = f"{exc}; moved to {dest}, task will be re-run"
            run.corrupt.append(msg)
            log(f"warning: {msg}")
            pending.append(task)
    return pending


def _finish(task: FlightTask, result: Mapping[str, Any], outdir: Path,
            run: CampaignRun) -> None:
    result = dict(result)
    result["task"] = task.to_json()
    store.write_result(outdir, task.task_id, result)
    store.clear_error(outdir, task.task_id)
    run.results[task.task_id] = store.read_result(store.result_path(outdir, task.task_id))
    run.computed.append(task.task_id)
    run.hours_computed += task.hours


def _fail(task: FlightTask, exc: BaseException, tb: str, outdir: Path,
          run: CampaignRun) -> None:
    line = f"{type(exc).__name__}: {exc}".splitlines()[0]
    store.write_error(outdir, task.task_id, f"{task.to_json()}\n\n{tb}")
    run.failed[task.task_id] = line


def _progress(tasks: list[FlightTask], n_total: int, n_done: int, enabled: bool):
    from tqdm import tqdm

    bar = tqdm(total=round(sum(t.hours for t in tasks), 3), unit="fh", disable=not enabled,
               desc="flight hours", file=sys.stderr, dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} fh [{elapsed}<{remaining}, "
                          "{rate_fmt}] {postfix}")
    bar.set_postfix_str(f"tasks {n_done}/{n_total}")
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
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster)


def run_campaign(tasks: Iterable[FlightTask], outdir: str | Path, fn: TaskFn,
                 workers: int = 2, scheduler: str | None = None, progress: bool = True,
                 log: Callable[[str], None] | None = None,
                 connect_timeout_s: float = 10.0) -> CampaignRun:
    """Run every task not yet finished in ``outdir``; returns all results (old and new).

    Args:
        tasks: the campaign (duplicates by id are run once).
        outdir: output directory; results go to ``outdir/tasks/<id>.npz``.
        fn: the per-task function (module level, so that Dask can pickle it).
        workers: 0 = in this process, N = local cluster of N processes.
        scheduler: address of an existing Dask scheduler (overrides ``workers``).
        progress: show the tqdm bar on stderr.
        log: where to print warnings (default stderr).
        connect_timeout_s: how long to wait for ``scheduler`` [s].
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    outdir = Path(outdir)
    (outdir / store.TASK_DIR).mkdir(parents=True, exist_ok=True)
    unique: dict[str, FlightTask] = {}
    for task in tasks:
        unique.setdefault(task.task_id, task)
    all_tasks = list(unique.values())
    run = CampaignRun()
    start = time.perf_counter()
    pending = _load_finished(all_tasks, outdir, run, log)
    bar = _progress(pending, len(all_tasks), len(run.skipped), progress)
    done = len(run.skipped)

    def tick(task: FlightTask) -> None:
        nonlocal done
        done += 1
        bar.update(task.hours)
        bar.set_postfix_str(f"tasks {done}/{len(all_tasks)}")

    try:
        if pending and workers <= 0 and not scheduler:
            for task in pending:
                try:
                    result = fn(task)
                except Exception as exc:  # noqa: BLE001 - recorded, campaign goes on
                    _fail(task, exc, traceback.format_exc(), outdir, run)
                else:
                    _finish(task, result, outdir, run)
                tick(task)
        elif pending:
            _run_dask(pending, outdir, fn, workers, scheduler, run, tick, connect_timeout_s)
    finally:
        bar.close()
        run.wall_s = time.perf_counter() - start
    return run


def _run_dask(pending: list[FlightTask], outdir: Path, fn: TaskFn, workers: int,
              scheduler: str | None, run: CampaignRun,
              tick: Callable[[FlightTask], None], timeout_s: float) -> None:
    from distributed import as_completed

    client = connect(workers, scheduler, timeout_s)
    try:
        futures = {}
        for task in pending:
            fut = client.submit(fn, task, key=f"flight-{task.task_id}", pure=False)
            futures[fut] = task
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - recorded, campaign goes on
                _fail(task, exc, "".join(traceback.format_exception(exc)), outdir, run)
            else:
                _finish(task, result, outdir, run)
            fut.release()
            tick(task)
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
