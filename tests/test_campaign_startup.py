"""Campaign start-up and per-flight glue: forked local workers, the phase stamps, the
scenario and configuration caches, the episode peaks without a loop; none changes a result."""

from __future__ import annotations

import functools
import json
import os
import shutil
import sys
import time

import numpy as np
import pytest
from campaign_gate import gated, kill_holder

from airspeed_fdi.campaign import backend, engine, runner, store
from airspeed_fdi.campaign.engine import run_campaign
from airspeed_fdi.campaign.stats import EPISODE_LEVEL, episode_peaks
from airspeed_fdi.campaign.tasks import FlightTask, scheme_pairs
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.plant.scenario import MODELS_DIR, SCENARIOS_DIR, load_scenario

RUN_TIMEOUT_S = 600.0
LINUX = sys.platform == "linux"


def _synthetic(n: int) -> list[FlightTask]:
    schemes = scheme_pairs({"paper": DiagnoserConfig()})
    return [FlightTask(kind=kind, seed=seed, duration_s=240.0, backend="synthetic",
                       magnitude=None if kind == "h0" else 8.0,
                       onset_s=None if kind == "h0" else 150.0, schemes=schemes)
            for seed, kind in enumerate(["h0", "step"] * (n // 2) + ["h0"] * (n % 2))]


def _assert_same(results: dict, reference: dict) -> None:
    """Every summary equal bit for bit (timings aside)."""
    assert results.keys() == reference.keys()
    for task_id, want in reference.items():
        got = results[task_id]
        assert got.keys() == want.keys(), task_id
        for k, v in want.items():
            if "wall_s" not in k:
                x, y = np.asarray(got[k]), np.asarray(v)
                assert x.dtype == y.dtype and x.shape == y.shape, f"{task_id} {k}"
                assert x.tobytes() == y.tobytes(), f"{task_id} {k}"


# ------------------------------------------------------------------ episode peaks
def _peaks_loop(x, mask=None, flag=None, level=EPISODE_LEVEL):
    """The loop over episodes that episode_peaks replaced (the reference)."""
    x = np.asarray(x, dtype=float)
    above = x > level
    if mask is not None:
        above &= np.asarray(mask, dtype=bool)
    if not above.any():
        return np.zeros(0), np.zeros(0, dtype=bool)
    edges = np.diff(above.astype(np.int8), prepend=0, append=0)
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    peaks = np.array([a + int(np.argmax(x[a:b])) for a, b in zip(starts, stops, strict=True)])
    flags = (np.zeros(peaks.size, dtype=bool) if flag is None
             else np.asarray(flag, dtype=bool)[peaks])
    return x[peaks], flags


def test_episode_peaks_equal_the_loop_over_episodes():
    """Random traces with ties inside episodes (rounded values), NaN samples, masks and
    flags, episodes at both ends: the same maxima and the same (first) peak's flag."""
    rng = np.random.default_rng(2026)
    for _ in range(2000):
        n = int(rng.integers(0, 80))
        x = np.round(rng.normal(0.0, 1.0, n), int(rng.integers(0, 3)))
        if n and rng.random() < 0.3:
            x[rng.integers(0, n, 3)] = np.nan
        mask = rng.random(n) < 0.8 if rng.random() < 0.5 else None
        flag = rng.random(n) < 0.5 if rng.random() < 0.5 else None
        got, want = episode_peaks(x, mask, flag), _peaks_loop(x, mask, flag)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and g.tobytes() == w.tobytes(), (x, mask, flag)
    # a tie: the first sample at the maximum is the peak (its flag counts)
    peaks, flags = episode_peaks(np.array([0.0, 2.0, 1.0, 2.0, 0.0, 3.0]), None,
                                 np.array([0, 0, 0, 1, 0, 1], dtype=bool))
    assert peaks.tolist() == [2.0, 3.0] and flags.tolist() == [False, True]


# ------------------------------------------------------------------ caches
def test_a_scenario_file_is_loaded_once_per_version(tmp_path):
    """The cached scenario equals a fresh load; an edited file (size or time) loads anew."""
    models = tmp_path / "models"
    (models / "scenarios").mkdir(parents=True)
    for f in MODELS_DIR.glob("*.toml"):
        shutil.copy2(f, models / f.name)
    path = models / "scenarios" / "fault_free.toml"
    shutil.copy2(SCENARIOS_DIR / "fault_free.toml", path)
    first = backend._loaded(str(path), backend._file_stamps(path))
    assert backend._loaded(str(path), backend._file_stamps(path)) is first
    assert first.to_dict() == load_scenario(path).to_dict()
    text = path.read_text()
    path.write_text(text.replace('description = "', 'description = "edited: ', 1))
    edited = backend._loaded(str(path), backend._file_stamps(path))
    assert edited is not first and edited.description.startswith("edited: ")
    aircraft = models / "banshee.toml"  # the aircraft beside the scenarios: part of the key
    before = backend._file_stamps(path)
    os.utime(aircraft, ns=(aircraft.stat().st_atime_ns, aircraft.stat().st_mtime_ns + 10**9))
    assert backend._file_stamps(path) != before


def test_plant_scenario_from_the_cache_equals_a_fresh_load():
    task = FlightTask(kind="step", seed=3, duration_s=300.0, magnitude=4.0, onset_s=200.0)
    backend._loaded.cache_clear()
    cold = backend.plant_scenario(task)
    warm = backend.plant_scenario(task)
    fresh = load_scenario(SCENARIOS_DIR / f"{task.scenario}.toml").with_overrides(
        backend._overrides(task))
    assert cold.to_dict() == warm.to_dict() == fresh.to_dict()
    with pytest.raises(ValueError, match="unknown field 'nosuch'"):
        backend.plant_scenario(FlightTask(kind="h0", seed=1, duration_s=300.0,
                                          extra=(("wind.nosuch", 1.0),)))


def test_a_scheme_configuration_is_parsed_once():
    cfg = DiagnoserConfig(gamma1=1234.0)
    text = json.dumps(cfg.to_dict(), sort_keys=True)
    runner.scheme_config.cache_clear()
    assert runner.scheme_config("x", text) == cfg
    assert runner.scheme_config("x", text) is runner.scheme_config("x", text)
    with pytest.raises(ValueError, match=r"gamma1: must be >= 1\.0, got -1\.0"):
        runner.scheme_config("bad", json.dumps({"gamma1": -1.0}))


def test_plant_flights_equal_with_cold_and_warm_caches():
    """Two short plant flights (a fault and a fault-free one, both schemes): the summaries
    after clearing every cache equal those from warm caches, bit for bit."""
    schemes = scheme_pairs({"paper": DiagnoserConfig(),
                            "ours": DiagnoserConfig.from_toml(
                                MODELS_DIR / "diagnoser_banshee.toml")})
    tasks = [FlightTask(kind="step", seed=11, duration_s=240.0, magnitude=8.0,
                        onset_s=150.0, schemes=schemes),
             FlightTask(kind="h0", seed=12, duration_s=240.0, schemes=schemes)]
    backend._loaded.cache_clear()
    runner.scheme_config.cache_clear()
    cold = {t.task_id: runner.run_task(t) for t in tasks}
    warm = {t.task_id: runner.run_task(t) for t in tasks}
    _assert_same(warm, cold)


# ------------------------------------------------------------------ local cluster
@pytest.mark.skipif(not LINUX, reason="the local workers are forked on Linux only")
def test_forked_local_workers_stamp_their_phases_and_equal_the_serial_run(tmp_path):
    tasks = _synthetic(6)
    serial = run_campaign(tasks, tmp_path / "serial", runner.run_task, workers=0,
                          progress=False)
    run = run_campaign(tasks, tmp_path / "dask", runner.run_task, workers=2, progress=False,
                       batch_hours=0.14)
    assert not run.failed and run.batches == 3
    _assert_same(run.results, serial.results)
    stored, _ = store.load_results(tmp_path / "dask")
    _assert_same(stored, serial.results)
    ph = run.phases
    order = ["start", "loaded", "cluster", "submitted", "results", "closed", "end"]
    assert [k for k in order if k in ph] == order
    assert all(ph[a] <= ph[b] for a, b in zip(order, order[1:], strict=False))
    for b in run.batch_log:  # forked by this call's cluster, then flew
        assert ph["start"] - 0.05 <= b.process_start <= b.start <= b.stop <= ph["results"]
        assert b.first_id in {t.task_id for t in tasks}
    assert run.client_cpu_s > 0.0
    assert serial.phases["start"] <= serial.phases["results"] <= serial.phases["end"]
    assert "cluster" not in serial.phases


@pytest.mark.slow
@pytest.mark.skipif(not LINUX, reason="the local workers are forked on Linux only")
def test_a_forked_local_worker_killed_mid_run_loses_nothing(tmp_path):
    """SIGKILL the local (forked) worker that holds flight 3: its batch runs again, on the
    other worker or on the one the nanny starts in its place; nothing is lost."""
    assert engine.LOCAL_START_METHOD == "fork"
    tasks = _synthetic(6)
    serial = run_campaign(tasks, tmp_path / "serial", runner.run_task, workers=0,
                          progress=False)
    gate = tmp_path / "gate"
    gate.mkdir()
    killer, killed, errors = kill_holder(gate, 3, RUN_TIMEOUT_S)
    fn = functools.partial(gated, gate_dir=str(gate), hold=(3,))
    start = time.monotonic()
    run = run_campaign(tasks, tmp_path / "out", fn, workers=2, progress=False,
                       batch_hours=0.05)  # one flight per batch
    killer.join(RUN_TIMEOUT_S)
    assert not errors, errors
    assert killed and killed[0] != os.getpid()
    assert time.monotonic() - start < RUN_TIMEOUT_S
    assert not run.failed, run.failed
    _assert_same(run.results, serial.results)
    stored, _ = store.load_results(tmp_path / "out")
    _assert_same(stored, serial.results)


def _housekeeping() -> tuple:
    import dask
    import distributed  # noqa: F401 - its settings' defaults

    return tuple(dask.config.get(k) for k in sorted(engine.LOCAL_WORKER_CONFIG))


@pytest.mark.skipif(not LINUX, reason="the local workers are forked on Linux only")
def test_local_workers_are_forked_with_the_slowed_housekeeping():
    """The workers run with LOCAL_WORKER_CONFIG and were started by fork; the calling
    process's own settings are left as they were."""
    import dask

    before = _housekeeping()
    client = engine.connect(2, None)
    try:
        want = tuple(engine.LOCAL_WORKER_CONFIG[k] for k in sorted(engine.LOCAL_WORKER_CONFIG))
        assert set(client.run(_housekeeping).values()) == {want}
        methods = client.run(dask.config.get, "distributed.worker.multiprocessing-method")
        assert set(methods.values()) == {"fork"}
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    assert _housekeeping() == before


def test_a_start_method_the_user_chose_for_dask_is_kept(monkeypatch):
    """DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD set (e.g. spawn, where the caller runs
    threads that must not be forked): the local cluster leaves Dask's configuration alone."""
    monkeypatch.setenv(engine.START_METHOD_ENV, "spawn")
    assert engine.local_start_method() is None
    monkeypatch.delenv(engine.START_METHOD_ENV)
    assert engine.local_start_method() == engine.LOCAL_START_METHOD


def test_a_local_cluster_that_cannot_start_is_a_user_error_naming_the_setting(monkeypatch):
    """A start method Dask does not know (set by the user, kept by local_start_method): one
    message naming --workers and the variable, not a traceback from the nanny."""
    import dask

    from airspeed_fdi.cli import UserError

    monkeypatch.setenv(engine.START_METHOD_ENV, "bogus")
    with dask.config.set({"distributed.worker.multiprocessing-method": "bogus"}):
        with pytest.raises(UserError, match=r"--workers 1: the local Dask cluster did not "
                                            r"start with DASK_DISTRIBUTED__WORKER__"
                                            r"MULTIPROCESSING_METHOD='bogus'"):
            engine.connect(1, None)
