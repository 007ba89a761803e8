"""Speed of the plant: seconds of wall time per simulated flight hour, one core.

    python benchmarks/bench_plant.py [--backend auto|python|numba] [--hours 1]

Goal (issue): one flight hour (36,000 samples at 10 Hz, 180,000 RK4 steps at 50 Hz) in at
most 5 s. numba's one-off compilation (cached on disk after the first run) is timed apart.
"""

from __future__ import annotations

import argparse
import time

from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="auto", choices=("auto", "python", "numba"))
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--scenario", default=str(SCENARIOS_DIR / "fault_free.toml"))
    args = ap.parse_args()
    base = load_scenario(args.scenario).with_overrides({"flight.backend": args.backend})
    t0 = time.perf_counter()
    simulate_flight(base.with_overrides({"duration_s": 1.0}))
    warm = time.perf_counter() - t0
    sc = base.with_overrides({"duration_s": 3600.0 * args.hours})
    t0 = time.perf_counter()
    flight = simulate_flight(sc)
    wall = time.perf_counter() - t0
    hours = flight.duration / 3600.0
    steps = len(flight.telemetry["time"]) * round(flight.info["internal_rate_hz"]
                                                  * sc.flight.sample_time_s)
    print(f"backend {flight.info['backend']}: first short flight (imports, compile, trim) "
          f"{warm:.2f} s")
    print(f"{hours:.2f} flight hours in {wall:.2f} s -> {wall / hours:.2f} s per flight hour "
          f"({1e6 * wall / steps:.1f} us per internal RK4 step incl. sensors/autopilot; "
          f"goal <= 5 s/h)")


if __name__ == "__main__":
    main()
