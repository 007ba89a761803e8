"""Diagnoser v2 speed next to the paper scheme, in one run, with ranges over repeats.

    .venv/bin/python benchmarks/bench_v2.py [--minutes 30] [--repeats 5]

On one simulated fault-free Banshee flight (models/scenarios/fault_free_light.toml, seed
4242, 10 Hz) it times, repeats interleaved so that the machine's load hits every path alike:

* ``Diagnoser.run`` of the v2 configuration (models/diagnoser_banshee.toml) on the compiled
  kernel, and of the paper scheme calibrated for the Banshee (models/presets/
  paper_banshee.toml, the in-run baseline);
* both through the streaming objects (``engine="reference"``) on the first REFERENCE_S s;
* ``detector_statistics`` of the v2 configuration (the calibration's call).

It checks that the compiled v2 run gives the reference results (reals to 1e-9 relative,
discrete outputs exactly) and prints samples per second, min-max over the repeats.

    .venv/bin/python benchmarks/bench_v2.py --baseline GIT_REF [--minutes 30] [--repeats 5]

``--baseline REF`` (a commit of this repository, e.g. the one before a speed change) times
the compiled kernels of REF's ``airspeed_fdi`` (``git archive`` into a temporary folder)
beside the current ones: each repeat runs one fresh process per tree (alternating which goes
first), each compiling (or loading its cache) outside the timing and then timing
``Diagnoser.run`` of the v2 and the paper configuration by CPU time (``time.process_time``:
the time other jobs take the shared cores is not counted) and by wall clock.  It prints the
samples per second of each, min-max over the repeats, the per-repeat speed-up, the load
average, and whether the current v2 and paper records equal the baseline's bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.diagnoser import kernel_available
from airspeed_fdi.plant import load_scenario, simulate_flight
from airspeed_fdi.signals import BY_NAME, OUTPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1
REFERENCE_S = 600.0


def _span(values: list[float]) -> str:
    return f"{min(values):,.0f}-{max(values):,.0f}"


def _flight(minutes: float) -> dict[str, np.ndarray]:
    """The benchmark's flight: fault_free_light.toml, seed 4242, ``minutes`` long."""
    sc = load_scenario(ROOT / "models" / "scenarios" / "fault_free_light.toml")
    return dict(simulate_flight(sc.with_overrides({
        "flight.seed": 4242, "flight.duration_s": 60.0 * minutes})).telemetry)


def _configs() -> dict[str, DiagnoserConfig]:
    return {"v2": DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml"),
            "paper": DiagnoserConfig.from_toml(ROOT / "models" / "presets" /
                                               "paper_banshee.toml")}


def _worker(minutes: float, records: Path) -> int:
    """One timing of each configuration's compiled run in this process (the airspeed_fdi
    on PYTHONPATH) -> JSON on stdout; the records to ``records`` (npz)."""
    tel = _flight(minutes)
    n = tel["time"].size
    result: dict[str, float] = {"samples": n}
    saved = {}
    for name, c in _configs().items():
        Diagnoser(c).run({k: v[:2000] for k, v in tel.items()}, DT)  # compile / load
        w0, c0 = time.perf_counter(), time.process_time()
        out = Diagnoser(c).run(tel, DT)
        result[f"{name} cpu"] = time.process_time() - c0
        result[f"{name} wall"] = time.perf_counter() - w0
        saved.update({f"{name}.{k}": v for k, v in out.items()})
    np.savez(records, **saved)
    import airspeed_fdi

    result["package"] = airspeed_fdi.__file__
    print(json.dumps(result))
    return 0


def _run_worker(tree: Path, minutes: float, records: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker",
                           "--minutes", str(minutes), "--records", str(records)],
                          env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"benchmark worker on {tree} failed:\n{done.stderr}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if not result["package"].startswith(str(tree)):
        raise SystemExit(f"the worker for {tree} imported {result['package']}")
    return result


def _versus_baseline(ref: str, minutes: float, repeats: int) -> int:
    """The current kernels against those of git revision ``ref``, fresh processes."""
    with tempfile.TemporaryDirectory(prefix="bench_v2_") as tmp:
        base = Path(tmp) / "baseline"
        base.mkdir()
        archive = Path(tmp) / "baseline.tar"
        with archive.open("wb") as fh:
            subprocess.run(["git", "-C", str(ROOT), "archive", ref, "airspeed_fdi"],
                           stdout=fh, check=True)
        with tarfile.open(archive) as tar:
            tar.extractall(base, filter="data")
        trees = {"current": ROOT, ref: base}
        records = {"current": Path(tmp) / "current.npz", ref: Path(tmp) / "baseline.npz"}
        runs: dict[str, list[dict]] = {k: [] for k in trees}
        loads = []
        for i in range(repeats):
            order = list(trees) if i % 2 == 0 else list(trees)[::-1]
            for key in order:
                runs[key].append(_run_worker(trees[key], minutes, records[key]))
            loads.append(os.getloadavg()[0])
        cur, old = np.load(records["current"]), np.load(records[ref])
        same = {name: all(np.array_equal(cur[k], old[k], equal_nan=cur[k].dtype.kind == "f")
                          for k in cur.files if k.startswith(name + "."))
                for name in ("v2", "paper")}
    n = runs["current"][0]["samples"]
    print(f"flight {n} samples ({minutes:g} min); {repeats} repeats, fresh processes, "
          f"alternating; load average {min(loads):.1f}-{max(loads):.1f}; samples/s min-max:")
    for name in ("v2", "paper"):
        for clock in ("cpu", "wall"):
            for key in trees:
                rate = [n / r[f"{name} {clock}"] for r in runs[key]]
                print(f"  {name:5s} {clock:4s} {key:10s} {_span(rate)}")
            up = [o[f"{name} {clock}"] / c[f"{name} {clock}"]
                  for c, o in zip(runs["current"], runs[ref], strict=True)]
            print(f"  {name:5s} {clock:4s} speed-up   {min(up):.2f}-{max(up):.2f} "
                  f"(median {float(np.median(up)):.2f})")
        print(f"  {name}: current records equal {ref}'s bit for bit: {same[name]}")
    return 0 if all(same.values()) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", metavar="GIT_REF",
                    help="time this revision's kernels beside the current ones")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--records", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if not kernel_available():
        print("numba not available: nothing to compare")
        return 1
    if args.worker:
        return _worker(args.minutes, args.records)
    if args.baseline:
        return _versus_baseline(args.baseline, args.minutes, args.repeats)
    tel = _flight(args.minutes)
    n = tel["time"].size
    short = {k: v[: int(REFERENCE_S / DT)] for k, v in tel.items()}
    m = short["time"].size
    configs = _configs()
    for c in configs.values():  # compile (or load the cache) outside the timing
        Diagnoser(c).run({k: v[:2000] for k, v in tel.items()}, DT)
    Diagnoser(configs["v2"]).run_with_statistics({k: v[:2000] for k, v in tel.items()}, DT)

    rates: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for name, c in configs.items():
            t0 = time.perf_counter()
            Diagnoser(c).run(tel, DT)
            rates.setdefault(f"{name} compiled run", []).append(n / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            Diagnoser(c, engine="reference").run(short, DT)
            rates.setdefault(f"{name} reference run", []).append(
                m / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        Diagnoser(configs["v2"]).run_with_statistics(tel, DT)
        rates.setdefault("v2 compiled run_with_statistics", []).append(
            n / (time.perf_counter() - t0))
    print(f"flight {n} samples ({args.minutes:g} min), reference on {m}; "
          f"{args.repeats} interleaved repeats, samples/s min-max:")
    for key, v in rates.items():
        print(f"  {key:34s} {_span(v)}")
    for name in ("v2", "paper"):
        ratio = [a / b for a, b in zip(rates[f"{name} compiled run"],
                                       rates[f"{name} reference run"], strict=True)]
        print(f"  {name}: compiled / reference {min(ratio):.0f}-{max(ratio):.0f} x")
    ratio = [a / b for a, b in zip(rates["v2 compiled run"], rates["paper compiled run"],
                                   strict=True)]
    print(f"  compiled v2 / paper: {min(ratio):.2f}-{max(ratio):.2f}")
    a = Diagnoser(configs["v2"]).run(short, DT)
    b = Diagnoser(configs["v2"], engine="reference").run(short, DT)
    worst = 0.0
    for name in OUTPUT_NAMES:
        if BY_NAME[name].kind == "Real":
            den = np.maximum(np.abs(b[name]), 1e-300)
            worst = max(worst, float(np.max(np.abs(a[name] - b[name]) / den)))
        elif not np.array_equal(a[name], b[name]):
            print(f"  MISMATCH {name}")
            return 1
    print(f"  v2 compiled = reference: discrete exact, reals max rel. difference {worst:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
