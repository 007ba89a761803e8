"""Fit and calibrate the Kestrel trainer from its fault-free flights; fitted vs true vs Banshee.

    .venv/bin/python benchmarks/identify_kestrel.py [--train 4] [--test 3] [--duration 1200]
    .venv/bin/python benchmarks/identify_kestrel.py --base models/presets/paper_banshee.toml

The long version of tests/test_identify_sim.py (airspeed_fdi.identify.simcheck): fault-free
flights of models/kestrel.toml are fitted (data sheet: mass, wing area, propeller diameter)
and calibrated for ``--rate`` false alarms per hour, from ``--base``: the shipped design
models/diagnoser_banshee.toml (diagnoser v2: fit sets its noise model, calibrate its 11
detector thresholds and hold level) or the paper's scheme calibrated for the Banshee
models/presets/paper_banshee.toml (gamma_1..3).  Three configurations are then run on
held-out flights (other seeds), fault free and with pitot steps added from several onsets:
the fitted one, the one with the Kestrel's true k_T0, k_T1, Theta_uu, and the Banshee's
parameters (what a user without a fit would fly).  Prints the parameters, the thresholds
each calibration set and a detection table (Markdown).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.identify.simcheck import (
    compare,
    equilibrium_airspeed,
    force_slopes,
    thresholds,
)
from airspeed_fdi.plant.scenario import MODELS_DIR

SCENARIO = MODELS_DIR / "scenarios" / "fault_free_kestrel.toml"
BASE = MODELS_DIR / "diagnoser_banshee.toml"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", type=int, default=4, help="training flights")
    p.add_argument("--test", type=int, default=3, help="held-out flights")
    p.add_argument("--duration", type=float, default=1200.0, help="flight length [s]")
    p.add_argument("--rate", type=float, default=0.1, help="false alarms per hour")
    p.add_argument("--base", type=Path, default=BASE,
                   help="the design fitted and calibrated (default %(default)s)")
    args = p.parse_args()
    base = DiagnoserConfig.from_toml(args.base)
    banshee = {k: getattr(base, k) for k in ("mass", "wing_area", "prop_diameter", "k_t0",
                                             "k_t1", "theta_uu0")}
    onsets = [300.0 + 200.0 * i for i in range(int((args.duration - 350.0) // 200.0) + 1)]
    steps = (-8.0, -6.0, -4.0, 4.0, 6.0, 8.0)
    start = time.perf_counter()
    r = compare(SCENARIO, range(101, 101 + args.train), range(201, 201 + args.test),
                args.duration, args.rate, steps, onsets, settle_time=150.0, base=base,
                others={"banshee": banshee})
    print(f"base {args.base.name} (detection {base.detection!r}): {args.train} training + "
          f"{args.test} held-out flights of {args.duration:g} s, onsets {onsets}, "
          f"{time.perf_counter() - start:.0f} s wall")
    truth = r["truth"]
    j = truth["cruise_j"]
    print("\n| parameter | true | fitted (+- std) | Banshee |\n|---|---|---|---|")
    b = r["fitted"]["fit"].balance
    for k in ("k_t0", "k_t1", "theta_uu0"):
        print(f"| {k} | {truth[k]:.4f} | {getattr(r['fitted']['config'], k):.4f} "
              f"(+- {b.std[k]:.3f}) | {banshee[k]:.4f} |")
    for name in ("true", "fitted", "banshee"):
        c = r[name]["config"]
        kt = c.k_t0 + c.k_t1 * j
        v = equilibrium_airspeed(c, 87.9, 0.0273, 1.2017)
        fu, fn = force_slopes(c, 87.9, 35.0, 1.2017)
        print(f"| {name}: k_T at cruise J = {j:.3f}; equilibrium airspeed at 87.9 rev/s; "
              f"dF/du, dF/dn | | {kt:.4f}; {v:.2f} m/s; {fu:.3f} N s/m, {fn:.3f} N s | |")
    print(f"\nforce balance: R^2 {b.r2:.3f}, residual {b.force_rms_n:.2f} N rms; warnings:")
    for w in r["fitted"]["fit"].warnings:
        print(f"  {w}")
    noise = r["fitted"]["fit"].v2_noise
    if noise:
        keys = list(noise)
        print("\n| v2 noise | " + " | ".join(keys) + " |\n|---" + "|---" * len(keys) + "|")
        for name in ("true", "fitted", "banshee"):
            c = r[name]["config"]
            print(f"| {name} | " + " | ".join(f"{getattr(c, k):.4g}" for k in keys) + " |")
        print("| Banshee preset | " + " | ".join(f"{getattr(base, k):.4g}" for k in keys)
              + " |")
    names = list(thresholds(r["fitted"]["config"]))
    print("\n| thresholds | " + " | ".join(names) + " |\n|---" + "|---" * len(names) + "|")
    for name in ("true", "fitted", "banshee"):
        th = thresholds(r[name]["config"])
        print(f"| {name} | " + " | ".join(f"{th[k]:.3g}" for k in names) + " |")
    th = thresholds(base)
    print("| base file (Banshee) | " + " | ".join(f"{th[k]:.3g}" for k in names) + " |")
    runs = r["fitted"]["detection"]["steps"][steps[0]]["runs"]
    print(f"\n{runs} runs per step size (flights x onsets that the flight outlasts by 30 s)")
    head = " | ".join(f"{a:+g} m/s P_D / median delay" for a in steps)
    print(f"\n| config | FA on held-out (h) | {head} |")
    print("|---" * (2 + len(steps)) + "|")
    for name in ("true", "fitted", "banshee"):
        d = r[name]["detection"]
        cells = []
        for a in steps:
            st = d["steps"][a]
            md = "-" if st["median_delay_s"] is None else f"{st['median_delay_s']:.1f} s"
            cells.append(f"{st['p_d']:.2f} / {md}")
        print(f"| {name} | {d['false_alarms']} ({d['hours']:.2f} h) | " + " | ".join(cells)
              + " |")
    print("\nwarnings of the fitted calibration:")
    for w in r["fitted"]["calibration"].warnings:
        print(f"  {w}")


if __name__ == "__main__":
    main()
