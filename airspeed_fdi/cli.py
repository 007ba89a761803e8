"""The ``airspeed-fdi`` command line: one sub-command per capability.

Each sub-command lives in its own module, imported only when that command is run (so that
``airspeed-fdi check`` does not pay for importing Dask).  A command module provides
``register(subparsers)``, which adds its parser(s) and sets ``func`` (a callable taking the
parsed ``argparse.Namespace`` and returning an exit code).

Exit codes: 0 success, 1 a negative result (a failed check, a failed task), 2 a user error
(bad argument, unreadable or invalid input file), printed as one line naming the argument,
field or file and what is allowed, without a traceback.  The argument types below
(:func:`positive`, :func:`non_negative`, ...) make argparse say so for numbers.
"""

from __future__ import annotations

import argparse
import importlib
import math
import re
import sys
import tomllib
from collections.abc import Callable
from typing import Any, NoReturn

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
    "monitor": ("airspeed_fdi.monitor.cli", "diagnose a live MAVLink stream"),
}


class UserError(Exception):
    """An error caused by the user's input: printed as one line, exit code 2, no traceback."""


_ROLE = re.compile(r":[a-z]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`")  # :func:`name` -> name
_LITERAL = re.compile(r"``([^`]*)``")  # ``text`` -> text
_EMPHASIS = re.compile(r"\*\*([^*]+)\*\*")  # **text** -> text


def plain_text(text: str) -> str:
    """``text`` without reST markup (roles, literals, strong emphasis), for --help."""
    return _EMPHASIS.sub(r"\1", _LITERAL.sub(r"\1", _ROLE.sub(r"\1", text)))


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (``prog: error: message (see --help)``),
    exit code 2, instead of the usage block followed by the message, and whose help is
    plain text (the descriptions come from reST docstrings)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def format_help(self) -> str:
        return plain_text(super().format_help())


def key_value(text: str) -> tuple[str, Any]:
    """argparse type of ``KEY=VALUE``: the value read as a TOML literal (``8``, ``1.5``,
    ``true``, ``"text"``); a bare word stays a string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE")
    try:
        return key.strip(), tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return key.strip(), raw


def _number(kind: type, test: Callable[[float], bool], allowed: str) -> Callable[[str], Any]:
    def convert(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}") from None
        if not (math.isfinite(value) and test(value)):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        return value
    convert.__name__ = allowed  # argparse names the type in some messages
    return convert


#: argparse types: finite numbers with a sign constraint (message names what is allowed)
positive = _number(float, lambda v: v > 0, "a number > 0")
non_negative = _number(float, lambda v: v >= 0, "a number >= 0")
positive_int = _number(int, lambda v: v > 0, "an integer > 0")
non_negative_int = _number(int, lambda v: v >= 0, "an integer >= 0")
finite = _number(float, lambda v: True, "a finite number")


def _parser(command: str | None) -> argparse.ArgumentParser:
    from airspeed_fdi import __version__

    parser = Parser(
        prog="airspeed-fdi",
        description="Airspeed-sensor fault diagnosis for small fixed-wing UAVs.",
        epilog="commands:\n"
        + "\n".join(f"  {name:<10} {help_}" for name, (_, help_) in COMMANDS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"airspeed-fdi {__version__}")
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
    try:
        if command is not None and command not in COMMANDS and not command.startswith("-"):
            parser.error(f"unknown command {command!r}; choose from {', '.join(COMMANDS)}")
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or an argument error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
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
