"""``airspeed-fdi monitor CONNECTION``: diagnose a live MAVLink stream.

Reads the vehicle's telemetry from a pymavlink connection, resamples it causally to the
diagnoser's rate, diagnoses each row, shows a live view (or event lines with ``--no-ui`` or
when stdout is not a terminal), writes the replay CSV with ``--log``, runs ``--on-alarm`` on
each alarm.  Ctrl-C (or SIGTERM) stops it; the log is flushed and closed and a summary
printed.  Exit code 0, 2 for a user error (one line).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from airspeed_fdi.logs.cli import parse_window


def register(subparsers: argparse._SubParsersAction) -> None:
    from airspeed_fdi.cli import positive, positive_int

    p = subparsers.add_parser(
        "monitor", help="diagnose a live MAVLink stream",
        description="Diagnose the airspeed sensor live from a MAVLink stream (VFR_HUD, "
                    "GPS_RAW_INT or GLOBAL_POSITION_INT, ATTITUDE, RPM or ESC_TELEMETRY_1_TO_4 "
                    "else a throttle map, SCALED_PRESSURE, AOA_SSA), with a live view, the "
                    "replay CSV and an alarm hook.",
        epilog="connections: udpin:0.0.0.0:14550 (listen), udpout:HOST:PORT, tcp:HOST:5760, "
               "tcpin:0.0.0.0:5760, /dev/ttyUSB0 (with --baud).  --on-alarm gets "
               "AIRSPEED_FDI_ALARM_TIME, _FAULT_CODE, _FAULT, _R1.._R3, _G1.._G3, _WALL_TIME "
               "in its environment; the command is never given telemetry text.")
    p.add_argument("connection", help="pymavlink connection string or serial device")
    p.add_argument("--config", type=Path, metavar="TOML",
                   help="diagnoser configuration ([diagnoser] table, e.g. from fit/calibrate; "
                        "default the library's, the paper's scheme and thresholds)")
    p.add_argument("--log", type=Path, metavar="CSV",
                   help="write the diagnosis as CSV (replay's columns + link_ok, stale, "
                        "wall_time) and <CSV stem>_summary.json")
    p.add_argument("--on-alarm", metavar="CMD",
                   help="command run once per alarm (no shell; alarm facts in environment "
                        "variables)")
    p.add_argument("--signing-key", metavar="KEY",
                   help="require MAVLink 2 signing: 64 hex digits, a passphrase, or @FILE "
                        "(default: AIRSPEED_FDI_SIGNING_KEY if set)")
    p.add_argument("--sysid", type=positive_int, metavar="N",
                   help="follow this system id (default: the first sending telemetry)")
    p.add_argument("--baud", type=positive_int, default=57600,
                   help="serial baud rate (default 57600)")
    p.add_argument("--rate", type=positive, default=10.0, metavar="HZ",
                   help="diagnoser rate (default 10 Hz)")
    p.add_argument("--nprop-fit", metavar="START:STOP",
                   help="without rpm: fit the throttle -> n_prop map on this stretch [s] "
                        "(default 0:120), taken as fault free")
    p.add_argument("--nprop-map", metavar="C0,C1,C2",
                   help="without rpm: n_prop = C0 + C1 d + C2 d^2 [rev/s] of throttle d")
    p.add_argument("--stale", type=positive, default=2.0, metavar="S",
                   help="flag the link after this long without data (default 2 s)")
    p.add_argument("--no-ui", action="store_true",
                   help="no live view: print events as lines (automatic without a terminal)")
    p.add_argument("--duration", type=positive, metavar="S", help="stop after S seconds")
    p.add_argument("--max-idle", type=positive, metavar="S",
                   help="stop after S seconds without any message (once data came)")
    p.set_defaults(func=run)


def _map(text: str):
    from airspeed_fdi.logs.nprop_fallback import ThrottleMap

    try:
        c0, c1, c2 = (float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--nprop-map {text!r}: expected three numbers C0,C1,C2") from None
    nan = float("nan")
    return ThrottleMap(c0, c1, c2, nan, nan, 0, nan)


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.cli import UserError
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.monitor.alarm import AlarmHook
    from airspeed_fdi.monitor.link import Link, environment_key, signing_key
    from airspeed_fdi.monitor.session import Monitor, summary_text
    from airspeed_fdi.monitor.view import EventPrinter, TerminalView

    try:  # every user error is a ValueError naming the option, file or connection
        config = DiagnoserConfig.from_toml(args.config) if args.config else DiagnoserConfig()
        window = parse_window(args.nprop_fit) if args.nprop_fit else None
        fmap = _map(args.nprop_map) if args.nprop_map else None
        hook = AlarmHook(args.on_alarm) if args.on_alarm else None
        key_text = args.signing_key or environment_key()
        key = signing_key(key_text) if key_text else None
        if args.log is not None and not args.log.parent.exists():
            raise ValueError(f"--log {args.log}: directory {args.log.parent} does not exist")
        link = Link(args.connection, baud=args.baud, key=key, sysid=args.sysid)
        monitor = Monitor(link, config, rate_hz=args.rate, log_path=args.log, hook=hook,
                          nprop_window=window, nprop_map=fmap, stale_s=args.stale)
    except OSError as exc:
        raise UserError(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": ")) \
            from None
    except ValueError as exc:
        raise UserError(str(exc)) from None

    def terminate(signum, frame):  # SIGTERM: stop like Ctrl-C, keeping the log
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    headless = args.no_ui or not sys.stdout.isatty()
    view = EventPrinter() if headless else TerminalView()
    try:
        with view:
            summary = monitor.run(duration=args.duration, max_idle=args.max_idle, view=view)
    except KeyboardInterrupt:  # a second Ctrl-C while closing
        summary = monitor.close()
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(summary_text(summary))
    sys.stdout.flush()
    return 0
