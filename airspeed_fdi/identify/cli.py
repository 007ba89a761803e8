"""``airspeed-fdi fit LOG...`` and ``airspeed-fdi calibrate --logs LOG...``.

``fit`` writes the aircraft's configuration (``[diagnoser]`` TOML, what ``replay``,
``calibrate``, ``build_fmu.py --config`` and the FMU read) and a fit report beside it;
``calibrate --logs`` (registered by :mod:`airspeed_fdi.campaign.cli`, which runs the simulator
campaign when ``--logs`` is absent) writes the calibrated TOML, its report and figures.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

from airspeed_fdi.logs.cli import add_table_options


def add_log_options(p: argparse.ArgumentParser, calibrate: bool = False) -> None:
    """Options shared by ``fit`` and ``calibrate --logs`` for reading logs (``calibrate``:
    also the block length of the threshold design)."""
    from airspeed_fdi.cli import finite, positive

    if calibrate:
        from airspeed_fdi.identify.calibrate import BLOCK_S

        p.add_argument("--block", type=positive, default=BLOCK_S, metavar="S",
                       help=f"--logs: block length of the maxima [s] (default {BLOCK_S:g}; "
                       "shorter only for flights of a few minutes)")
        p.add_argument("--confidence", type=confidence, metavar="P", default=argparse.SUPPRESS,
                       help="--logs with a v2 configuration: each threshold is this quantile "
                       "of its bootstrap over flights (default 0.95, as the shipped Banshee "
                       "file), 'none' for the point estimate of its tail fit")
    p.add_argument("--start", type=finite, metavar="S",
                   help="use each log from this time [s] (unless it names LOG@START:STOP)")
    p.add_argument("--stop", type=finite, metavar="S", help="use each log up to this time [s]")
    add_table_options(p)


def confidence(text: str) -> float | None:
    """argparse type of ``--confidence``: a probability in (0, 1), or 'none'."""
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in (0, 1) or 'none', got "
                                         f"{text!r}")
    return value


#: ``calibrate`` options of the paper's Weibull design, refused with a v2 configuration
PAPER_ONLY = (("condition", "--condition"), ("alarm_rule", "--alarm-rule"))


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fit", help="fit a diagnoser configuration for your aircraft from fault-free logs",
        description="Identify the aircraft's thrust map, drag, throttle map, pitot noise and "
                    "residual prewhitening (and, for a diagnoser v2 base, the detectors' "
                    "scales, gust reference and clog ratio) from fault-free flight logs (any "
                    "format replay reads) and write its [diagnoser] TOML plus a fit report.",
        epilog="logs: LOG or LOG@START:STOP (seconds). Then: airspeed-fdi calibrate --logs "
               "... --config OUT --false-alarm-rate R --out DIR (docs/your-aircraft.md)")
    p.add_argument("logs", nargs="+", metavar="LOG", help="fault-free flight log(s)")
    p.add_argument("--out", type=Path, required=True, metavar="TOML",
                   help="the aircraft configuration to write, e.g. aircraft.toml")
    from airspeed_fdi.cli import key_value

    p.add_argument("--known", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   type=key_value,
                   help="data-sheet values: any DiagnoserConfig field (mass=2.9 "
                   "wing_area=0.55 prop_diameter=0.28 ...) or prop_pitch=METRES")
    p.add_argument("--base", type=Path, metavar="TOML",
                   help="configuration whose other fields are kept and whose design is "
                   "fitted: models/diagnoser_banshee.toml (the shipped diagnoser v2) or "
                   "models/presets/paper_banshee.toml (default: the library's, the paper's "
                   "scheme)")
    add_log_options(p)
    p.add_argument("--no-plot", action="store_true", help="do not draw the fit figure")
    p.set_defaults(func=run_fit)


def _user_error(message: str) -> Exception:
    from airspeed_fdi.cli import UserError

    return UserError(message)


def _columns(args: argparse.Namespace) -> dict | None:
    from airspeed_fdi.logs.cli import _columns as replay_columns

    return replay_columns(args)


def read_flights(args: argparse.Namespace, logs: list[str], config: Any,
                 keep_fallback: bool) -> tuple[list[dict], list[str], list[str]]:
    """(telemetries, names, reader warnings) of the logs; UserError names the bad input."""
    from airspeed_fdi.identify.logs import parse_segment, read_segment
    from airspeed_fdi.logs.table import LogError

    tels, names, notes = [], [], []
    if args.start is not None and args.stop is not None and not args.stop > args.start:
        raise _user_error(f"--stop {args.stop:g} must be after --start {args.start:g}")
    try:
        columns = _columns(args)
        for text in logs:
            seg = parse_segment(text, args.start, args.stop)
            tel, w = read_segment(seg, config, format=args.format, rate_hz=args.rate,
                                  columns=columns, keep_fallback=keep_fallback)
            tels.append(tel)
            names.append(seg.label)
            notes += w
    except (LogError, ValueError) as exc:
        raise _user_error(str(exc).splitlines()[0]) from None
    return tels, names, notes


def _load_config(path: Path | None, option: str) -> Any:
    from airspeed_fdi.config import DiagnoserConfig

    if path is None:
        return DiagnoserConfig()
    try:
        return DiagnoserConfig.from_toml(path)
    except ValueError as exc:
        raise _user_error(f"{option} {exc}") from None


def _comment(text: str) -> str:
    return "".join(f"# {line}\n" for line in text.splitlines())


def run_fit(args: argparse.Namespace) -> int:
    from airspeed_fdi.identify import fit_config_report
    from airspeed_fdi.identify.report import plot_fit

    base = _load_config(args.base, "--base")
    known = dict(args.known)
    tels, names, notes = read_flights(args, args.logs, base, keep_fallback=False)
    for line in notes:
        print(f"log: {line}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cfg, report = fit_config_report(tels, base, names=names, dt=1.0 / args.rate,
                                            **known)
    except ValueError as exc:
        raise _user_error(str(exc)) from None
    text = report.text()
    print(text)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ("Aircraft configuration fitted by `airspeed-fdi fit` from fault-free logs:\n"
              + "\n".join(names) + "\n\n" + text + "\n\nThresholds are not calibrated yet: "
              "run `airspeed-fdi calibrate --logs ... --config` on it.")
    import tomli_w

    out.write_text(_comment(header) + tomli_w.dumps({"diagnoser": cfg.to_dict()}))
    stem = out.with_suffix("")
    Path(f"{stem}_fit.json").write_text(json.dumps(report.to_dict(), indent=2, default=float))
    print(f"wrote {out}, {stem}_fit.json")
    if not args.no_plot and report.balance is not None:
        print(f"wrote {plot_fit(report, Path(f'{stem}_fit.png'))}")
    return 0


def run_calibrate_logs(args: argparse.Namespace) -> int:
    """``airspeed-fdi calibrate --logs``: thresholds from fault-free logs of your aircraft."""
    from airspeed_fdi.identify import calibrate_config_report
    from airspeed_fdi.identify.report import write_calibration

    if args.config is None:
        raise _user_error("--logs: needs --config, the aircraft TOML (from `airspeed-fdi fit`)")
    if args.false_alarm_rate is None:
        raise _user_error("--logs: needs --false-alarm-rate R (false alarms per flight hour)")
    config = _load_config(args.config, "--config")
    extra = _design_options(args, config)
    tels, names, notes = read_flights(args, args.logs, config, keep_fallback=True)
    for line in notes:
        print(f"log: {line}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cfg, report = calibrate_config_report(config, tels, args.false_alarm_rate,
                                                  dt=1.0 / args.rate, block_s=args.block,
                                                  names=names, **extra)
    except ValueError as exc:
        raise _user_error(str(exc)) from None
    print(report.text())
    paths = write_calibration(report, args.out, source=args.config)
    for kind, path in paths.items():
        print(f"wrote {kind}: {path}")
    return 0


def _design_options(args: argparse.Namespace, config: Any) -> dict[str, Any]:
    """The design's own options (v2: ``--confidence``); UserError for an option of the
    other design."""
    given = hasattr(args, "confidence")  # default SUPPRESS: absent unless given
    if config.detection == "v2":
        for key, flag in PAPER_ONLY:
            if getattr(args, key, None) is not None:
                raise _user_error(f"{flag}: applies to the paper's scheme (detection = "
                                  f"'paper'); {args.config} is a diagnoser v2 configuration, "
                                  "calibrated per detector by the tail design")
        if getattr(args, "design", None) not in (None, "tail"):
            raise _user_error(f"--design {args.design}: {args.config} is a diagnoser v2 "
                              "configuration, always calibrated by the tail design")
        return {"threshold_confidence": args.confidence} if given else {}
    if given:
        raise _user_error(f"--confidence: applies to a diagnoser v2 configuration "
                          f"(detection = 'v2'); {args.config} has detection = "
                          f"{config.detection!r}, whose gamma_i the Weibull law (44) designs")
    return {}
