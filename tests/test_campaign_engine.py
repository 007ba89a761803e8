"""Campaign engine: results per task, resume, corrupt files, failures, Dask, bad scheduler."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from airspeed_fdi.campaign import store
from airspeed_fdi.campaign.engine import (
    MAX_BATCH_HOURS,
    MIN_BATCH_HOURS,
    plan_batches,
    run_campaign,
)
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.cli import UserError

CALLS: list[str] = []


def fake_run(task: FlightTask) -> dict:
    """A stand-in for a flight: deterministic in the seed."""
    CALLS.append(task.task_id)
    if task.seed == 13:
        raise RuntimeError("engine exploded")
    rng = np.random.default_rng(task.seed)
    return {"value": rng.normal(), "ff_hours": task.hours}


def _tasks(n: int, start: int = 0) -> list[FlightTask]:
    return [FlightTask(kind="h0", seed=s, duration_s=120.0, backend="synthetic")
            for s in range(start, start + n)]


def test_task_ids_are_stable_and_content_addressed():
    a, b = _tasks(1)[0], _tasks(1)[0]
    assert a.task_id == b.task_id
    assert FlightTask.from_json(a.to_json()) == a
    assert a.task_id != FlightTask(kind="h0", seed=0, duration_s=121.0,
                                   backend="synthetic").task_id


def _batches(outdir):
    return sorted((outdir / store.BATCH_DIR).glob("*.npz"))


def test_results_written_in_batches_and_resume_skips_finished(tmp_path):
    CALLS.clear()
    run = run_campaign(_tasks(4), tmp_path, fake_run, workers=0, progress=False,
                       batch_hours=2 * 120.0 / 3600.0)
    assert len(run.computed) == 4 and not run.skipped and run.batches == 2
    files = _batches(tmp_path)
    assert len(files) == 2
    mtimes = {f.name: f.stat().st_mtime_ns for f in files}
    CALLS.clear()
    run2 = run_campaign(_tasks(6), tmp_path, fake_run, workers=0, progress=False)
    assert len(run2.skipped) == 4 and len(run2.computed) == 2 and len(CALLS) == 2
    assert all(f.stat().st_mtime_ns == mtimes[f.name] for f in files)
    for t in _tasks(4):  # old results come back unchanged
        assert float(run2.results[t.task_id]["value"]) == float(run.results[t.task_id]["value"])
        assert run2.results[t.task_id]["task"] == t.to_json()


def test_batches_shrink_towards_the_end_and_follow_the_workers():
    hourly = [FlightTask(kind="h0", seed=s, duration_s=3600.0) for s in range(200)]
    for workers in (1, 2, 8):
        sizes = [len(b) for b in plan_batches(hourly, workers)]
        assert sum(sizes) == 200 and sizes == sorted(sizes, reverse=True)
        assert sizes[0] == MAX_BATCH_HOURS and sizes[-1] == 1  # at least one flight
        # once fewer than 2 x workers x MAX hours remain, each batch is half a worker's share
        left = 200 - np.cumsum(sizes)
        for size, before in zip(sizes[1:], left[:-1], strict=True):
            assert size == max(1, int(min(MAX_BATCH_HOURS, max(MIN_BATCH_HOURS,
                                                               before / (2 * workers)))))
    assert len(plan_batches(hourly, 8)) > len(plan_batches(hourly, 1))
    short = _tasks(100)  # 120 s flights: MIN_BATCH_HOURS (0.25 fh) per batch at least
    assert MIN_BATCH_HOURS == 0.25
    assert [len(b) for b in plan_batches(short, 2)] == [25, 18, 14, 10, 8, 7, 7, 7, 4]
    assert [len(b) for b in plan_batches(hourly[:1], 8)] == [1]  # at least one flight
    assert [len(b) for b in plan_batches(short, 2, batch_hours=0.1)] == [3] * 33 + [1]
    with pytest.raises(ValueError, match="batch_hours must be a positive"):
        plan_batches(short, 1, 0.0)


def test_pack_unpack_round_trips_every_kind_of_value():
    results = [{"a": np.float64(1.5), "ep": np.array([0.1, 0.3]), "g": np.ones((3, 4)),
                "code": np.array([1, 3], dtype=np.int64), "ok": np.array(True),
                "task": "{\"x\": \"\u00e9\"}"},
               {"a": np.float64(np.nan), "ep": np.zeros(0), "code": np.zeros(0, np.int64),
                "ok": np.array(False), "task": "{}", "only_here": np.arange(2.0)},
               {"ep": np.array([2.0]), "task": np.array("{}")}]  # no scalar "a" here
    back = dict(store.unpack(store.pack(["i0", "i1", "i2"], results)))
    for i, want in enumerate(results):
        got = back[f"i{i}"]
        assert set(got) == set(want)
        for k, v in want.items():
            if isinstance(v, str) or np.asarray(v).dtype.kind == "U":
                assert got[k] == str(v)
            else:
                assert got[k].dtype == np.asarray(v).dtype and got[k].shape == np.shape(v)
                np.testing.assert_array_equal(got[k], v)


def test_corrupt_batch_is_reported_moved_aside_and_its_flights_rerun(tmp_path):
    tasks = _tasks(3)
    run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False, batch_hours=0.01)
    bad = next(f for f in _batches(tmp_path)
               if tasks[1].task_id in {i for i, _ in store.read_batch(f)})
    bad.write_bytes(b"not a zip file")
    messages: list[str] = []
    run = run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False,
                       log=messages.append, batch_hours=0.01)
    assert run.computed == [tasks[1].task_id] and len(run.skipped) == 2
    assert len(run.corrupt) == 1 and str(bad) in run.corrupt[0]
    assert any("unreadable result file" in m for m in messages)
    assert len(list((tmp_path / "corrupt").iterdir())) == 1
    assert [i for i, _ in store.read_batch(bad)] == [tasks[1].task_id]


def test_results_of_the_one_file_per_task_store_are_resumed(tmp_path):
    task = _tasks(1)[0]
    legacy = store.result_path(tmp_path, task.task_id)
    legacy.parent.mkdir(parents=True)
    np.savez(legacy, task=np.array(task.to_json()), value=np.array(0.25))
    run = run_campaign(_tasks(2), tmp_path, fake_run, workers=0, progress=False)
    assert run.skipped == [task.task_id] and len(run.computed) == 1
    assert float(run.results[task.task_id]["value"]) == 0.25


def test_a_failing_task_is_recorded_and_the_rest_kept(tmp_path):
    tasks = _tasks(3, start=12)  # seed 13 raises
    run = run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False)
    assert len(run.computed) == 2
    failed = tasks[1].task_id
    assert run.failed[failed] == "RuntimeError: engine exploded"
    assert "engine exploded" in (tmp_path / "errors" / f"{failed}.txt").read_text()
    again = run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False)
    assert again.failed and len(again.skipped) == 2  # the failed one is tried again


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    path = store.write_batch(tmp_path, store.pack(["x"], [{"task": "{}", "a": np.arange(3)}]))
    assert [p.name for p in (tmp_path / store.BATCH_DIR).iterdir()] == [path.name]


def test_stored_flights_equal_the_direct_run(tmp_path):
    """Real flights (synthetic backend, a scheme, baselines, calibration statistics): what the
    store gives back is what ``run_task`` returned, every array bit for bit."""
    from airspeed_fdi.campaign.runner import run_task
    from airspeed_fdi.campaign.tasks import scheme_pairs
    from airspeed_fdi.config import DiagnoserConfig

    schemes = scheme_pairs({"paper": DiagnoserConfig()})
    tasks = [FlightTask(kind="h0", seed=1, duration_s=300.0, backend="synthetic",
                        schemes=schemes, keep_stats=True),
             FlightTask(kind="step", seed=2, duration_s=300.0, backend="synthetic",
                        magnitude=8.0, onset_s=200.0, schemes=schemes)]
    run = run_campaign(tasks, tmp_path, run_task, workers=0, progress=False)
    stored, _ = store.load_results(tmp_path)
    for t in tasks:
        want = run_task(t)
        got = stored[t.task_id]
        assert set(got) == set(want) | {"task"}
        for k, v in want.items():
            if not k.endswith("wall_s"):
                np.testing.assert_array_equal(got[k], v, err_msg=k)
        assert run.results[t.task_id].keys() == got.keys()


def test_dask_local_cluster_gives_the_same_results(tmp_path):
    tasks = _tasks(3)
    serial = run_campaign(tasks, tmp_path / "a", fake_run, workers=0, progress=False)
    dask = run_campaign(tasks, tmp_path / "b", fake_run, workers=1, progress=False)
    assert sorted(dask.computed) == sorted(serial.computed)
    for t in tasks:
        assert float(dask.results[t.task_id]["value"]) == float(serial.results[t.task_id]["value"])


def test_unreachable_scheduler_is_a_clear_user_error(tmp_path):
    with pytest.raises(UserError, match=r"--scheduler tcp://127\.0\.0\.1:9: cannot reach"):
        run_campaign(_tasks(1), tmp_path, fake_run, scheduler="tcp://127.0.0.1:9",
                     progress=False, connect_timeout_s=1.0)


def busy_run(task: FlightTask) -> dict:
    """A flight that burns a known amount of CPU (a few ms per seed unit)."""
    t0 = time.thread_time()
    x = 0.0
    while time.thread_time() - t0 < 0.002 * (1 + task.seed % 3):
        x += 1.0
    return {"value": x, "ff_hours": task.hours}


def test_batches_account_their_cpu_time_and_waits(tmp_path):
    tasks = _tasks(6)
    run = run_campaign(tasks, tmp_path, busy_run, workers=0, progress=False,
                       batch_hours=2 * 120.0 / 3600.0)
    assert run.batches == 3 and len(run.batch_log) == 3
    assert sorted(run.flight_cpu_s) == sorted(t.task_id for t in tasks)
    for t in tasks:  # each flight's own CPU time, at least what it burned
        assert run.flight_cpu_s[t.task_id] >= 0.002 * (1 + t.seed % 3)
    for i, b in enumerate(run.batch_log):  # in this process the batches run in order
        own = sum(run.flight_cpu_s[t.task_id] for t in tasks[2 * i:2 * i + 2])
        assert b.flights == 2 and b.stop >= b.start
        assert own - 1e-6 <= b.cpu_s <= b.process_cpu_s + 1e-3
        assert b.wait_s >= 0.0 or math.isnan(b.wait_s)
    again = run_campaign(tasks, tmp_path, busy_run, workers=0, progress=False)
    assert not again.batch_log and not again.flight_cpu_s  # nothing flown: nothing timed


def _profiler_enabled() -> bool:
    import dask

    return bool(dask.config.get("distributed.worker.profile.enabled"))


def test_local_workers_run_without_the_statistical_profiler():
    """The local cluster's workers get LOCAL_WORKER_CONFIG (the profiler costs CPU time)."""
    from airspeed_fdi.campaign.engine import connect

    client = connect(1, None)
    try:
        assert set(client.run(_profiler_enabled).values()) == {False}
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    assert _profiler_enabled()  # the calling process's own setting is left as it was
