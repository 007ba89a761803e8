"""Speed of the PX4-/ArduPilot-style baselines: compiled loop beside the reference, same run.

    python benchmarks/bench_baselines.py [--hours 1] [--repeats 5]

Both run on the telemetry of one simulated flight hour (``fault_free.toml`` with a pitot
step after 30 min, so the checks trip): ``run_baselines`` (one compiled loop) and
``run_baselines_reference`` (the estimator and check classes per sample), alternating, wall
and process CPU time, ranges over repeats; the largest relative difference of the scores and
whether the flags are equal are printed too (tested: 1e-9 relative, flags exactly).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from airspeed_fdi.campaign.baselines import run_baselines, run_baselines_reference
from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight


def _range(xs: list[float], fmt: str = "{:.4f}") -> str:
    return (f"{fmt.format(min(xs))}-{fmt.format(max(xs))} "
            f"(median {fmt.format(statistics.median(xs))})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    duration = 3600.0 * args.hours
    sc = load_scenario(SCENARIOS_DIR / "fault_free.toml").with_overrides(
        {"duration_s": duration, "fault.type": "pitot_step", "fault.magnitude": 10.0,
         "fault.onset_s": duration / 2})
    tel = simulate_flight(sc).telemetry
    dt = sc.flight.sample_time_s
    n = len(tel["time"])
    w0 = time.perf_counter()
    run_baselines({k: v[:10] for k, v in tel.items()}, dt)  # compile or load from cache
    first = time.perf_counter() - w0
    times: dict[str, list[tuple[float, float]]] = {"kernel": [], "reference": []}
    for _ in range(args.repeats):
        for name, func in (("kernel", run_baselines), ("reference", run_baselines_reference)):
            w0, c0 = time.perf_counter(), time.process_time()
            out = func(tel, dt)
            times[name].append((time.perf_counter() - w0, time.process_time() - c0))
            if name == "kernel":
                a = out
            else:
                b = out
    rel = max(float(np.max(np.abs(a[k] - b[k]) / np.maximum(np.abs(b[k]), 1e-300)))
              for k in b if b[k].dtype != bool)
    flags = all(np.array_equal(a[k], b[k]) for k in b if b[k].dtype == bool)
    print(f"{n} samples ({n * dt / 3600.0:.2f} flight hours), {args.repeats} repeats; load "
          f"average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; first call "
          f"(compile or cache load) {first:.2f} s")
    print(f"  flags equal: {flags}; largest relative difference of scores/innovation: "
          f"{rel:.1e}; PX4 tripped {bool(b['px4_failed'].any())}, ArduPilot tripped "
          f"{bool(b['ardupilot_failed'].any())}")
    for i, clock in enumerate(("wall", "CPU")):
        k = [t[i] for t in times["kernel"]]
        r = [t[i] for t in times["reference"]]
        print(f"  {clock:4s} kernel {_range(k)} s ({_range([n / t / 1e6 for t in k], '{:.1f}')}"
              f" M samples/s), reference {_range(r)} s, speed-up "
              f"{_range([x / y for x, y in zip(r, k, strict=True)], '{:.0f}')}")


if __name__ == "__main__":
    main()
