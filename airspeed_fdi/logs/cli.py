"""``airspeed-fdi replay LOG``: read a flight log, optionally inject a pitot fault, diagnose,
write the result CSV, the figure and the summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from airspeed_fdi.cli import finite

    p = subparsers.add_parser(
        "replay", help="replay a flight log through the diagnoser",
        description="Read a PX4 ULog, ArduPilot DataFlash .bin, MAVLink .tlog or CSV log, "
                    "resample it causally, optionally add a pitot fault to the logged "
                    "airspeed ((45) step, (46) ramp, or a clog), run the diagnoser and "
                    "write <out>/<log>_replay[_<fault>].csv, .png and _summary.json/.txt.",
        epilog="fault specs: step:8@600 (8 m/s from 600 s), ramp:5,0.35@600 (to 5 m/s at "
               "0.35 m/s^2), clog@600 or clog:20@600 (blocked pitot, tau 20 s)")
    p.add_argument("log", type=Path, help="the flight log")
    p.add_argument("--inject", metavar="SPEC", help="pitot fault to add (see below)")
    p.add_argument("--config", type=Path, metavar="TOML",
                   help="diagnoser configuration ([diagnoser] table; default the library's, the "
                        "paper's scheme and thresholds: calibrate for your aircraft, "
                        "docs/your-aircraft.md)")
    p.add_argument("--out", type=Path, default=Path("out/replay"), metavar="DIR",
                   help="output directory (default out/replay)")
    p.add_argument("--via-fmu", action="store_true",
                   help="run the diagnoser FMU through fmpy instead of the library")
    p.add_argument("--fmu", type=Path, default=None, metavar="PATH",
                   help="the FMU for --via-fmu (default build/fmus/AirspeedDiagnoser.fmu)")
    add_table_options(p)
    p.add_argument("--nprop-fit", metavar="START:STOP",
                   help="fault-free stretch [s] for the throttle -> n_prop fallback")
    p.add_argument("--start", type=finite, metavar="S", help="replay from this time [s]")
    p.add_argument("--stop", type=finite, metavar="S", help="replay up to this time [s]")
    p.add_argument("--no-plot", action="store_true", help="do not draw the figure")
    p.set_defaults(func=run)


def add_table_options(p: argparse.ArgumentParser) -> None:
    """The options that say how a log becomes a telemetry table (format, rate, CSV column
    mapping), shared by ``replay``, ``fit`` and ``calibrate --logs``."""
    from airspeed_fdi.cli import positive

    p.add_argument("--format", choices=("ulog", "dataflash", "tlog", "csv"),
                   help="log format (default: detected from the content)")
    p.add_argument("--rate", type=positive, default=10.0, metavar="HZ",
                   help="rate of the resampled table (default 10 Hz)")
    p.add_argument("--columns", type=Path, metavar="TOML",
                   help="CSV column mapping ([columns] signal = 'column:unit')")
    p.add_argument("--column", action="append", default=[], metavar="SIGNAL=COLUMN[:UNIT]",
                   help="one CSV column mapping entry, e.g. v_pitot=ias:knots; overrides "
                        "only that signal (repeatable)")


def parse_window(text: str) -> tuple[float, float]:
    """``--nprop-fit START:STOP`` [s] as (start, stop); ValueError naming the option."""
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise ValueError(f"--nprop-fit {text!r}: expected START:STOP in seconds") from None
    if not b > a:
        raise ValueError(f"--nprop-fit {text!r}: STOP must be after START")
    return a, b


def _columns(args: argparse.Namespace) -> dict | None:
    from airspeed_fdi.logs.csvlog import load_mapping, parse_mapping

    mapping: dict = {}
    if args.columns:
        mapping.update(load_mapping(args.columns))
    entries = {}
    for entry in args.column:
        signal, sep, spec = entry.partition("=")
        if not sep or not spec:
            raise ValueError(f"--column {entry!r}: expected SIGNAL=COLUMN[:UNIT]")
        entries[signal.strip()] = spec.strip()
    mapping.update(parse_mapping(entries, source="--column"))
    return mapping or None


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.cli import UserError
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.logs.fmu import FmuUnavailable
    from airspeed_fdi.logs.inject import parse_fault
    from airspeed_fdi.logs.reader import read_log
    from airspeed_fdi.logs.replay import ReplayError, replay, summary_text, write_result
    from airspeed_fdi.logs.table import LogError

    if args.start is not None and args.stop is not None and not args.stop > args.start:
        raise UserError(f"--stop ({args.stop:g} s) must be after --start ({args.start:g} s)")
    try:
        config = DiagnoserConfig.from_toml(args.config) if args.config else DiagnoserConfig()
        fault = parse_fault(args.inject) if args.inject else None
        fit = parse_window(args.nprop_fit) if args.nprop_fit else None
        columns = _columns(args)
        log = read_log(args.log, format=args.format, rate_hz=args.rate, columns=columns,
                       config=config, fit_window=fit)
    except LogError as exc:
        raise UserError(str(exc)) from None
    except ValueError as exc:  # config, fault spec, mapping, rate: messages name the input
        raise UserError(str(exc)) from None
    print(log.report.text())
    if args.start is not None or args.stop is not None:
        log = log.window(args.start, args.stop)
        if len(log) < 2:
            raise UserError(f"--start/--stop leave {len(log)} samples of {args.log}")
    stem = f"{args.log.stem}_replay" + (f"_{fault.slug}" if fault else "")
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        result = replay(log, config, fault, via_fmu=args.via_fmu, fmu_path=args.fmu,
                        input_csv=args.out / f"{stem}_fmu_in.csv" if args.via_fmu else None)
    except (ReplayError, FmuUnavailable) as exc:
        raise UserError(str(exc)) from None
    paths = write_result(result, args.out, stem, plot=not args.no_plot)
    print(f"diagnosis ({result.summary['engine']}):")
    print("\n".join("  " + line for line in summary_text(result.summary).splitlines()))
    for kind, path in paths.items():
        print(f"  wrote {kind}: {path}")
    sys.stdout.flush()
    return 0
