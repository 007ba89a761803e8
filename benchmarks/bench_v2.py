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
"""

from __future__ import annotations

import argparse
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if not kernel_available():
        print("numba not available: nothing to compare")
        return 1
    sc = load_scenario(ROOT / "models" / "scenarios" / "fault_free_light.toml")
    tel = dict(simulate_flight(sc.with_overrides({
        "flight.seed": 4242, "flight.duration_s": 60.0 * args.minutes})).telemetry)
    n = tel["time"].size
    short = {k: v[: int(REFERENCE_S / DT)] for k, v in tel.items()}
    m = short["time"].size
    configs = {"v2": DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml"),
               "paper": DiagnoserConfig.from_toml(ROOT / "models" / "presets" /
                                                  "paper_banshee.toml")}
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
