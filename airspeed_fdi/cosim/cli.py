"""``airspeed-fdi cosim SCENARIO.toml --out DIR``: the two FMUs co-simulated on a scenario.

Writes ``DIR/cosim.csv`` (every output of both FMUs at every communication point),
``DIR/cosim.png`` (the paper's Figs. 13-15 style) and ``DIR/summary.txt`` (first alarm,
delay after onset, fault code, time left before loss of control), and prints the summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from airspeed_fdi.cli import UserError, key_value, positive

DEFAULT_FMUS = Path("build") / "fmus"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "cosim", help="co-simulate the two FMUs on a scenario TOML",
        description=__doc__.split("\n\n")[0] + "  Build the FMUs first: python build_fmu.py")
    p.add_argument("scenario", type=Path, help="scenario TOML (models/scenarios/*.toml)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--fmus", type=Path, default=DEFAULT_FMUS,
                   help="folder with AirframeSim.fmu and AirspeedDiagnoser.fmu "
                        "(default build/fmus)")
    p.add_argument("--feedback", action="store_true",
                   help="close the loop: the alarm releases the autopilot's speed hold "
                        "(diagnoser.alarm -> not airframe.speed_hold_enable)")
    p.add_argument("--set", dest="overrides", type=key_value, action="append", default=[],
                   metavar="TABLE.FIELD=VALUE",
                   help="scenario override, e.g. fault.onset_s=900 (repeatable)")
    p.add_argument("--duration", type=positive, default=None, metavar="S",
                   help="override the scenario's [flight] duration_s [s]")
    p.add_argument("--diagnoser", type=Path, default=None, metavar="CONFIG.toml",
                   help="diagnoser configuration ([diagnoser] table); default the FMU's "
                        "start values (build_fmu.py --config; shipped: "
                        "models/diagnoser_banshee.toml)")
    p.add_argument("--param", dest="params", type=key_value, action="append", default=[],
                   metavar="NAME=VALUE", help="diagnoser parameter, e.g. gamma1=2000")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.cosim.fmu import FmuError
    from airspeed_fdi.cosim.plot import plot_cosim
    from airspeed_fdi.cosim.scenario import fmu_start_config, load_setup
    from airspeed_fdi.cosim.summary import format_summary, summarize
    from airspeed_fdi.cosim.system import DIAGNOSER, FMU_FILES, system_master

    if not args.scenario.is_file():
        raise UserError(f"{args.scenario}: no such scenario file")
    try:
        config = DiagnoserConfig.from_toml(args.diagnoser) if args.diagnoser else None
        if args.params:  # on top of --diagnoser, else of the FMU's start values
            base = config if config is not None else fmu_start_config(
                Path(args.fmus) / FMU_FILES[DIAGNOSER])
            config = DiagnoserConfig.from_dict({**base.to_dict(), **dict(args.params)},
                                               source="--param")
        overrides = dict(args.overrides)
        if args.duration is not None:
            overrides["duration_s"] = args.duration
        setup = load_setup(args.scenario, overrides, config)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    try:
        master = system_master(args.fmus, feedback=args.feedback, step_size=setup.step_size)
    except FileNotFoundError as exc:
        raise UserError(f"{exc}") from None
    print(f"co-simulating {setup.scenario.name}: {setup.stop_time:g} s at "
          f"{setup.step_size:g} s, FMUs from {args.fmus}"
          + (", alarm -> speed hold released" if args.feedback else ""), flush=True)
    try:
        result = master.run(setup.stop_time, {"airframe": setup.airframe,
                                              "diagnoser": setup.diagnoser})
    except FmuError as exc:
        print(f"airspeed-fdi cosim: the co-simulation stopped: {exc}", file=sys.stderr)
        return 1
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    columns = result.columns()
    csv_path = result.to_csv(out / "cosim.csv")
    if config is None:  # what the FMU ran: its start values
        config = fmu_start_config(Path(args.fmus) / FMU_FILES[DIAGNOSER])
    png = plot_cosim(columns, out / "cosim.png", title=setup.scenario.name,
                     gammas=(config.gamma1, config.gamma2, config.gamma3),
                     hold_fraction=config.hold_fraction, alarm_rule=config.alarm_rule)
    summary = summarize(columns)
    text = format_summary(summary, f"{setup.scenario.name} ({args.scenario}), "
                                   f"{len(result.time) - 1} steps in "
                                   f"{sum(result.timing.values()):.1f} s")
    (out / "summary.txt").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
    print(text)
    print(f"wrote {csv_path}, {png}, {out / 'summary.txt'}")
    return 0
