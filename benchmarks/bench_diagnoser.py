"""Diagnoser speed on one core: the compiled whole-trace run next to the streaming loop, in
one run, with ranges over repeats; the compiled single step; numba compile times.

    .venv/bin/python benchmarks/bench_diagnoser.py [--hours 1] [--repeats 5] [--json PATH]
        [--baseline GIT_REF [--baseline-repeats 4]]

On a synthetic flight of the given length (10 Hz, fault free, thresholds at 1e300 so the
estimators never hold: pure H0, every sample through all three GLRTs) it measures, repeats
interleaved so that the machine's load hits every path alike:

* ``Diagnoser.run`` with the compiled kernel (one compiled loop over the trace);
* the same trace through the streaming objects (``engine="reference"``: Python per sample,
  the GLRTs on their numba kernel), the path ``run`` took before the kernel;
* ``Diagnoser.step`` per sample with the compiled single step (what the FMU calls), and
  ``step_values`` (the same without the dict);
* the GLRT kernel alone on the three prewhitened residuals of the same run (its share).

It checks that the compiled run gives the streaming results (continuous outputs to 1e-9
relative, discrete outputs exactly), re-computes g1 over a stretch with the naive GLRT of
``bench_glrt`` (scipy.optimize per window) as before, and times the numba compile (a fresh
process with an empty cache directory) and the cached start-up (a second process).  Goals
(issue): ``run`` >= 300,000 samples/s (one flight hour in < 0.12 s).

``--baseline REF`` (a commit of this repository, e.g. the one before a speed change): the
same trace through ``Diagnoser.run`` of that revision and of this checkout, each in its own
fresh process pinned to one core (best of 5 runs per process after a warm-up), alternating
which goes first, ``--baseline-repeats`` pairs: the speed-up measured side by side on this
shared machine, and whether the two revisions' outputs agree (to 1e-9 relative).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _revision import export_revision  # noqa: E402
from bench_glrt import naive_log_glr  # noqa: E402

from airspeed_fdi import Diagnoser, DiagnoserConfig  # noqa: E402
from airspeed_fdi.diagnoser import kernel_available  # noqa: E402
from airspeed_fdi.glrt import LOG_SATURATION  # noqa: E402
from airspeed_fdi.signals import BY_NAME, INPUT_NAMES, OUTPUT_NAMES  # noqa: E402
from airspeed_fdi.synthetic import synthetic_flight  # noqa: E402
from airspeed_fdi.whitening import ARWhitener  # noqa: E402

NAIVE_WINDOWS = 300  # the naive GLRT costs milliseconds per window
STEP_SAMPLES = 20000  # samples for the per-step loops


def compile_times() -> dict[str, float]:
    """Seconds for import + first ``run`` of 200 samples past the settling time: a fresh
    process with an empty numba cache (compile) and a second one with that cache."""
    code = ("import time; t = time.perf_counter(); "
            "from airspeed_fdi import Diagnoser, DiagnoserConfig; "
            "from airspeed_fdi.synthetic import synthetic_flight; "
            "c = DiagnoserConfig(settle_time=1.0); tr = synthetic_flight(duration=20.0); "
            "Diagnoser(c).run(tr, dt=0.1); d = Diagnoser(c); "
            "[d.step(*(tr[n][i] for n in "
            "('v_pitot','v_gps','psi_gps','theta','n_prop','alpha','h_p','gps_valid')), 0.1) "
            "for i in range(20)]; print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop("AIRSPEED_FDI_NO_NUMBA", None)
        for label in ("compile_s", "cached_s"):
            res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True, cwd=Path(__file__).resolve().parents[1])
            out[label] = float(res.stdout.strip().splitlines()[-1])
    return out


def _glrt_alone(residuals: list[np.ndarray], window: int) -> float:
    """CPU seconds for the GLRT kernel alone on the residual streams (numba loop)."""
    import numba

    from airspeed_fdi import _glrt_kernel as gk

    @numba.njit
    def loop(e, n_win):  # noqa: ANN001, ANN202
        buf = np.zeros(n_win)
        z = np.empty(n_win)
        a = np.empty(n_win)
        x0 = 0.0
        beta = 0.0
        n = 0
        head = 0
        acc = 0.0
        for k in range(e.size):
            buf[head] = e[k]
            head = head + 1 if head + 1 < n_win else 0
            if n < n_win:
                n += 1
            if n < 3:
                continue
            _, x0, beta, _, lg = gk.glrt_update_into(buf, n, x0, beta, False, z, a)
            acc += lg
        return acc

    loop(residuals[0][:100], window)
    t0 = time.process_time()
    for e in residuals:
        loop(e, window)
    return time.process_time() - t0


_TIMED_RUN = r"""
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
import numpy as np
from airspeed_fdi import Diagnoser, DiagnoserConfig
data = np.load(sys.argv[2])
trace = {k: data[k] for k in data.files}
config = DiagnoserConfig(gamma1=1e300, gamma2=1e300, gamma3=1e300)
Diagnoser(config).run(trace, dt=0.1)
best = float("inf")
for _ in range(5):
    c0 = time.process_time()
    out = Diagnoser(config).run(trace, dt=0.1)
    best = min(best, time.process_time() - c0)
np.savez(sys.argv[3], **{k: np.asarray(v) for k, v in out.items()})
print(json.dumps({"cpu_s": best}))
"""


def baseline_pairs(ref: str, trace: dict[str, np.ndarray], repeats: int) -> dict[str, Any]:
    """CPU seconds of the best ``run`` per fresh process, this checkout and ``ref``
    alternating; and the largest relative difference of their outputs."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="bench-diagnoser-") as tmp:
        work = Path(tmp)
        src = export_revision(ref, work / "baseline_src")
        np.savez(work / "trace.npz", **trace)
        sides = {"current": root, "baseline": src}
        cpu: dict[str, list[float]] = {k: [] for k in sides}
        for r in range(repeats):
            order = list(sides) if r % 2 == 0 else list(sides)[::-1]
            for side in order:
                proc = subprocess.run(
                    [sys.executable, "-c", _TIMED_RUN, str(sides[side]), str(work / "trace.npz"),
                     str(work / f"{side}.npz")], capture_output=True, text=True, check=True)
                cpu[side].append(json.loads(proc.stdout.strip().splitlines()[-1])["cpu_s"])
        a, b = np.load(work / "current.npz"), np.load(work / "baseline.npz")
        worst = 0.0
        for name in a.files:
            x, y = a[name].astype(float), b[name].astype(float)
            worst = max(worst, float(np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-300))))
    return {"cpu_s": cpu, "max_rel_diff": worst}


def _span(values: list[float]) -> str:
    return f"{min(values):,.0f}-{max(values):,.0f}"


def main(argv: list[str] | None = None) -> int:  # noqa: C901
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true", help="skip the compile timing")
    parser.add_argument("--json", help="append the figures as one JSON line to this file")
    parser.add_argument("--baseline", metavar="GIT_REF",
                        help="also time Diagnoser.run of this revision, side by side")
    parser.add_argument("--baseline-repeats", type=int, default=4)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    config = DiagnoserConfig(gamma1=1e300, gamma2=1e300, gamma3=1e300)  # never hold: pure H0
    trace = synthetic_flight(duration=3600.0 * args.hours, seed=11, config=config)
    n = len(trace["time"])
    warm = {k: v[:2000] for k, v in trace.items()}
    Diagnoser(config).run(warm, dt=0.1)  # load/compile the kernels outside the timing
    Diagnoser(config, engine="reference").run(warm, dt=0.1)
    d = Diagnoser(config)
    for i in range(2000):
        d.step(*(warm[name][i] for name in INPUT_NAMES), 0.1)
    start = 1600  # per-step loops: samples after the settling time
    rows = [[trace[name][i] for name in INPUT_NAMES]
            for i in range(start, min(n, start + STEP_SAMPLES))]

    def stepper(method: str) -> tuple[float, float]:
        d = Diagnoser(config)
        d.run({k: v[:start] for k, v in trace.items()}, dt=0.1)
        f = getattr(d, method)
        t0, c0 = time.perf_counter(), time.process_time()
        for row in rows:
            f(*row, 0.1)
        return (len(rows) / (time.perf_counter() - t0),
                len(rows) / max(time.process_time() - c0, 1e-9))

    def whole(engine: str) -> tuple[dict[str, np.ndarray], float, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        result = Diagnoser(config, engine=engine).run(trace, dt=0.1)
        return (result, n / (time.perf_counter() - t0),
                n / max(time.process_time() - c0, 1e-9))

    keys = ("run", "streaming", "step", "step_values")
    rates: dict[str, list[float]] = {k: [] for k in keys}  # wall clock
    cpu: dict[str, list[float]] = {k: [] for k in keys}  # this process's CPU time
    for _ in range(args.repeats):
        out, wall_rate, cpu_rate = whole("auto")
        rates["run"].append(wall_rate)
        cpu["run"].append(cpu_rate)
        ref, wall_rate, cpu_rate = whole("reference")
        rates["streaming"].append(wall_rate)
        cpu["streaming"].append(cpu_rate)
        for method in ("step", "step_values"):
            wall_rate, cpu_rate = stepper(method)
            rates[method].append(wall_rate)
            cpu[method].append(cpu_rate)

    # same results: continuous to 1e-9 relative, discrete exactly
    worst = 0.0
    for name in OUTPUT_NAMES:
        if BY_NAME[name].kind != "Real":
            if not np.array_equal(out[name], ref[name]):
                raise SystemExit(f"compiled run differs from the streaming loop in {name}")
            continue
        a, b = out[name], ref[name]
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))

    # the GLRT kernel's share: the three prewhitened residuals it was fed
    fed = out["time"] > config.settle_time
    streams = []
    for j, coeffs in enumerate(((config.r1_ar1, config.r1_ar2), (config.r2_ar1, config.r2_ar2),
                                (config.r3_ar1, config.r3_ar2))):
        w = ARWhitener(coeffs)
        streams.append(np.array([w.update(x) for x in out[f"r{j + 1}"][fed].tolist()]))
    glrt_s = min(_glrt_alone(streams, config.glrt_window) for _ in range(args.repeats))
    glrt_us = glrt_s / sum(s.size for s in streams) * 1e6

    # Same statistic, naive implementation, on windows of the prewhitened R1 fed to glrt1.
    window = config.glrt_window
    r1 = streams[0]
    g1 = out["g1"][fed]
    stop = window + NAIVE_WINDOWS
    t0 = time.perf_counter()
    naive = np.array([naive_log_glr(r1[i - window:i]) for i in range(window, stop)])
    naive_s = (time.perf_counter() - t0) / NAIVE_WINDOWS
    ours = np.log(g1[window - 1:stop - 1])
    both = (naive < LOG_SATURATION) & (ours < LOG_SATURATION)
    lg_rel = np.abs(np.expm1(naive[both] - ours[both]))

    best_run = max(rates["run"])
    figures = {
        "samples": n, "hours": args.hours, "numba": kernel_available(),
        **{f"{k}_samples_per_s": rates[k] for k in keys},
        **{f"{k}_samples_per_cpu_s": cpu[k] for k in keys},
        "run_s_per_flight_hour_best": 3600.0 * 10.0 / best_run,
        "run_vs_streaming_speedup": [a / b for a, b in zip(rates["run"], rates["streaming"],
                                                            strict=True)],
        "glrt_kernel_us_per_update": glrt_us,
        "glrt_share_of_run_cpu": 3 * glrt_us * 1e-6 * max(cpu["run"]) * fed.mean(),
        "run_vs_streaming_max_rel_diff": worst,
        "naive_glrt_ms_per_window": naive_s * 1e3,
        "naive_vs_streaming_max_rel_diff_LG": float(lg_rel.max()),
    }
    if kernel_available() and not args.no_compile:
        figures.update({f"numba_{k}": v for k, v in compile_times().items()})
    print(f"Diagnoser, {n} samples ({args.hours:g} h at 10 Hz, pure H0), one core, "
          f"numba kernel: {figures['numba']}; {args.repeats} interleaved repeats (ranges)")
    print(f"  {'':20} {'samples/s (wall)':>20} {'samples/CPU-s':>20}")
    for k, label in (("run", "run, compiled"), ("streaming", "streaming objects"),
                     ("step", "step(), compiled"), ("step_values", "step_values()")):
        print(f"  {label:20} {_span(rates[k]):>20} {_span(cpu[k]):>20}")
    print(f"  run: best {figures['run_s_per_flight_hour_best']:.3f} s per flight hour (goal "
          f">= 300,000 samples/s, < 0.12 s); speed-up over the streaming objects "
          f"{min(figures['run_vs_streaming_speedup']):.1f}-"
          f"{max(figures['run_vs_streaming_speedup']):.1f}x")
    print(f"  GLRT kernel alone: {glrt_us:.2f} CPU-us per update, 3 per sample = "
          f"{100 * figures['glrt_share_of_run_cpu']:.0f} % of the best run's CPU time")
    print(f"  compiled run vs streaming: max rel. diff {worst:.1e} (discrete outputs equal)")
    print(f"  naive GLRT (scipy.optimize per window): {naive_s * 1e3:.1f} ms/window; g1 vs "
          f"naive over {both.sum()} windows: max rel. diff of L_G "
          f"{figures['naive_vs_streaming_max_rel_diff_LG']:.2e}")
    if "numba_compile_s" in figures:
        print(f"  numba: import + first run/step {figures['numba_compile_s']:.1f} s with an "
              f"empty cache (compile), {figures['numba_cached_s']:.1f} s cached")
    if args.baseline:
        pairs = baseline_pairs(args.baseline, trace, args.baseline_repeats)
        cur, base = pairs["cpu_s"]["current"], pairs["cpu_s"]["baseline"]
        ratios = [b / c for b, c in zip(base, cur, strict=True)]
        figures["baseline"] = {"ref": args.baseline, **pairs,
                               "speedup": ratios}
        print(f"  run vs {args.baseline}, {args.baseline_repeats} alternating pairs of fresh "
              f"processes (best of 5 each): this checkout {_span([n / c for c in cur])} "
              f"samples/CPU-s, baseline {_span([n / b for b in base])}; speed-up "
              f"{min(ratios):.2f}-{max(ratios):.2f}x (median {statistics.median(ratios):.2f}); "
              f"outputs: max rel. diff {pairs['max_rel_diff']:.1e}")
    if args.json:
        with open(args.json, "a") as fh:
            fh.write(json.dumps(figures) + "\n")
    ok = (figures["naive_vs_streaming_max_rel_diff_LG"] <= 1e-6 and worst <= 1e-9
          and math.isfinite(best_run))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
