"""How a drift alarm of models/presets/v2_drift_banshee.toml is isolated, flight by flight.

Design flights only (the seeds of examples/v2_slow_study.py: pitot ramps of 4 and 6 m/s from
seed 7524 / 7548, 30 % thrust losses from 7572; neither calibration nor evaluation seeds),
flown as the campaign flies them, through the calibrated preset.  For each flight the first
alarm after the onset: its delay, the fault code 10 s later (``isolation_time``), the mean
residual vector (R1, R2, R3) [m/s] over those 10 s (what the ray isolation sees, after the
wind EKF's roll-back by the drift's 60-s horizon) and over the 10 s before the alarm (before
the roll-back), and |cos| of the first to the pitot, thrust and GPS rays of Table II.

    .venv/bin/python examples/v2_drift_isolation.py [--flights 12] [--workers 2] [--under-reading]

``--under-reading`` adds pitot ramps of -4 and -6 m/s (both on the 4 m/s ramps' seeds; an
icing pitot reads low), which the campaign does not fly.

docs/v2-design.md section 9.6 gives what it printed: the 10 s before the alarm show the
signatures cleanly (thrust loss (0, -e, -e), an absorbed over-reading ramp (0, +e, +e)); after
the roll-back the ramps lie on the pitot ray, and the moderate thrust losses carry the 60-s-old
wind's error in R1 and R2 alike, i.e. along the pitot ray.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from v2_slow_study import SEED0, task  # noqa: E402

from airspeed_fdi import Diagnoser, DiagnoserConfig  # noqa: E402
from airspeed_fdi.campaign.backend import make_flight  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "models" / "presets" / "v2_drift_banshee.toml"
DT = 0.1
WINDOW = 100  # samples: the isolation time, 10 s
#: the rays of Table II as unit vectors in (R1, R2, R3)
RAYS = {"pitot": (1.0, 1.0, 0.0), "thrust": (0.0, 1.0, 1.0), "gps": (-1.0, 0.0, 1.0)}


def cosines(v: list[float]) -> dict[str, float]:
    """|cos| of ``v`` to each ray (0 for a zero vector)."""
    norm = math.sqrt(sum(x * x for x in v))
    return {name: abs(sum(a * b for a, b in zip(v, d, strict=True)))
            / (math.sqrt(sum(b * b for b in d)) * norm) if norm > 0 else 0.0
            for name, d in RAYS.items()}


def one(job: tuple[str, int, str]) -> tuple[str, int, str, dict[str, Any] | None]:
    """The first alarm after the onset of one design flight, or None."""
    kind, seed, level = job
    flight = make_flight(task(kind, seed, level))
    out = Diagnoser(DiagnoserConfig.from_toml(PRESET)).run(flight.telemetry, DT)
    alarm = np.asarray(out["alarm"], bool)
    k0 = int(round(flight.onset_s / DT))
    hit = np.flatnonzero(alarm[k0:])
    if not hit.size:
        return kind, seed, level, None
    k = k0 + int(hit[0])
    k1 = min(k + WINDOW + 1, alarm.size)
    after = [float(np.mean(out[c][k:k1])) for c in ("r1", "r2", "r3")]
    before = [float(np.mean(out[c][max(k - WINDOW, 0):k])) for c in ("r1", "r2", "r3")]
    return kind, seed, level, {"delay": (k - k0) * DT, "code": int(out["fault_code"][k1 - 1]),
                               "after": after, "before": before}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=12, help="flights per fault and level")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--under-reading", action="store_true",
                    help="also pitot ramps of -4 and -6 m/s (the 4 m/s ramps' seeds)")
    args = ap.parse_args()
    kinds = ["thrust", "ramp4", "ramp6"] + (["ramp-4", "ramp-6"] if args.under_reading else [])
    jobs = [(kind, SEED0["ramp4" if kind.startswith("ramp-") else kind] + i, level)
            for kind in kinds
            for level in ("light", "moderate") for i in range(args.flights)]
    print("fault   level    seed delay[s] code | after the alarm (R1, R2, R3) [m/s] |cos| "
          "pitot thrust gps | 10 s before the alarm")
    with ProcessPoolExecutor(args.workers) as pool:
        for kind, seed, level, r in pool.map(one, jobs):
            if r is None:
                print(f"{kind:7s} {level:8s} {seed}  no alarm")
                continue
            a, b, c = r["after"], r["before"], cosines(r["after"])
            print(f"{kind:7s} {level:8s} {seed} {r['delay']:7.1f} {r['code']:4d} | "
                  f"({a[0]:+6.2f}, {a[1]:+6.2f}, {a[2]:+6.2f}) {c['pitot']:.2f} "
                  f"{c['thrust']:.2f} {c['gps']:.2f} | ({b[0]:+5.2f}, {b[1]:+5.2f}, {b[2]:+5.2f})")


if __name__ == "__main__":
    main()
