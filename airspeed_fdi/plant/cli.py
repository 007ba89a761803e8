"""``airspeed-fdi simulate SCENARIO.toml --out DIR [--plot]``: one flight to CSV (and PNG)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from airspeed_fdi.cli import key_value, positive

    p = subparsers.add_parser("simulate", help="simulate one flight from a scenario TOML",
                              description="Simulate one flight of the Banshee model and write "
                              "telemetry.csv (the diagnoser's inputs) and truth.csv.")
    p.add_argument("scenario", type=Path, help="scenario TOML (e.g. models/scenarios/*.toml)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--plot", action="store_true", help="also write flight.png")
    p.add_argument("--seed", type=int, default=None, help="override [flight] seed")
    p.add_argument("--duration", type=positive, default=None,
                   help="override [flight] duration_s [s]")
    p.add_argument("--set", dest="overrides", type=key_value, action="append", default=[],
                   metavar="TABLE.FIELD=VALUE",
                   help="scenario override, e.g. fault.onset_s=100 (repeatable)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.cli import UserError
    from airspeed_fdi.plant import load_scenario, simulate_flight

    overrides: dict[str, object] = dict(args.overrides)
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.duration is not None:
        overrides["duration_s"] = args.duration
    try:
        scenario = load_scenario(args.scenario)
        if overrides:
            scenario = scenario.with_overrides(overrides, source=str(args.scenario))
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    flight = simulate_flight(scenario)
    try:
        tel_path, truth_path = flight.to_csv(args.out)
    except OSError as exc:
        raise UserError(f"{args.out}: cannot write output: {exc}") from exc
    summary = {"scenario": scenario.name, "source": str(args.scenario),
               "duration_s": flight.duration, "samples": len(flight.telemetry["time"]),
               "loss_of_control_time": flight.loss_of_control_time,
               "loss_of_control_reason": flight.loss_of_control_reason,
               "seed": scenario.flight.seed, "backend": flight.info["backend"]}
    (Path(args.out) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"{scenario.name}: {flight.duration:.1f} s simulated -> {tel_path}, {truth_path}")
    if flight.loss_of_control_time is not None:
        print(f"  loss of control at {flight.loss_of_control_time:.1f} s "
              f"({flight.loss_of_control_reason})")
    if args.plot:
        from airspeed_fdi.plant.plot import plot_flight

        print(f"  figure: {plot_flight(flight, Path(args.out) / 'flight.png')}")
    return 0
