"""``airspeed-fdi demo``: the diagnoser on a synthetic trace, and what it found."""

from __future__ import annotations

import argparse
import time

import numpy as np

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.faults import fault_name, rising_edges
from airspeed_fdi.synthetic import synthetic_flight
from airspeed_fdi.thresholds import design_threshold_blocks

MIN_DURATION_S = 1.0  #: shortest synthetic flight [s] (10 samples)


def summarize(out: dict[str, np.ndarray], onset: float | None) -> list[str]:
    """One-screen summary lines of a diagnoser result."""
    t = out["time"]
    lines = []
    alarm = out["alarm"]
    if alarm.any():
        i = int(rising_edges(alarm)[0])
        code = int(out["fault_code"][i])
        delay = "" if onset is None else f" ({t[i] - onset:.1f} s after onset)"
        lines.append(f"first alarm       : t = {t[i]:.1f} s{delay}")
        lines.append(f"fault isolated as : {fault_name(code)} (fault_code {code})")
    else:
        lines.append("first alarm       : none")
    lines.append(f"max g1 / g2 / g3  : {out['g1'].max():.3g} / {out['g2'].max():.3g} / "
                 f"{out['g3'].max():.3g}")
    quiet = t < onset if onset is not None else np.ones_like(t, dtype=bool)
    if quiet.any():
        when = "before onset" if onset is not None else "(no fault)"
        lines.append(f"std R1 / R2 {when}: {out['r1'][quiet].std():.3f} / "
                     f"{out['r2'][quiet].std():.3f} m/s")
    lines.append(f"wind estimate at end: {out['wind_speed'][-1]:.2f} m/s towards "
                 f"{np.degrees(out['wind_dir'][-1]) % 360:.0f} deg")
    return lines


def calibrate(config: DiagnoserConfig, seeds: tuple[int, ...], duration: float,
              p_hour: float) -> DiagnoserConfig:
    """Thresholds gamma_1..3 for ``p_hour`` false alarms per hour from fault-free flights.

    The paper's design loop in miniature: the detectors run with no alarm (thresholds at
    infinity), the per-minute maxima of the settled statistics of each flight are pooled by
    Weibull scale, and (44) gives the worst-condition threshold.
    """
    free = config.replace(gamma1=1e300, gamma2=1e300, gamma3=1e300, r1_ar1=0.0, r1_ar2=0.0,
                          r2_ar1=0.0, r2_ar2=0.0, r3_ar1=0.0, r3_ar2=0.0)
    stats: dict[str, list[np.ndarray]] = {"g1": [], "g2": [], "g3": []}
    for seed in seeds:
        trace = synthetic_flight(duration=duration, seed=seed, config=config)
        out = Diagnoser(free).run(trace, dt=0.1)
        settled = out["time"] > config.settle_time + 0.1 * config.glrt_window
        for name in stats:
            stats[name].append(out[name][settled])
    gammas = {f"gamma{i}": design_threshold_blocks(stats[f"g{i}"], p_hour, 0.1).gamma
              for i in (1, 2, 3)}
    return free.replace(**gammas)


def describe_fault(fault: str, magnitude: float, rate: float, onset: float) -> str:
    """The synthetic pitot fault in words, e.g. ``pitot step fault +8 m/s at 400 s``."""
    if fault == "none":
        return "no fault"
    if fault == "ramp":
        return (f"pitot ramp fault to {magnitude:+g} m/s at {rate:g} m/s^2 from "
                f"{onset:g} s")
    return f"pitot step fault {magnitude:+g} m/s at {onset:g} s"


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.cli import UserError

    if args.duration < MIN_DURATION_S:
        raise UserError(f"--duration: must be at least {MIN_DURATION_S:g} s, got "
                        f"{args.duration:g}")
    if args.fault == "ramp" and args.rate == 0.0:
        raise UserError("--rate: a ramp fault needs a slope s_r != 0 [m/s^2]")
    if args.fault != "none" and not args.onset < args.duration:
        raise UserError(f"--onset: the fault onset ({args.onset:g} s) must be before the "
                        f"end of the flight (--duration {args.duration:g} s)")
    try:
        config = DiagnoserConfig.from_toml(args.config) if args.config else DiagnoserConfig()
    except ValueError as exc:
        raise UserError(f"--config {exc}") from None
    start = time.perf_counter()
    if not args.config:
        config = calibrate(config, seeds=(101, 102, 103), duration=1200.0, p_hour=0.003)
        print("thresholds from 3 fault-free synthetic flights (1 h), 0.003 false alarms/h "
              "(the synthetic noise is white: no prewhitening):")
        print(f"  gamma1 = {config.gamma1:.4g}, gamma2 = {config.gamma2:.4g}, "
              f"gamma3 = {config.gamma3:.4g}")
    trace = synthetic_flight(duration=args.duration, seed=args.seed, fault=args.fault,
                             onset=args.onset, magnitude=args.magnitude, rate=args.rate,
                             config=config)
    out = Diagnoser(config).run(trace, dt=0.1)
    elapsed = time.perf_counter() - start
    fault = describe_fault(args.fault, args.magnitude, args.rate, args.onset)
    print(f"synthetic flight: {args.duration:g} s, {fault} (seed {args.seed})")
    for line in summarize(out, args.onset if args.fault != "none" else None):
        print("  " + line)
    print(f"  (calibration and diagnosis took {elapsed:.1f} s)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from airspeed_fdi.cli import finite, non_negative, positive

    p = subparsers.add_parser("demo", help="diagnose a synthetic trace with a pitot fault",
                              description="Diagnose a synthetic flight with a pitot fault "
                              "(step (45) or ramp (46)) and print what the diagnoser found.")
    p.add_argument("--fault", choices=("none", "step", "ramp"), default="step",
                   help="pitot fault kind (default step)")
    p.add_argument("--magnitude", type=finite, default=8.0,
                   help="fault size A [m/s] (default 8)")
    p.add_argument("--rate", type=finite, default=0.5,
                   help="ramp slope s_r [m/s^2] (default 0.5)")
    p.add_argument("--onset", type=non_negative, default=400.0,
                   help="fault onset T_f [s] (default 400)")
    p.add_argument("--duration", type=positive, default=700.0,
                   help="flight length [s] (default 700)")
    p.add_argument("--seed", type=int, default=1, help="noise seed (default 1)")
    p.add_argument("--config", help="DiagnoserConfig TOML (default: calibrate on synthetic "
                   "fault-free flights first)")
    p.set_defaults(func=run)
