"""Campaign engine: results per task, resume, corrupt files, failures, Dask, bad scheduler."""

from __future__ import annotations

import numpy as np
import pytest

from airspeed_fdi.campaign import store
from airspeed_fdi.campaign.engine import run_campaign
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


def test_results_written_and_resume_skips_finished(tmp_path):
    CALLS.clear()
    run = run_campaign(_tasks(4), tmp_path, fake_run, workers=0, progress=False)
    assert len(run.computed) == 4 and not run.skipped
    files = sorted((tmp_path / "tasks").glob("*.npz"))
    assert len(files) == 4
    mtimes = {f.name: f.stat().st_mtime_ns for f in files}
    CALLS.clear()
    run2 = run_campaign(_tasks(6), tmp_path, fake_run, workers=0, progress=False)
    assert len(run2.skipped) == 4 and len(run2.computed) == 2 and len(CALLS) == 2
    assert all(f.stat().st_mtime_ns == mtimes[f.name] for f in files)
    for t in _tasks(4):  # old results come back unchanged
        assert float(run2.results[t.task_id]["value"]) == float(run.results[t.task_id]["value"])


def test_corrupt_result_is_reported_moved_aside_and_rerun(tmp_path):
    tasks = _tasks(3)
    run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False)
    bad = store.result_path(tmp_path, tasks[1].task_id)
    bad.write_bytes(b"not a zip file")
    messages: list[str] = []
    run = run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False,
                       log=messages.append)
    assert run.computed == [tasks[1].task_id] and len(run.skipped) == 2
    assert len(run.corrupt) == 1 and str(bad) in run.corrupt[0]
    assert any("unreadable result file" in m for m in messages)
    assert len(list((tmp_path / "corrupt").iterdir())) == 1
    assert store.read_result(bad)["task"] == tasks[1].to_json()


def test_a_failing_task_is_recorded_and_the_rest_kept(tmp_path):
    tasks = _tasks(3, start=12)  # seed 13 raises
    run = run_campaign(tasks, tmp_path, fake_run, workers=0, progress=False)
    assert len(run.computed) == 2
    failed = tasks[1].task_id
    assert run.failed[failed] == "RuntimeError: engine exploded"
    assert "engine exploded" in (tmp_path / "errors" / f"{failed}.txt").read_text()


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    store.write_result(tmp_path, "x", {"task": "{}", "a": np.arange(3)})
    assert [p.name for p in (tmp_path / "tasks").iterdir()] == ["x.npz"]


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
