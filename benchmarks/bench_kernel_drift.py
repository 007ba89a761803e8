"""The numba kernel's adaptation drift r2.theta_drift on against off (issue 13).

    python benchmarks/bench_kernel_drift.py [--repeats 7] [--hours 1]

``Diagnoser.run`` (the compiled kernel) on one fault-free closed-loop plant flight (light
turbulence, seed 7001) with models/diagnoser_banshee.toml and the same with the drift on at
the spans of docs/v2-design.md 9.3 (60/60/10 s at 10 Hz: per sample a pairwise sum of 100
and one of 600 samples of Theta_uu).  Per repeat, in this one process, alternating which of
on / off goes first: a fresh diagnoser over the whole flight, by CPU time.  Then
``drift_update`` alone in a compiled loop (ns per update, best of 5), and the objects path
with the drift on over 10 minutes of the flight for scale.  Prints the ranges over the
repeats, the per-sample difference of each pair and the load average before and after (the
machine is shared: compare within a run).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from airspeed_fdi import Diagnoser, DiagnoserConfig, _diagnoser_state  # noqa: E402
from airspeed_fdi.campaign.backend import make_flight  # noqa: E402
from airspeed_fdi.campaign.tasks import FlightTask  # noqa: E402

DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}
DT = 0.1


def update_ns(on: DiagnoserConfig, n: int = 1_000_000) -> float:
    """ns per ``drift_update`` in a compiled loop (best of 5), the window full."""
    import numba

    from airspeed_fdi import _v2_kernel

    update = _v2_kernel.drift_update

    @numba.njit
    def loop(F, S, P, L, x, reps):  # noqa: ANN001, ANN202
        ok = True
        for r in range(reps):
            ok &= update(F, S, P, L, x[r % x.size])
        return ok

    P, L, F, S = _diagnoser_state.pack(Diagnoser(on))
    x = -0.022 + np.random.default_rng(0).normal(0.0, 1e-3, 4096)
    loop(F, S, P, L, x, 5000)  # compile, fill the window
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        loop(F, S, P, L, x, n)
        best = min(best, (time.perf_counter() - t) / n * 1e9)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--hours", type=float, default=1.0)
    args = ap.parse_args()
    off = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")
    on = off.replace(**DRIFT)
    tel = make_flight(FlightTask(kind="h0", seed=7001, duration_s=3600.0 * args.hours,
                                 turbulence="light", settle_s=150.0)).telemetry
    n = len(tel["v_pitot"])
    for cfg in (on, off):  # compile / load the kernels
        d = Diagnoser(cfg)
        d.run(tel, DT)
        assert d._arrays is not None, "the kernel did not run"
    print(f"flight: {n} samples; load before {os.getloadavg()}")
    res: dict[str, list[float]] = {"on": [], "off": []}
    for rep in range(args.repeats):
        order = (("on", on), ("off", off)) if rep % 2 == 0 else (("off", off), ("on", on))
        for name, cfg in order:
            d = Diagnoser(cfg)
            t = time.process_time()
            d.run(tel, DT)
            res[name].append(time.process_time() - t)
    for name, ts in res.items():
        rates = n / np.array(ts)
        print(f"drift {name:3s}: {rates.min():,.0f} .. {rates.max():,.0f} samples/s "
              f"(median {np.median(rates):,.0f}; {np.median(ts) / n * 1e6:.3f} us/sample)")
    diff = (np.array(res["on"]) - np.array(res["off"])) / n * 1e6
    print(f"on - off per pair [us/sample]: {np.round(diff, 3).tolist()} "
          f"(median {np.median(diff):.3f})")
    print(f"drift_update alone: {update_ns(on):.0f} ns per update (best of 5)")
    part = {k: np.asarray(v)[:6000] for k, v in tel.items()}
    t = time.perf_counter()
    Diagnoser(on, engine="reference").run(part, DT)
    print(f"objects, drift on: {6000 / (time.perf_counter() - t):,.0f} samples/s")
    print(f"load after {os.getloadavg()}")


if __name__ == "__main__":
    main()
