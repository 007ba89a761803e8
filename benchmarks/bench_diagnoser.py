"""Streaming Diagnoser speed, next to a naive GLRT, in one run on one core.

    .venv/bin/python benchmarks/bench_diagnoser.py [--hours 1] [--json PATH]

Measures ``Diagnoser.step`` (through ``run``) in samples/s on a synthetic flight of the
given length (10 Hz), best of three repeats, then re-computes the g1 statistic of the same
run with the naive GLRT of ``bench_glrt`` (scipy.optimize per window, cold start) on a stretch
of the R1 residual and reports the largest relative difference of log L_G.  Goal (issue):
>= 20,000 samples/s streaming, i.e. one flight hour at 10 Hz in under 2 s, and the same
statistics as the naive implementation to 1e-6 relative.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_glrt import naive_log_glr  # noqa: E402

from airspeed_fdi import Diagnoser, DiagnoserConfig  # noqa: E402
from airspeed_fdi.glrt import LOG_SATURATION, kernel_available  # noqa: E402
from airspeed_fdi.synthetic import synthetic_flight  # noqa: E402

NAIVE_WINDOWS = 300  # the naive GLRT costs milliseconds per window


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--json", help="append the figures as one JSON line to this file")
    args = parser.parse_args(argv)

    config = DiagnoserConfig(gamma1=1e300, gamma2=1e300, gamma3=1e300)  # never hold: pure H0
    trace = synthetic_flight(duration=3600.0 * args.hours, seed=11, config=config)
    n = len(trace["time"])
    Diagnoser(config).run({k: v[:300] for k, v in trace.items()}, dt=0.1)  # warm-up / JIT
    times = []
    for _ in range(3):
        d = Diagnoser(config)
        start = time.perf_counter()
        out = d.run(trace, dt=0.1)
        times.append(time.perf_counter() - start)
    best = min(times)

    # Same statistic, naive implementation, on windows of the R1 residual fed to glrt1.
    window = config.glrt_window
    fed = out["time"] > config.settle_time
    r1 = out["r1"][fed]
    g1 = out["g1"][fed]
    stop = window + NAIVE_WINDOWS
    start = time.perf_counter()
    naive = np.array([naive_log_glr(r1[i - window:i]) for i in range(window, stop)])
    naive_s = (time.perf_counter() - start) / NAIVE_WINDOWS
    ours = np.log(g1[window - 1:stop - 1])
    both = (naive < LOG_SATURATION) & (ours < LOG_SATURATION)
    rel = np.abs(naive[both] - ours[both]) / np.maximum(np.abs(naive[both]), 1e-12)
    # the log statistic is ~0 for most H0 windows: compare L_G itself there
    lg_rel = np.abs(np.expm1(naive[both] - ours[both]))
    figures = {
        "samples": n,
        "numba": kernel_available(),
        "diagnoser_samples_per_s": n / best,
        "diagnoser_s_per_flight_hour": best / args.hours,
        "repeats_s": times,
        "naive_glrt_ms_per_window": naive_s * 1e3,
        "naive_vs_streaming_max_rel_diff_LG": float(lg_rel.max()),
        "naive_vs_streaming_max_rel_diff_logLG": float(rel.max()),
    }
    print(f"Diagnoser streaming, {n} samples ({args.hours:g} h at 10 Hz), numba kernel: "
          f"{figures['numba']}")
    print(f"  best of 3: {best:.2f} s -> {n / best:,.0f} samples/s "
          f"({best / args.hours:.2f} s per flight hour); repeats "
          + ", ".join(f"{t:.2f}" for t in times) + " s")
    print(f"  naive GLRT (scipy.optimize per window): {naive_s * 1e3:.1f} ms/window "
          f"-> {1 / naive_s:,.0f} windows/s for ONE residual")
    print(f"  g1 streaming vs naive over {both.sum()} windows: max rel. diff of L_G "
          f"{figures['naive_vs_streaming_max_rel_diff_LG']:.2e}")
    if args.json:
        with open(args.json, "a") as fh:
            fh.write(json.dumps(figures) + "\n")
    ok = figures["naive_vs_streaming_max_rel_diff_LG"] <= 1e-6 and math.isfinite(best)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
