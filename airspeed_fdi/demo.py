"""``airspeed-fdi demo``: the diagnoser on a synthetic trace, and what it found."""

from __future__ import annotations

import argparse
import time

import numpy as np

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.synthetic import synthetic_flight

FAULT_NAMES = {0: "none", 1: "pitot", 2: "GPS/wind", 3: "propulsion", 9: "undetermined"}


def summarize(out: dict[str, np.ndarray], onset: float | None) -> list[str]:
    """One-screen summary lines of a diagnoser result."""
    t = out["time"]
    lines = []
    alarm = out["alarm"]
    if alarm.any():
        i = int(np.argmax(alarm))
        code = int(out["fault_code"][i])
        delay = "" if onset is None else f" ({t[i] - onset:.1f} s after onset)"
        lines.append(f"first alarm       : t = {t[i]:.1f} s{delay}")
        lines.append(f"fault isolated as : {FAULT_NAMES.get(code, code)} (fault_code {code})")
    else:
        lines.append("first alarm       : none")
    lines.append(f"max g1 / g2 / g3  : {out['g1'].max():.3g} / {out['g2'].max():.3g} / "
                 f"{out['g3'].max():.3g}")
    quiet = t < onset if onset is not None else np.ones_like(t, dtype=bool)
    if quiet.any():
        lines.append(f"std R1 / R2 before onset: {out['r1'][quiet].std():.3f} / "
                     f"{out['r2'][quiet].std():.3f} m/s")
    lines.append(f"wind estimate at end: {out['wind_speed'][-1]:.2f} m/s towards "
                 f"{np.degrees(out['wind_dir'][-1]) % 360:.0f} deg")
    return lines


def run(args: argparse.Namespace) -> int:
    config = DiagnoserConfig.from_toml(args.config) if args.config else DiagnoserConfig()
    trace = synthetic_flight(duration=args.duration, seed=args.seed, fault=args.fault,
                             onset=args.onset, magnitude=args.magnitude, rate=args.rate,
                             config=config)
    start = time.perf_counter()
    out = Diagnoser(config).run(trace, dt=0.1)
    elapsed = time.perf_counter() - start
    print(f"synthetic flight: {args.duration:.0f} s, pitot fault {args.fault} "
          f"{args.magnitude:g} m/s at {args.onset:g} s (seed {args.seed})")
    for line in summarize(out, args.onset if args.fault != "none" else None):
        print("  " + line)
    print(f"  diagnosed {len(out['time'])} samples in {elapsed:.2f} s "
          f"({len(out['time']) / elapsed:,.0f} samples/s)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="diagnose a synthetic trace with a pitot fault")
    p.add_argument("--fault", choices=("none", "step", "ramp"), default="step")
    p.add_argument("--magnitude", type=float, default=8.0, help="fault size A [m/s]")
    p.add_argument("--rate", type=float, default=0.5, help="ramp slope s_r [m/s^2]")
    p.add_argument("--onset", type=float, default=400.0, help="fault onset T_f [s]")
    p.add_argument("--duration", type=float, default=700.0, help="flight length [s]")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--config", help="DiagnoserConfig TOML")
    p.set_defaults(func=run)
