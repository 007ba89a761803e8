"""Benchmark of the streaming Cauchy GLRT (39)-(42).

Measures, on one seeded residual stream (Cauchy noise, beta = 0.5 m/s, a 2 m/s step fault
(45) at the middle, a further 10 m/s at 80 % and a held, constant stretch at 90 % where L_G
saturates at 1e300):

* ``CauchyGLRT`` with the numba kernel (all samples, best of ``--repeats`` runs: the
  machine is shared);
* ``CauchyGLRT`` with the numpy reference path (first ``--n-ref`` samples);
* a NAIVE GLRT: per window, ``scipy.optimize.minimize`` (Nelder-Mead, tight tolerances) on
  the Cauchy negative log-likelihood from a cold robust start (median, half-IQR), then (42)
  (every k-th window, ``--n-naive`` windows in all: it is slow);
* the numba compile time (first call in a fresh process with an empty cache directory) and
  the cached start-up (second process, same cache).

It prints updates/s and the largest relative difference of the statistics against the numba
path (logs compared where L_G saturates), and with ``--json PATH`` appends one JSON line.

Usage: ``.venv/bin/python benchmarks/bench_glrt.py [--n 20000] [--json out.jsonl]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import minimize

from airspeed_fdi import glrt
from airspeed_fdi.glrt import LOG_SATURATION, CauchyGLRT

WINDOW = 25
SEED = 20240601


def make_stream(n: int, seed: int = SEED) -> np.ndarray:
    """Cauchy residual (m/s): 2 m/s step at n/2, a further 10 m/s at 0.8 n, and a held
    (constant, 1.3 m/s) stretch of n/100 samples at 0.9 n, where L_G saturates."""
    rng = np.random.default_rng(seed)
    x = 0.5 * rng.standard_cauchy(n)
    x[n // 2:] += 2.0
    x[int(0.8 * n):] += 10.0
    x[int(0.9 * n): int(0.9 * n) + n // 100] = 1.3
    return x


def naive_log_glr(window: np.ndarray) -> float:
    """(42) after a cold Nelder-Mead MLE of (40), in logs, clipped like the library."""
    q25, med, q75 = np.percentile(window, [25.0, 50.0, 75.0])
    start = np.array([med, math.log(max(0.5 * (q75 - q25), 1e-12))])

    def nll(theta: np.ndarray) -> float:
        b = math.exp(theta[1])
        return -(window.size * math.log(b)
                 - float(np.sum(np.log(b * b + (window - theta[0]) ** 2))))

    res = minimize(nll, start, method="Nelder-Mead",
                   options={"xatol": 1e-12, "fatol": 1e-13, "maxiter": 20000, "maxfev": 40000})
    x0, b = float(res.x[0]), math.exp(float(res.x[1]))
    log_lg = float(np.sum(np.log(b * b + window**2)) - np.sum(np.log(b * b + (window - x0) ** 2)))
    return min(max(log_lg, 0.0), LOG_SATURATION)


def run_stream(x: np.ndarray, backend: str, repeats: int = 1) -> tuple[np.ndarray, float]:
    """Log statistics of a streaming CauchyGLRT and its best wall time (s) of ``repeats``."""
    det = CauchyGLRT(WINDOW, backend=backend)
    for r in (0.1, -0.2, 0.3):  # reach the kernel once outside the timing (load/compile)
        det.update(r)
    values = x.tolist()
    out = [0.0] * len(values)
    best = math.inf
    for _ in range(repeats):
        det.reset()
        t0 = time.perf_counter()
        for i, r in enumerate(values):
            det.update(r)
            out[i] = det.log_statistic
        best = min(best, time.perf_counter() - t0)
    return np.array(out), best


def rel_diff(log_a: np.ndarray, log_b: np.ndarray) -> float:
    """Largest relative difference of L_G = exp(log); logs compared where saturated."""
    sat = (log_a >= LOG_SATURATION - 1e-12) | (log_b >= LOG_SATURATION - 1e-12)
    with np.errstate(over="ignore"):
        d_stat = np.abs(np.expm1(log_a - log_b))  # |L_a / L_b - 1|
    d_log = np.abs(log_a - log_b) / np.maximum(np.abs(log_b), 1e-300)
    return float(np.max(np.where(sat, d_log, d_stat))) if log_a.size else float("nan")


def compile_times() -> dict[str, float]:
    """Seconds for import + first kernel call: fresh cache (compile) and cached."""
    code = ("import time, numpy as np; t = time.perf_counter(); "
            "from airspeed_fdi import _glrt_kernel as k; "
            "k.glrt_update(np.array([0.1, -0.3, 0.2, 0.5]), 4, 0.0, 0.0, False); "
            "k.glrt_update(np.array([0.1, -0.3, 0.2, 0.5]), 4, 0.0, 0.0, True); "
            "print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop("AIRSPEED_FDI_NO_NUMBA", None)
        for label in ("compile_s", "cached_s"):
            res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True)
            out[label] = float(res.stdout.strip())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="samples for the numba path")
    ap.add_argument("--n-ref", type=int, default=4000, help="samples for the reference path")
    ap.add_argument("--n-naive", type=int, default=400, help="windows for the naive GLRT")
    ap.add_argument("--repeats", type=int, default=3, help="numba runs, best time kept")
    ap.add_argument("--json", metavar="PATH", help="append one JSON line of figures")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    args = ap.parse_args(argv)

    x = make_stream(args.n)
    rows = []
    figures: dict[str, object] = {"window": WINDOW, "n": args.n, "seed": SEED}
    log_k = None
    if glrt.kernel_available():
        log_k, t_k = run_stream(x, "numba", repeats=args.repeats)
        rows.append(("CauchyGLRT numba", args.n, t_k, 0.0))
        figures["numba_updates_per_s"] = args.n / t_k
    else:
        print("numba kernel unavailable (or AIRSPEED_FDI_NO_NUMBA=1): numba row skipped")

    n_ref = min(args.n_ref, args.n)
    log_r, t_r = run_stream(x[:n_ref], "reference")
    base = log_k if log_k is not None else np.concatenate((log_r, np.full(args.n - n_ref,
                                                                           np.nan)))
    d_r = rel_diff(log_r, base[:n_ref]) if log_k is not None else 0.0
    rows.append(("CauchyGLRT reference", n_ref, t_r, d_r))
    figures["reference_updates_per_s"] = n_ref / t_r
    figures["reference_max_rel_diff"] = d_r

    # naive: every k-th window over the whole stream (all regimes, including saturation)
    if log_k is None:
        log_k, _ = run_stream(x, "reference")
    idx = np.unique(np.linspace(WINDOW - 1, args.n - 1, args.n_naive).astype(int))
    t0 = time.perf_counter()
    log_n = np.array([naive_log_glr(x[i - WINDOW + 1: i + 1]) for i in idx])
    t_n = time.perf_counter() - t0
    d_n = rel_diff(log_n, log_k[idx])
    rows.append(("naive scipy minimize", idx.size, t_n, d_n))
    figures["naive_updates_per_s"] = idx.size / t_n
    figures["naive_max_rel_diff"] = d_n
    figures["saturated_fraction"] = float(np.mean(log_k >= LOG_SATURATION - 1e-12))

    if glrt.kernel_available() and not args.no_compile:
        figures.update({f"numba_{k}": v for k, v in compile_times().items()})

    print(f"Cauchy GLRT, window N = {WINDOW}, seeded stream of {args.n} samples "
          f"(saturated: {100 * figures['saturated_fraction']:.1f} %)")
    print(f"{'path':<24}{'updates':>9}{'updates/s':>13}{'us/update':>11}"
          f"{'max rel diff':>15}")
    for name, n, t, d in rows:
        print(f"{name:<24}{n:>9d}{n / t:>13.0f}{1e6 * t / n:>11.2f}{d:>15.2e}")
    ref_name = "numba" if glrt.kernel_available() else "reference"
    print(f"(max rel diff: |L_G / L_G,{ref_name} - 1|, logs compared where L_G saturates)")
    if "numba_compile_s" in figures:
        print(f"numba: import + first call {figures['numba_compile_s']:.2f} s with an empty "
              f"cache (compile), {figures['numba_cached_s']:.2f} s cached")
    if args.json:
        with open(args.json, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(figures) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
