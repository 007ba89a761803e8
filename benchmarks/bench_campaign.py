"""Campaign throughput: simulated flight hours per wall-clock minute, 1 vs 2 Dask workers.

    .venv/bin/python benchmarks/bench_campaign.py [--flights 8] [--duration 900]

Each flight is a plant flight diagnosed by the paper's scheme plus both baselines (what an
evaluate task does for one scheme).  Reports fh/min for 1 and 2 workers, the speed-up and the
parallel efficiency (speed-up / workers), and the time split of one task.
"""

from __future__ import annotations

import argparse
import tempfile

from airspeed_fdi.campaign.engine import run_campaign
from airspeed_fdi.campaign.runner import run_task
from airspeed_fdi.campaign.tasks import FlightTask, scheme_pairs
from airspeed_fdi.config import DiagnoserConfig


def tasks(n: int, duration: float, seed0: int, backend: str) -> list[FlightTask]:
    schemes = scheme_pairs({"paper": DiagnoserConfig()})
    return [FlightTask(kind="h0", seed=seed0 + i, duration_s=duration, schemes=schemes,
                       backend=backend) for i in range(n)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--flights", type=int, default=8)
    p.add_argument("--duration", type=float, default=900.0)
    p.add_argument("--backend", default="plant", choices=("plant", "synthetic"))
    args = p.parse_args()
    one = run_task(tasks(1, args.duration, 999, args.backend)[0])  # warm-up (numba) + split
    split = {k: float(one[k]) for k in ("plant_wall_s", "paper.wall_s", "baselines_wall_s")}
    hours = args.duration / 3600.0
    print("one task split [s per flight hour]: " + ", ".join(
        f"{k.replace('_wall_s', '').replace('.wall_s', '')} {v / hours:.2f}"
        for k, v in split.items()))
    rates = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            ts = tasks(args.flights, args.duration, 1000 * workers, args.backend)
            run = run_campaign(ts, out, run_task, workers=workers, progress=False)
            fh = sum(t.hours for t in ts)
            rates[workers] = fh / (run.wall_s / 60.0)
            print(f"{workers} worker(s): {fh:.2f} fh in {run.wall_s:.1f} s = "
                  f"{rates[workers]:.1f} fh/min (incl. cluster start-up)")
    speedup = rates[2] / rates[1]
    print(f"speed-up 1 -> 2 workers: {speedup:.2f}, efficiency {speedup / 2:.0%}; "
          f"goal 100 fh/min: {'reached' if rates[2] >= 100 else 'not reached'}")


if __name__ == "__main__":
    main()
