"""``airspeed-fdi calibrate`` and ``airspeed-fdi evaluate``.

Both build a list of flight tasks, run the unfinished ones on Dask (results in
``OUT/batches/``, so the same command resumes a killed campaign), then analyse every result and
write their figures into ``OUT``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.decision import ALARM_RULES


def _error(message: str) -> Exception:
    from airspeed_fdi.cli import UserError

    return UserError(message)


def _common(p: argparse.ArgumentParser) -> None:
    from airspeed_fdi.cli import non_negative_int

    p.add_argument("--out", required=True, type=Path, help="output directory (resumable)")
    p.add_argument("--campaign", type=Path, help="campaign TOML (models/campaigns/*.toml)")
    p.add_argument("--workers", type=non_negative_int, default=2,
                   help="local Dask worker processes; 0 = run in this process (default 2)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--backend", choices=("plant", "synthetic"), help="flight source")
    p.add_argument("--turbulence", help="comma-separated turbulence levels")
    p.add_argument("--via-fmu-sample", type=non_negative_int, default=0, metavar="K",
                   help="also run K tasks through the diagnoser FMU and compare")
    p.add_argument("--fmu", type=Path, help="diagnoser FMU (default build/fmus/"
                   "AirspeedDiagnoser.fmu)")
    p.add_argument("--batch-hours", type=float, metavar="H",
                   help="flight hours per Dask task (default: the hours left / (2 x "
                   "workers), 1 to 5)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _config(path: Path | None) -> Any:
    from airspeed_fdi.config import DiagnoserConfig

    if path is None:
        return DiagnoserConfig()
    try:
        return DiagnoserConfig.from_toml(path)
    except ValueError as exc:
        raise _error(str(exc)) from exc


def _scheme_path(path: str, campaign: Path | None) -> Path:
    """A scheme's TOML: as given if it exists (absolute or from the current directory),
    else relative to the repository that holds the campaign file (or this package)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    roots = [Path(__file__).resolve().parents[2]]
    if campaign is not None:
        roots.insert(0, Path(campaign).resolve().parents[2])
    for root in roots:
        if (root / p).exists():
            return root / p
    raise _error(f"schemes: {path}: no such diagnoser TOML (looked in the current "
                 f"directory and {', '.join(str(r) for r in roots)})")


def _spec(kind: str, args: argparse.Namespace, overrides: dict[str, Any]) -> Any:
    from airspeed_fdi.campaign.spec import load_spec

    overrides = {"backend": args.backend, "turbulence": args.turbulence, **overrides}
    try:
        return load_spec(kind, args.campaign, overrides)
    except ValueError as exc:
        raise _error(str(exc)) from exc


def _check(tasks: list[FlightTask]) -> None:
    """Build every distinct scenario once before flying: unknown keys fail here."""
    from airspeed_fdi.campaign.backend import check_task

    seen = set()
    for task in tasks:
        key = (task.kind, task.backend, task.extra)
        if key in seen:
            continue
        seen.add(key)
        try:
            check_task(task)
        except (ValueError, KeyError, TypeError, FileNotFoundError) as exc:
            raise _error(f"scenario {task.scenario!r}: {exc}") from exc


def _run(tasks: list[FlightTask], args: argparse.Namespace) -> list[dict[str, Any]]:
    from airspeed_fdi.campaign.engine import run_campaign
    from airspeed_fdi.campaign.runner import run_task

    _check(tasks)
    if args.batch_hours is not None and not args.batch_hours > 0.0:
        raise _error(f"--batch-hours {args.batch_hours:g}: must be > 0 flight hours")
    run = run_campaign(tasks, args.out, run_task, workers=args.workers,
                       scheduler=args.scheduler, progress=not args.no_progress,
                       batch_hours=args.batch_hours)
    hours = sum(t.hours for t in tasks if t.task_id in run.computed)
    rate = hours / (run.wall_s / 60.0) if run.wall_s > 0 and hours else 0.0
    print(f"{len(tasks)} tasks: {len(run.computed)} run ({hours:.2f} flight hours in "
          f"{run.wall_s:.1f} s, {rate:.1f} fh/min), {len(run.skipped)} already done, "
          f"{len(run.failed)} failed, {len(run.corrupt)} corrupt files re-run")
    for task_id, line in run.failed.items():
        print(f"  failed {task_id}: {line} (details in {args.out}/errors/{task_id}.txt)",
              file=sys.stderr)
    args._failed = len(run.failed)
    return [run.results[t.task_id] for t in tasks if t.task_id in run.results]


def _fmu_lines(tasks: list[FlightTask], args: argparse.Namespace) -> list[str]:
    if not args.via_fmu_sample:
        return []
    from airspeed_fdi.campaign import fmu_check, report

    check = fmu_check.compare(fmu_check.pick_sample(tasks, args.via_fmu_sample),
                              args.fmu or fmu_check.DEFAULT_FMU)
    report.write_json(check, args.out / "fmu_check.json")
    return fmu_check.report_lines(check)


def run_calibrate(args: argparse.Namespace) -> int:
    if args.logs:  # thresholds from fault-free logs of your aircraft, not the simulator
        from airspeed_fdi.identify.cli import run_calibrate_logs

        return run_calibrate_logs(args)
    from airspeed_fdi.campaign import calibrate, plots, report
    from airspeed_fdi.campaign.spec import spec_dict

    spec = _spec("calibrate", args, {
        "wind_speeds": args.wind, "flights_per_condition": args.flights,
        "duration_s": args.duration, "false_alarm_per_hour": args.false_alarm_rate,
        "condition": args.condition, "alarm_rule": args.alarm_rule, "design": args.design})
    base = _config(args.config)
    try:
        tasks = calibrate.calibration_tasks(spec, base)
    except ValueError as exc:  # e.g. a flight shorter than the settling time
        raise _error(str(exc)) from exc
    results = _run(tasks, args)
    if calibrate.uses_tail(base, spec):
        return _calibrate_tail(results, spec, base, tasks, args)
    try:
        analysis = calibrate.analyse_calibration(results, spec)
    except ValueError as exc:
        raise _error(f"calibration: {exc}") from exc
    analysis["ci_level"] = spec.ci_level
    analysis["spec"] = spec_dict(spec)
    out = args.out
    toml_path = out / "thresholds.toml"
    toml_path.write_text(calibrate.thresholds_toml(base, analysis, spec))
    report.write_json(analysis, out / "calibration.json")
    plots.weibull_params(analysis, out / "fig10_weibull_params.png")
    samples = [calibrate.pooled_samples(results, i) for i in range(3)]
    plots.probability_plot(samples, analysis, out / "fig9_probability_plot.png")
    lines = report.calibration_report(analysis, out) + _fmu_lines(tasks, args)
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    g = analysis["gammas"]
    print(f"gamma1 = {g[0]:.4g}, gamma2 = {g[1]:.4g}, gamma3 = {g[2]:.4g} "
          f"({spec.condition} condition, {spec.false_alarm_per_hour:g}/h) -> {toml_path}")
    return 1 if args._failed else 0


def _calibrate_tail(results: list[dict[str, Any]], spec: Any, base: Any,
                    tasks: list[FlightTask], args: argparse.Namespace) -> int:
    """The tail design of ``calibrate`` (v2 configurations, or ``--design tail``)."""
    from airspeed_fdi.campaign import calibrate, plots, report
    from airspeed_fdi.campaign.spec import spec_dict

    try:
        analysis = calibrate.analyse_tail(results, spec)
        text = calibrate.tail_toml(base, analysis, spec)
    except ValueError as exc:
        raise _error(f"calibration: {exc}") from exc
    analysis["spec"] = spec_dict(spec)
    out = args.out
    toml_path = out / "thresholds.toml"
    toml_path.write_text(text)
    report.write_json(analysis, out / "calibration.json")
    plots.tail_fit(analysis, out / "tail_fit.png")
    lines = report.tail_report(analysis) + _fmu_lines(tasks, args)
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    for name, st in analysis["statistics"].items():
        lo, hi = st["ci95"]
        print(f"{name}: threshold {st['threshold']:.4g} [{lo:.4g}, {hi:.4g}] ({st['model']})")
    print(f"{analysis['false_alarm_per_hour']:g} false alarms/h over {analysis['detectors_n']}"
          f" detectors, {analysis['hours']:.1f} fault-free hours -> {toml_path}")
    return 1 if args._failed else 0


def run_evaluate(args: argparse.Namespace) -> int:
    from airspeed_fdi.campaign import evaluate, report
    from airspeed_fdi.campaign.spec import spec_dict
    from airspeed_fdi.config import DiagnoserConfig

    spec = _spec("evaluate", args, {
        "h0_flights_per_level": args.h0_flights, "h0_duration_s": args.h0_duration,
        "step_sizes": args.step_sizes, "ramp_sizes": args.ramp_sizes,
        "ramp_slopes": args.ramp_slopes, "seeds_per_size": args.seeds_per_size,
        "other_faults": args.faults, "flights_per_fault": args.flights_per_fault,
        "other_fault_duration_s": args.fault_duration, "roc_step": args.roc_step,
        "fault_turbulence": args.fault_turbulence})
    schemes: dict[str, Any] = {}
    if spec.schemes and args.scheme is None:  # the campaign file names its schemes
        for name, path in spec.schemes.items():
            schemes[name] = _config(_scheme_path(path, args.campaign))
        if args.config is not None:
            schemes["ours"] = _config(args.config)
    else:
        scheme = args.scheme or "both"
        if scheme in ("paper", "both"):
            schemes["paper"] = DiagnoserConfig()  # the paper as written: gamma 3000/100
        if scheme in ("ours", "both"):
            if args.config is None:
                raise _error(f"--scheme {scheme}: our scheme needs --config (the "
                             "thresholds.toml written by `airspeed-fdi calibrate`)")
            schemes["ours"] = _config(args.config)
    try:
        tasks = evaluate.evaluation_tasks(spec, schemes)
    except ValueError as exc:
        raise _error(str(exc)) from exc
    results = _run(tasks, args)
    if not results:
        raise _error("evaluate: no task finished; nothing to report")
    ev = evaluate.analyse_evaluation(results, schemes, spec)
    path = report.evaluation_report(ev, args.out, spec_dict(spec), _fmu_lines(tasks, args))
    for m, g in ev["goals"].items():
        print(report.goal_line(m, g))
    print(f"report: {path}")
    return 1 if args._failed else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` and ``evaluate`` sub-commands."""
    from airspeed_fdi.cli import positive, positive_int

    c = subparsers.add_parser("calibrate", help="GLRT thresholds from fault-free flights")
    _common(c)
    c.add_argument("--config", type=Path, help="base DiagnoserConfig TOML (default: paper's)")
    c.add_argument("--wind", help="comma-separated mean wind speeds [m/s]")
    c.add_argument("--flights", type=positive_int, help="flights per (turbulence, wind) condition")
    c.add_argument("--duration", type=positive, help="flight length [s]")
    c.add_argument("--false-alarm-rate", type=positive, help="false alarms per flight hour")
    c.add_argument("--condition", choices=("worst", "mean"), help="b_w of the worst flight "
                   "(paper) or the mean")
    c.add_argument("--alarm-rule", choices=ALARM_RULES,
                   help="alarm rule written with the thresholds")
    c.add_argument("--design", choices=("blocks", "samples", "tail"),
                   help="Weibull (44) on per-minute maxima of ln g (default, dependence-"
                   "robust), on every sample (the paper), or 'tail': GPD/Gumbel fit of the "
                   "upper tail of the 60-s block maxima (always for v2 configurations)")
    from airspeed_fdi.identify.cli import add_log_options

    c.add_argument("--logs", nargs="+", metavar="LOG", help="calibrate on these fault-free "
                   "logs (LOG or LOG@START:STOP) of your aircraft instead of the simulator; "
                   "needs --config (from `airspeed-fdi fit`) and --false-alarm-rate")
    add_log_options(c, calibrate=True)
    c.set_defaults(func=run_calibrate)

    e = subparsers.add_parser("evaluate", help="false alarms, Table III, delays, isolation, "
                              "baselines")
    _common(e)
    e.add_argument("--config", type=Path, help="our scheme: thresholds TOML from calibrate")
    e.add_argument("--scheme", choices=("both", "ours", "paper"), default=None,
                   help="which diagnosis schemes to evaluate (baselines always run); "
                   "default: the campaign file's [evaluate] schemes if it has them (plus "
                   "--config as 'ours'), else both")
    e.add_argument("--fault-turbulence", help="comma-separated turbulence levels of the "
                   "fault flights")
    e.add_argument("--h0-flights", type=positive_int,
                   help="fault-free flights per turbulence level")
    e.add_argument("--h0-duration", type=positive, help="fault-free flight length [s]")
    e.add_argument("--step-sizes", help="comma-separated step sizes A_s [m/s]")
    e.add_argument("--ramp-sizes", help="comma-separated ramp sizes A_r [m/s]")
    e.add_argument("--ramp-slopes", help="comma-separated ramp slopes s_r [m/s^2]")
    e.add_argument("--seeds-per-size", type=positive_int, help="flights per fault size")
    e.add_argument("--faults", help="other fault kinds (clog,icing,gps_bias,thrust_loss,"
                   "engine_failure; empty for none)")
    e.add_argument("--flights-per-fault", type=positive_int, help="flights per other fault kind")
    e.add_argument("--fault-duration", type=positive, help="length of other-fault flights [s]")
    e.add_argument("--roc-step", type=positive, help="step size of the ROC curve [m/s]")
    e.set_defaults(func=run_evaluate)
