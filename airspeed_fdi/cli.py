"""The ``airspeed-fdi`` command line: one sub-command per capability.

Each sub-command lives in its own module, imported only when that command is run (so that
``airspeed-fdi check`` does not pay for importing Dask).  A command module provides
``register(subparsers)``, which adds its parser(s) and sets ``func`` (a callable taking the
parsed ``argparse.Namespace`` and returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: sub-command -> (module that registers it, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("airspeed_fdi.demo", "run the diagnoser on a synthetic trace and print what it found"),
    "simulate": ("airspeed_fdi.plant.cli", "simulate one flight from a scenario TOML"),
    "cosim": ("airspeed_fdi.cosim.cli", "co-simulate the two FMUs on a scenario TOML"),
    "check": ("airspeed_fdi.check", "check an FMU against a reference trace"),
    "calibrate": ("airspeed_fdi.campaign.cli", "calibrate GLRT thresholds on fault-free flights"),
    "evaluate": ("airspeed_fdi.campaign.cli", "evaluate detection against baselines"),
    "replay": ("airspeed_fdi.logs.cli", "replay a flight log through the diagnoser"),
    "fit": ("airspeed_fdi.identify.cli", "fit a configuration for your aircraft from its logs"),
}


class UserError(Exception):
    """An error caused by the user's input: printed as one line, exit code 2, no traceback."""


def _parser(command: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="airspeed-fdi",
        description="Airspeed-sensor fault diagnosis for small fixed-wing UAVs.",
        epilog="commands:\n"
        + "\n".join(f"  {name:<10} {help_}" for name, (_, help_) in COMMANDS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    if command in COMMANDS:
        module = importlib.import_module(COMMANDS[command][0])
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``airspeed-fdi``; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv else None
    parser = _parser(command)
    if command is not None and command not in COMMANDS and not command.startswith("-"):
        parser.error(f"unknown command {command!r}; choose from {', '.join(COMMANDS)}")
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"airspeed-fdi {command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
