"""Campaign throughput, parallel efficiency and report build time, against in-run baselines.

    .venv/bin/python benchmarks/bench_campaign.py [--hours 200] [--eff-hours 100]
        [--baseline-hours 50] [--report-hours 1000] [--repeats 3] [--engine-flights 2000]
        [--skip-run]

1. *One flight's split*: plant, each scheme, baselines [s per flight hour] (also the warm-up).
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
3. *Parallel efficiency*: ``--eff-hours`` of the same mix on 1 and on 2 workers.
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


def fly(tasks: list[FlightTask], workers: int, **kw: Any) -> tuple[float, float, Any]:
    out = tempfile.mkdtemp(prefix="bench_campaign_")
    try:
        run = run_campaign(tasks, out, run_task, workers=workers, progress=False, **kw)
    finally:
        shutil.rmtree(out, ignore_errors=True)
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
    p.add_argument("--skip-run", action="store_true", help="only the report benchmark")
    args = p.parse_args()
    if args.engine_flights > 0:
        bench_engine(args.engine_flights)
    if not args.skip_run:
        one = run_task(campaign_tasks(1.0)[1][0])  # warm-up (numba) and the split
        print("one flight [s per flight hour]: " + ", ".join(
            f"{k.replace('.wall_s', '').replace('_wall_s', '')} "
            f"{float(v) / (float(one['end_s']) / 3600.0):.3f}"
            for k, v in one.items() if k.endswith("wall_s")))
        _, tasks = campaign_tasks(args.hours)
        fh = sum(t.hours for t in tasks)
        whole, steady, run = fly(tasks, 2)
        print(f"\n== throughput, 2 workers, {fh:.1f} fh ({len(tasks)} flights, "
              f"{run.batches} batches): {whole:.1f} fh/min with start-up "
              f"({run.wall_s:.1f} s), {steady:.1f} fh/min steady; goal 300; workers busy "
              f"{busy(run, 2):.0%}; {load()}")
        _, base = campaign_tasks(args.baseline_hours)
        bh = sum(t.hours for t in base)
        whole_b, steady_b, run_b = fly(base, 2, batch_hours=1e-9)
        whole_n, steady_n, run_n = fly(base, 2)
        print(f"   in-run baseline on {bh:.1f} fh ({len(base)} flights): one Dask task per "
              f"flight {whole_b:.1f} fh/min ({run_b.wall_s:.1f} s, {run_b.batches} tasks, busy "
              f"{busy(run_b, 2):.0%}) vs batched {whole_n:.1f} fh/min ({run_n.wall_s:.1f} s, "
              f"{run_n.batches} tasks, busy {busy(run_n, 2):.0%}); {load()}")
        _, eff = campaign_tasks(args.eff_hours)
        eh = sum(t.hours for t in eff)
        rates = {w: fly(eff, w) for w in (1, 2)}
        for w, (wh, st, r) in rates.items():
            print(f"   {eh:.1f} fh on {w} worker(s): {wh:.1f} fh/min with start-up "
                  f"({r.wall_s:.1f} s), {st:.1f} steady, workers busy {busy(r, w):.0%}; "
                  f"{load()}")
        for i, label in ((0, "with start-up"), (1, "steady")):
            s = rates[2][i] / rates[1][i]
            print(f"== 1 -> 2 workers on {eh:.0f} fh, {label}: speed-up {s:.2f}, parallel "
                  f"efficiency {s / 2:.0%} (goal 80 %)")
    bench_report(args.report_hours, args.repeats)


if __name__ == "__main__":
    main()
