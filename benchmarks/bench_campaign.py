"""Campaign throughput, parallel efficiency and report build time, against in-run baselines.

    .venv/bin/python benchmarks/bench_campaign.py [--hours 200] [--eff-hours 100]
        [--baseline-hours 50] [--report-hours 1000] [--repeats 3] [--engine-flights 2000]
        [--eff-repeats 2] [--split-hours 5] [--profiler-hours 10] [--skip-run]
        [--split-baseline GIT_REF [--split-repeats 3]] [--startup-hours 30]

(a part given 0 hours, or 0 flights, is skipped).

1. *One flight's split*: plant, each scheme, baselines [s per flight hour], on the first
   flight of a process (imports, numba caches: what a worker pays once) and on the next
   ones of the mix (the steady cost per flight hour).
   With ``--split-baseline REF`` (a commit of this repository) the split of the next flights
   also runs in fresh processes of this checkout and of REF (``git archive``), alternating,
   ``--split-repeats`` pairs: the CPU seconds per flight hour of each part, side by side.
1b. *Engine cost*: ``--engine-flights`` flights that cost nothing (a real flight's canned
   summary) through the engine on 2 workers, one Dask task per flight vs batched: the
   per-flight cost of scheduling, transfer and storing, i.e. the engine's ceiling.
2. *Throughput*: the evaluation mix of ``models/campaigns/full.toml`` (fault-free hours and
   every fault kind, both schemes ``paper`` and ``ours`` plus both baselines, what
   ``airspeed-fdi evaluate`` flies) scaled to ``--hours`` flight hours, on 2 local workers,
   batched (this engine) - and, as the in-run baseline, the first ``--baseline-hours`` of
   the same flights with one Dask task and one file per flight (the scheduling before
   batches).  Flight hours per minute are given including the cluster's start-up and in the
   steady state (from the first to the last finished batch).
3. *Parallel efficiency*: ``--eff-hours`` of the same mix on 1 and on 2 workers.  On a
   shared machine the wall clock mostly measures the other users' load, so the efficiency is
   also given from CPU-time accounting (:func:`accounting`): each batch records the CPU time
   of its worker process and the time its thread waited for a core (Linux ``schedstat``).
   Efficiency = (CPU per flight hour on 1 worker / CPU per flight hour on 2: the work that
   parallel running adds) x (utilisation on 2 / utilisation on 1: the time workers sat
   without a batch).  That is the speed-up two otherwise idle cores would give.

Every throughput line also gives the CPU seconds per flight hour (flights' threads and the
worker processes), the run-queue wait per flight hour, the steal and the load average.
3b. *Dask's profiler*: ``--profiler-hours`` of the mix on 2 workers, alternating the
   engine's workers (statistical profiler off) with Dask's default (on, the old path):
   the CPU time the worker processes spend beside the flights, per flight hour.
3c. *Start-up*: ``--startup-hours`` of the mix on 2 workers, ``--repeats`` alternating
   pairs of this engine's local cluster (workers forked from this process, the idle
   housekeeping slowed: ``engine.LOCAL_START_METHOD``, ``engine.LOCAL_WORKER_CONFIG``) and
   the one before (spawned workers, Dask's housekeeping, 1-fh last batches): where the
   wall time beyond the steady flying goes (cluster start, each worker's start and first
   batch, the first flight's CPU beyond the steady cost, the tail, storing, the shut-down)
   from the phase stamps (``CampaignRun.phases``) and the batch log, the CPU of the
   calling process, and a fresh process's imports and numba cache loads; the two
   variants' summaries compared bit for bit.  The throughput run (2.) also prints its
   breakdown.  Both run before any flight is flown in this process: forked workers would
   inherit its imports and caches.
4. *Report*: a synthetic store of ``--report-hours`` flight hours (the evaluation mix; each
   flight's summary drawn like a real one of its kind: the same names, shapes and sizes) is
   written in batches; then load + ``analyse_evaluation`` + ``evaluation_report`` (figures
   included) is timed ``--repeats`` times, beside the same analysis from one file per
   flight (the store before batches).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.campaign import evaluate, report, store
from airspeed_fdi.campaign.engine import run_campaign
from airspeed_fdi.campaign.runner import run_task
from airspeed_fdi.campaign.spec import load_spec, spec_dict
from airspeed_fdi.campaign.tasks import FAULT_CLASS, FlightTask, scheme_pairs
from airspeed_fdi.config import DiagnoserConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _revision import export_revision  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FULL = ROOT / "models" / "campaigns" / "full.toml"
OURS = ROOT / "models" / "diagnoser_banshee.toml"


def schemes() -> dict[str, Any]:
    return {"paper": DiagnoserConfig(), "ours": DiagnoserConfig.from_toml(OURS)}


def campaign_tasks(hours: float, spec: Any = None) -> tuple[Any, list[FlightTask]]:
    """The full evaluation's mix scaled to at least ``hours`` flight hours (deterministic)."""
    spec = spec or load_spec("evaluate", FULL, {})
    tasks = evaluate.evaluation_tasks(spec, schemes())
    total = sum(t.hours for t in tasks)
    if hours > total:  # more fault-free flights per level
        h0 = sum(t.hours for t in tasks if t.kind == "h0")
        per_level = spec.h0_flights_per_level * (hours - total + h0) / h0
        spec = dataclasses.replace(spec, h0_flights_per_level=math.ceil(per_level))
        return spec, evaluate.evaluation_tasks(spec, schemes())
    stride = total / hours  # a strided subset keeps the mix of kinds
    picked, k = [], 0.0
    while sum(t.hours for t in picked) < hours and int(k) < len(tasks):
        picked.append(tasks[int(k)])
        k += stride
    return spec, picked


def rate(run: Any, hours: float) -> tuple[float, float]:
    """(fh/min including start-up, fh/min from the first to the last finished batch)."""
    whole = hours / (run.wall_s / 60.0)
    (t0, h0), (t1, h1) = run.timeline[0], run.timeline[-1]
    steady = (h1 - h0) / ((t1 - t0) / 60.0) if t1 > t0 else math.nan
    return whole, steady


def busy(run: Any, workers: int) -> float:
    """Fraction of the workers' wall time spent flying (sum of the flights' own wall times
    / (workers x the campaign's wall time)): 1 = the engine never let a worker idle."""
    return sum(float(r["wall_s"]) for r in run.results.values()) / (workers * run.wall_s)


def load() -> str:
    return "load average {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def accounting(run: Any, workers: int) -> dict[str, float]:
    """CPU-time accounting of a campaign run from its batch log [s per flight hour, fractions].

    ``cpu``: CPU of the flights' threads; ``process_cpu``: CPU of the worker processes while
    they flew (Dask's own threads included); ``wait``: time the flying threads were ready but
    waited for a core (other load); ``utilisation``: the share of the workers' time (from the
    first batch's start to the last batch's end, per worker slot) spent with a batch, less
    the waits, over that time less the waits: 1 = no worker ever sat idle for want of work.
    """
    log = run.batch_log
    fh = run.hours_computed
    t0 = min(b.start for b in log)
    t1 = max(b.stop for b in log)
    wait = sum(b.wait_s for b in log)
    busy = sum(b.wall_s for b in log)
    span = workers * (t1 - t0)
    return {"cpu": sum(run.flight_cpu_s.values()) / fh,
            "process_cpu": sum(b.process_cpu_s for b in log) / fh,
            "wait": wait / fh, "utilisation": (busy - wait) / (span - wait),
            "workers_seen": float(len({b.worker for b in log}))}


def cpu_line(acc: dict[str, float]) -> str:
    return (f"CPU {acc['cpu']:.3f} s/fh in the flights, {acc['process_cpu']:.3f} in the "
            f"worker processes, run-queue wait {acc['wait']:.3f} s/fh, utilisation "
            f"{acc['utilisation']:.0%}")


def _stat() -> list[int]:
    with open("/proc/stat") as fh:
        return [int(x) for x in fh.readline().split()[1:]]


def steal_share(before: list[int], after: list[int]) -> str:
    """The machine's CPU time split over a run (user+nice, system, idle, steal)."""
    d = [b - a for a, b in zip(before, after, strict=True)]
    total = max(1, sum(d[:8]))
    return (f"machine: user {(d[0] + d[1]) / total:.0%}, system {d[2] / total:.0%}, idle "
            f"{d[3] / total:.0%}, steal {d[7] / total:.0%}")


def fly(tasks: list[FlightTask], workers: int, **kw: Any) -> tuple[float, float, Any]:
    out = tempfile.mkdtemp(prefix="bench_campaign_")
    before = _stat()
    try:
        run = run_campaign(tasks, out, run_task, workers=workers, progress=False, **kw)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    run.machine = steal_share(before, _stat())
    if run.failed:
        raise SystemExit(f"{len(run.failed)} flights failed: {next(iter(run.failed.values()))}")
    whole, steady = rate(run, sum(t.hours for t in tasks))
    return whole, steady, run


# ------------------------------------------------------------------ synthetic store
def templates() -> dict[str, dict[str, Any]]:
    """One real summary per task kind (short plant flights), the model of the fake ones."""
    sch = scheme_pairs(schemes())
    out = {}
    sizes = {"step": (8.0, None), "ramp": (8.0, 0.5), **evaluate.OTHER_FAULT_SIZE}
    for kind in FAULT_CLASS:
        magnitude, slope = sizes.get(kind, (None, None))
        task = FlightTask(kind=kind, seed=77, duration_s=300.0, schemes=sch,
                          onset_s=None if kind == "h0" else 150.0, magnitude=magnitude,
                          rate=slope)
        out[kind] = run_task(task)
    return out


def fake_result(task: FlightTask, template: dict[str, Any],
                rng: np.random.Generator) -> dict[str, Any]:
    """A summary shaped like ``template`` for ``task``: sizes scale with the flight length."""
    scale = task.duration_s / 300.0
    r: dict[str, Any] = {}
    for k, v in template.items():
        v = np.asarray(v)
        if ".ep_" in k:
            n = rng.poisson(max(1.0, v.size) * scale)
            r[k] = np.sort(rng.lognormal(-1.0, 1.5, n))
        elif k.endswith(".alarm_t") or k.endswith(".restore_t"):
            n = rng.poisson(max(0.5, v.size) * scale)
            r[k] = np.sort(rng.uniform(0.0, task.duration_s, n))
            if k.endswith(".alarm_t"):
                r[k.replace("alarm_t", "alarm_code")] = rng.choice(
                    np.array([1, 2, 3, 9]), n)
        elif k.endswith(".alarm_code"):
            continue
        elif k.endswith(".cross"):
            r[k] = np.where(rng.random(3) < 0.5, rng.uniform(150.0, task.duration_s, 3),
                            np.nan)
        elif v.ndim == 0 and v.dtype.kind == "f":
            r[k] = np.float64(v) * rng.uniform(0.5, 1.5) if math.isfinite(v) else v
        else:
            r[k] = v
    r["ff_hours"] = np.float64((task.duration_s - task.settle_s) / 3600.0
                               if task.kind == "h0" else (task.onset_s - task.settle_s) / 3600)
    r["onset_s"] = np.float64(math.nan if task.onset_s is None else task.onset_s)
    r["task"] = task.to_json()
    return r


def build_store(outdir: Path, tasks: list[FlightTask], tmpl: dict[str, dict[str, Any]],
                per_batch: int, legacy: Path) -> None:
    rng = np.random.default_rng(2026)
    rows = [(t.task_id, fake_result(t, tmpl[t.kind], rng)) for t in tasks]
    for i in range(0, len(rows), per_batch):
        chunk = rows[i:i + per_batch]
        store.write_batch(outdir, store.pack([a for a, _ in chunk], [b for _, b in chunk]))
    for task_id, r in rows:  # the same flights, one file each (the store before batches)
        path = store.result_path(legacy, task_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **{k: np.asarray(v) for k, v in r.items()})


def build_report(outdir: Path, spec: Any, legacy: bool) -> tuple[float, float, float]:
    """(load, analyse, report) wall times [s] of one report build from ``outdir``."""
    t0 = time.perf_counter()
    if legacy:
        results = {p.stem: store.read_result(p)
                   for p in sorted((outdir / store.TASK_DIR).glob("*.npz"))}
    else:
        results, _ = store.load_results(outdir)
    t1 = time.perf_counter()
    ev = evaluate.analyse_evaluation(list(results.values()), schemes(), spec)
    t2 = time.perf_counter()
    report.evaluation_report(ev, outdir / "report", spec_dict(spec))
    return t1 - t0, t2 - t1, time.perf_counter() - t2


def span(values: list[float], fmt: str = ".2f") -> str:
    if len(values) == 1:
        return format(values[0], fmt)
    return (f"{format(statistics.median(values), fmt)} (range {format(min(values), fmt)}-"
            f"{format(max(values), fmt)}, n={len(values)})")


def bench_report(hours: float, repeats: int) -> None:
    spec, tasks = campaign_tasks(hours)
    fh = sum(t.hours for t in tasks)
    print(f"\n== report of {fh:.0f} flight hours ({len(tasks)} flights, synthetic store)")
    tmpl = templates()
    with tempfile.TemporaryDirectory() as d:
        new, old = Path(d) / "batches", Path(d) / "legacy"
        t = time.perf_counter()
        build_store(new, tasks, tmpl, per_batch=50, legacy=old)
        print(f"store written in {time.perf_counter() - t:.1f} s: batches "
              f"{sum(p.stat().st_size for p in (new / store.BATCH_DIR).iterdir()) / 1e6:.1f}"
              f" MB in {len(list((new / store.BATCH_DIR).iterdir()))} files; one file per "
              f"flight {sum(p.stat().st_size for p in (old / store.TASK_DIR).iterdir()) / 1e6:.1f}"
              f" MB in {len(tasks)} files")
        for name, path, legacy in (("batched store", new, False),
                                   ("one file per flight", old, True)):
            times = [build_report(path, spec, legacy) for _ in range(repeats)]
            load, ana, rep = (list(x) for x in zip(*times, strict=True))
            total = [a + b + c for a, b, c in times]
            print(f"{name:>20}: total {span(total)} s = load {span(load)} + analysis "
                  f"{span(ana)} + report/figures {span(rep)}")


def split(hours: float) -> None:
    """Where a flight's time goes, in this process: the first flight (imports, numba caches
    loaded: what every worker pays once) and the next ``hours`` of the mix [s per fh]."""
    _, tasks = campaign_tasks(hours)

    def parts(r: dict[str, Any]) -> dict[str, float]:
        return {k.replace(".wall_s", "").replace("_wall_s", ""): float(v)
                for k, v in r.items() if k.endswith("wall_s")}

    c0 = time.process_time()
    first = run_task(tasks[0])
    first_cpu = time.process_time() - c0
    print(f"first flight of a process ({tasks[0].hours:.2f} fh): " + ", ".join(
        f"{k} {v:.2f} s" for k, v in parts(first).items()) + f"; CPU {first_cpu:.2f} s")
    total: dict[str, float] = {}
    c0 = time.process_time()
    for task in tasks[1:]:
        for k, v in parts(run_task(task)).items():
            total[k] = total.get(k, 0.0) + v
    cpu = time.process_time() - c0
    fh = sum(t.hours for t in tasks[1:])
    print(f"next {fh:.1f} fh of the mix ({len(tasks) - 1} flights) [s per flight hour]: "
          + ", ".join(f"{k} {v / fh:.3f}" for k, v in total.items())
          + f"; CPU {cpu / fh:.3f}; {load()}")


def split_pairs(ref: str, hours: float, repeats: int) -> None:
    """The split (:func:`split`) of this checkout and of ``ref`` in alternating fresh
    processes; prints each part's CPU seconds per flight hour for both, and the ratio."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        src = export_revision(ref, Path(tmp) / "baseline_src", "--split-baseline")
        sides = {"current": root, "baseline": src}
        parts: dict[str, list[dict[str, float]]] = {k: [] for k in sides}
        for r in range(repeats):
            for side in (list(sides) if r % 2 == 0 else list(sides)[::-1]):
                cmd = [sys.executable, str(sides[side] / "benchmarks" / "bench_campaign.py"),
                       "--hours", "0", "--eff-hours", "0", "--baseline-hours", "0",
                       "--report-hours", "0", "--engine-flights", "0", "--profiler-hours",
                       "0", "--split-hours", str(hours)]
                env = dict(os.environ, PYTHONPATH=str(sides[side]))
                out = subprocess.run(cmd, capture_output=True, text=True, env=env,
                                     check=True).stdout
                line = next(ln for ln in out.splitlines() if ln.startswith("next "))
                body = line.split("]: ", 1)[1]
                values = {}
                for item in body.replace(";", ",").split(","):
                    key, _, value = item.strip().partition(" ")
                    try:
                        values[key] = float(value.split()[0])
                    except (ValueError, IndexError):
                        continue
                parts[side].append(values)
    print(f"split, this checkout vs {ref}, {repeats} alternating pairs of fresh processes "
          f"[s per flight hour]:")
    for key in parts["current"][0]:
        if not all(key in p for side in parts.values() for p in side):
            continue
        cur = [p[key] for p in parts["current"]]
        base = [p[key] for p in parts["baseline"]]
        ratio = [b / c for b, c in zip(base, cur, strict=True) if c > 0]
        print(f"  {key:>10}: {span(cur)} vs {span(base)}"
              + (f"; speed-up {min(ratio):.2f}-{max(ratio):.2f}x" if ratio else ""))


_SUMMARY: dict[str, Any] = {}


def canned_flight(task: FlightTask) -> dict[str, Any]:
    """A flight that costs nothing: a real flight's summary (the engine's cost alone)."""
    return dict(_SUMMARY)


def bench_engine(flights: int) -> None:
    """The engine's own cost per flight: canned summaries, one task per flight vs batched."""
    global _SUMMARY
    sch = scheme_pairs(schemes())
    _SUMMARY = run_task(FlightTask(kind="h0", seed=5, duration_s=900.0, schemes=sch,
                                   backend="synthetic"))
    tasks = [FlightTask(kind="h0", seed=s, duration_s=900.0, schemes=sch) for s in
             range(flights)]
    print(f"\n== engine cost per flight ({flights} canned 15-min flights, 2 workers, "
          "start-up included)")
    for label, kw in (("one Dask task and file per flight", {"batch_hours": 1e-9}),
                      ("batched", {})):
        out = tempfile.mkdtemp(prefix="bench_engine_")
        try:
            run = run_campaign(tasks, out, canned_flight, workers=2, progress=False, **kw)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        print(f"{label:>34}: {run.wall_s:.1f} s = {1e3 * run.wall_s / flights:.1f} ms per "
              f"flight ({run.batches} tasks); ceiling "
              f"{sum(t.hours for t in tasks) / (run.wall_s / 60):.0f} fh/min; {load()}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=200.0, help="throughput run [fh]")
    p.add_argument("--eff-hours", type=float, default=100.0, help="efficiency runs [fh]")
    p.add_argument("--baseline-hours", type=float, default=50.0,
                   help="one-task-per-flight baseline run [fh]")
    p.add_argument("--report-hours", type=float, default=1000.0)
    p.add_argument("--repeats", type=int, default=3, help="repeats of the report build")
    p.add_argument("--engine-flights", type=int, default=2000,
                   help="canned flights of the engine-cost benchmark")
    p.add_argument("--eff-repeats", type=int, default=2,
                   help="repeats of the 1- and 2-worker efficiency runs (alternating order)")
    p.add_argument("--split-hours", type=float, default=5.0,
                   help="flight hours of the mix flown in-process for the split")
    p.add_argument("--split-baseline", metavar="GIT_REF",
                   help="also the split of this revision, in alternating fresh processes")
    p.add_argument("--split-repeats", type=int, default=3)
    p.add_argument("--profiler-hours", type=float, default=10.0,
                   help="flight hours of each profiler on/off run (0: skip)")
    p.add_argument("--startup-hours", type=float, default=0.0,
                   help="flight hours of each start-up breakdown run (0: skip)")
    p.add_argument("--skip-run", action="store_true", help="only the report benchmark")
    args = p.parse_args()
    run_sections = not args.skip_run
    # first: the local workers are forked from this process (engine.LOCAL_START_METHOD),
    # so a flight flown here before (the split, the engine's canned summary) would hand
    # them its imports and numba caches: the start-up would not be a campaign's
    if run_sections and args.hours > 0:
        _, tasks = campaign_tasks(args.hours)
        fh = sum(t.hours for t in tasks)
        whole, steady, run = fly(tasks, 2)
        acc = accounting(run, 2)
        print(f"\n== throughput, 2 workers, {fh:.1f} fh ({len(tasks)} flights, "
              f"{run.batches} batches): {whole:.1f} fh/min with start-up "
              f"({run.wall_s:.1f} s), {steady:.1f} fh/min steady; goal 300; workers busy "
              f"{busy(run, 2):.0%}; {load()}\n   {cpu_line(acc)}; {run.machine}\n"
              f"   two idle cores at this CPU cost and utilisation: "
              f"{120.0 * acc['utilisation'] / acc['process_cpu']:.0f} fh/min; "
              f"CPU of the calling process {run.client_cpu_s / run.hours_computed:.3f} s/fh")
        print("   start-up breakdown [s]: " + "; ".join(
            f"{k} {v:.3f}" for k, v in startup_breakdown(run, tasks)
            if not k.startswith("worker ") or "first flight" in k))
    if run_sections and args.startup_hours > 0:  # before any flight here, too
        bench_startup(args.startup_hours, args.repeats)
    if args.engine_flights > 0:
        bench_engine(args.engine_flights)
    if run_sections and args.split_hours > 0:
        split(args.split_hours)
        if args.split_baseline:
            split_pairs(args.split_baseline, args.split_hours, args.split_repeats)
    if run_sections and args.baseline_hours > 0:
        _, base = campaign_tasks(args.baseline_hours)
        bh = sum(t.hours for t in base)
        whole_b, steady_b, run_b = fly(base, 2, batch_hours=1e-9)
        whole_n, steady_n, run_n = fly(base, 2)
        print(f"   in-run baseline on {bh:.1f} fh ({len(base)} flights): one Dask task per "
              f"flight {whole_b:.1f} fh/min ({run_b.wall_s:.1f} s, {run_b.batches} tasks, busy "
              f"{busy(run_b, 2):.0%}) vs batched {whole_n:.1f} fh/min ({run_n.wall_s:.1f} s, "
              f"{run_n.batches} tasks, busy {busy(run_n, 2):.0%}); {load()}")
    if run_sections and args.eff_hours > 0 and args.eff_repeats > 0:
        _, eff = campaign_tasks(args.eff_hours)
        eh = sum(t.hours for t in eff)
        effs: dict[str, list[float]] = {"wall": [], "steady": [], "cpu": []}
        for rep in range(args.eff_repeats):
            order = (1, 2) if rep % 2 == 0 else (2, 1)
            rates = {w: fly(eff, w) for w in order}
            accs = {w: accounting(rates[w][2], w) for w in order}
            for w in (1, 2):
                wh, st, r = rates[w]
                print(f"   {eh:.1f} fh on {w} worker(s): {wh:.1f} fh/min with start-up "
                      f"({r.wall_s:.1f} s), {st:.1f} steady, workers busy {busy(r, w):.0%}; "
                      f"{load()}\n      {cpu_line(accs[w])}; {r.machine}")
            effs["wall"].append(rates[2][0] / rates[1][0] / 2)
            effs["steady"].append(rates[2][1] / rates[1][1] / 2)
            effs["cpu"].append(accs[1]["process_cpu"] / accs[2]["process_cpu"]
                               * accs[2]["utilisation"] / accs[1]["utilisation"])
            print(f"   repeat {rep + 1}: efficiency by wall clock {effs['wall'][-1]:.0%} "
                  f"(steady {effs['steady'][-1]:.0%}), by CPU accounting "
                  f"{effs['cpu'][-1]:.0%}")
        print(f"== 1 -> 2 workers on {eh:.0f} fh, {args.eff_repeats} repeat(s): parallel "
              f"efficiency by CPU accounting {span([100 * e for e in effs['cpu']], '.0f')} %, "
              f"by wall clock {span([100 * e for e in effs['wall']], '.0f')} % with start-up, "
              f"{span([100 * e for e in effs['steady']], '.0f')} % steady (goal 80 %)")
    if run_sections and args.profiler_hours > 0:
        bench_profiler(args.profiler_hours, args.repeats)
    if args.report_hours > 0:
        bench_report(args.report_hours, args.repeats)


IMPORT_PROBE = """
import sys, time
t = [time.perf_counter()]
def mark(label):
    now = time.perf_counter(); print(f"{label}={now - t[0]:.4f}"); t[0] = now
import distributed; mark("import distributed")
from airspeed_fdi.campaign import engine, runner; mark("import campaign engine, runner")
import airspeed_fdi.plant, airspeed_fdi.plant.flight; mark("import plant (scipy, control)")
import airspeed_fdi.diagnoser; mark("import diagnoser")
from airspeed_fdi.campaign.backend import make_flight
from airspeed_fdi.campaign.baselines import run_baselines
sys.path.insert(0, sys.argv[1])
from bench_campaign import campaign_tasks
task = campaign_tasks(1.0)[1][0]
mark("task list")
for rep in ("first", "second"):
    flight = make_flight(task); mark(f"{rep} plant flight")
    runner.diagnose(task, flight); mark(f"{rep} diagnosers")
    run_baselines(flight.telemetry, 0.1); mark(f"{rep} baselines")
"""


def import_split() -> dict[str, float]:
    """What a fresh worker process pays before its first flight flies at the steady cost:
    imports and the numba cache loads of each kernel group (first call - second call) [s]."""
    out = subprocess.run([sys.executable, "-c", IMPORT_PROBE, str(ROOT / "benchmarks")],
                         capture_output=True, text=True, check=True,
                         env=dict(os.environ, PYTHONPATH=str(ROOT))).stdout
    d = {k: float(v) for k, v in (ln.split("=") for ln in out.splitlines() if "=" in ln)}
    split = {k: d[k] for k in d if k.startswith("import")}
    for part in ("plant flight", "diagnosers", "baselines"):
        split[f"numba caches + first call: {part}"] = d[f"first {part}"] - d[f"second {part}"]
    return split


def startup_breakdown(run: Any, tasks: list[FlightTask]) -> list[tuple[str, float]]:
    """Where a campaign's wall time beyond its steady flying went (from the driver's phase
    stamps ``run.phases`` and the workers' batch log) [s]."""
    ph, log = run.phases, run.batch_log
    hours = {t.task_id: t.hours for t in tasks}
    workers = sorted({b.worker for b in log})
    first = {w: min((b for b in log if b.worker == w), key=lambda b: b.start) for w in workers}
    last = {w: max((b for b in log if b.worker == w), key=lambda b: b.stop) for w in workers}
    firsts = {first[w].first_id for w in workers}
    rest = [k for k in run.flight_cpu_s if k not in firsts]
    per_fh = sum(run.flight_cpu_s[k] for k in rest) / sum(hours[k] for k in rest)
    excess = [run.flight_cpu_s[first[w].first_id] - per_fh * hours[first[w].first_id]
              for w in workers]
    rows = [("driver: read the store, plan", ph["loaded"] - ph["start"]),
            ("driver: cluster and client up", ph["cluster"] - ph["loaded"]),
            ("driver: submit the batches", ph["submitted"] - ph["cluster"])]
    for i, w in enumerate(workers):
        rows.append((f"worker {i + 1}: process started (after the call's start)",
                     first[w].process_start - ph["start"]))
        rows.append((f"worker {i + 1}: its first batch started", first[w].start - ph["start"]))
        rows.append((f"worker {i + 1}: first flight's CPU beyond the steady cost",
                     excess[i]))
    stops = sorted(b.stop for b in last.values())
    rows.append(("tail: one worker idle while the other finishes", stops[-1] - stops[0]))
    rows.append(("driver: last batch done -> stored", ph["results"] - stops[-1]))
    rows.append(("driver: close the cluster", ph["closed"] - ph["results"]))
    rows.append(("driver: after close", ph["end"] - ph["closed"]))
    (t0, h0), (t1, h1) = run.timeline[0], run.timeline[-1]
    steady = (h1 - h0) / (t1 - t0)
    rows.append(("driver: CPU of the calling process (scheduler, nannies, store)",
                 run.client_cpu_s))
    rows.append(("workers: process CPU beyond the flights' threads",
                 sum(b.process_cpu_s for b in log) - sum(run.flight_cpu_s.values())))
    rows.append(("total wall", run.wall_s))
    rows.append(("wall beyond the steady rate (start-up)",
                 run.wall_s - run.hours_computed / steady))
    return rows


def same_results(a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]]) -> str:
    """``"bit for bit"`` if two runs' summaries are equal (timings aside), else the first
    difference."""
    if a.keys() != b.keys():
        return f"different flights ({len(a.keys() ^ b.keys())} not in both)"
    for task_id, ra in a.items():
        rb = b[task_id]
        if ra.keys() != rb.keys():
            return f"{task_id}: different names"
        for k, v in ra.items():
            if "wall_s" in k:
                continue
            x, y = np.asarray(v), np.asarray(rb[k])
            if x.shape != y.shape or x.tobytes() != y.tobytes():
                return f"{task_id} {k} differs"
    return "bit for bit"


def bench_startup(hours: float, repeats: int) -> None:
    """The start-up breakdown of ``hours`` on 2 workers, ``repeats`` alternating pairs: this
    engine (workers forked, housekeeping slowed: ``engine.LOCAL_*``; last batches down to
    ``engine.MIN_BATCH_HOURS``) and the one before (spawned workers, Dask's housekeeping,
    batches of 1 fh at least; the profiler off in both)."""
    from airspeed_fdi.campaign import engine

    _, tasks = campaign_tasks(hours)
    fh = sum(t.hours for t in tasks)
    print(f"\n== start-up breakdown, {fh:.1f} fh ({len(tasks)} flights) on 2 workers [s]")
    for k, v in import_split().items():
        print(f"   fresh process: {k:>48}: {v:.3f}")
    mine = (engine.LOCAL_START_METHOD, engine.LOCAL_WORKER_CONFIG, engine.MIN_BATCH_HOURS)
    variants = {"this engine": mine,
                "before": (None, {"distributed.worker.profile.enabled": False}, 1.0)}
    rows: dict[str, list[list[tuple[str, float]]]] = {m: [] for m in variants}
    rates: dict[str, list[tuple[float, float]]] = {m: [] for m in variants}
    results: dict[str, dict[str, Any]] = {}
    try:
        for rep in range(repeats):
            for label in (list(variants) if rep % 2 == 0 else list(variants)[::-1]):
                (engine.LOCAL_START_METHOD, engine.LOCAL_WORKER_CONFIG,
                 engine.MIN_BATCH_HOURS) = variants[label]
                whole, steady, run = fly(tasks, 2)
                acc = accounting(run, 2)
                rates[label].append((whole, steady))
                rows[label].append(startup_breakdown(run, tasks)
                                   + [("CPU s/fh in the flights", acc["cpu"]),
                                      ("CPU s/fh in the worker processes",
                                       acc["process_cpu"]),
                                      ("CPU s/fh of the calling process",
                                       run.client_cpu_s / run.hours_computed)])
                results.setdefault(label, run.results)
                print(f"   {label:>11} run {rep + 1}: {whole:.1f} fh/min with start-up, "
                      f"{steady:.1f} steady, {run.batches} batches; {load()}")
    finally:
        engine.LOCAL_START_METHOD, engine.LOCAL_WORKER_CONFIG, engine.MIN_BATCH_HOURS = mine
    names = [k for k, _ in rows["this engine"][0]]
    print(f"   {'':>64}  {'this engine':>26}  {'before':>26}")
    for i, name in enumerate(names):
        cells = []
        for label in variants:
            vals = [r[i][1] for r in rows[label] if i < len(r) and r[i][0] == name]
            cells.append(span(vals, ".3f") if vals else "-")
        print(f"   {name:>64}: {cells[0]:>26}  {cells[1]:>26}")
    for label in variants:
        print(f"   {label}: fh/min with start-up {span([w for w, _ in rates[label]], '.1f')}, "
              f"steady {span([s for _, s in rates[label]], '.1f')}")
    print(f"   results, this engine vs before: "
          f"{same_results(results['this engine'], results['before'])}")


def bench_profiler(hours: float, repeats: int) -> None:
    """Worker-process CPU beside the flights, profiler off (engine) vs on (Dask default)."""
    from airspeed_fdi.campaign import engine

    _, tasks = campaign_tasks(hours)
    fh = sum(t.hours for t in tasks)
    print(f"\n== Dask's statistical profiler, {fh:.1f} fh on 2 workers, {repeats} alternating "
          "pairs [s per fh]")
    mine = dict(engine.LOCAL_WORKER_CONFIG)
    extra: dict[str, list[float]] = {"off": [], "on": []}
    try:
        for rep in range(repeats):
            for label in (("off", "on") if rep % 2 == 0 else ("on", "off")):
                engine.LOCAL_WORKER_CONFIG = mine if label == "off" else {}
                acc = accounting(fly(tasks, 2)[2], 2)
                extra[label].append(acc["process_cpu"] - acc["cpu"])
                print(f"   profiler {label:>3}: {cpu_line(acc)}; {load()}")
    finally:
        engine.LOCAL_WORKER_CONFIG = mine
    print(f"   worker processes beyond the flights: profiler off {span(extra['off'], '.3f')}"
          f" s/fh, on (Dask default) {span(extra['on'], '.3f')} s/fh")


if __name__ == "__main__":
    main()
