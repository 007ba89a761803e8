"""``airspeed-fdi check``: simulate an FMU on an input trace and compare with a reference.

    airspeed-fdi check FMU --input X_in.csv --reference X_ref.csv [--vars r1 g1 ...]
                       [--rtol 1e-6] [--atol 1e-9] [--time-tol 0.1] [--param name=value]
                       [--plot PATH] [--update]

The FMU is run through fmpy with :func:`airspeed_fdi.cosim.trace.simulate_trace` (row k of
the input at t_k, one doStep per row; output rows at t_0 ... t_N).  Each compared output
must stay in a tolerance tube around the reference, in the manner of the Modelica
csv-compare tool:

* Real outputs: |y - y_ref| <= atol + rtol |y_ref| at every point; with ``--real-time-tol``
  the tube at t is widened to the reference's envelope over [t - tol, t + tol].
* Boolean, Integer and enumeration outputs: exactly equal to a reference value found within
  ``--time-tol`` seconds (default one 0.1 s sample), so a switch may come one sample early
  or late but never with a different value.

Exit code 0 when every variable passes, 1 otherwise, with a table of the failing variables
(first violation time, largest deviation and where) and a plot of every one of them;
2 for a user error (a bad argument, file or parameter: one line naming it).
``--update`` regenerates the reference from the FMU, deliberately (CI never does).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.cli import UserError, key_value
from airspeed_fdi.figures import pyplot, save

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-9
DEFAULT_TIME_TOL = 0.1  # [s] one telemetry sample
DISCRETE_TYPES = ("Boolean", "Integer", "Int32", "Enumeration")  # Int32: FMI 3.0


@dataclass(frozen=True)
class Violation:
    """How one variable left its tolerance tube."""

    name: str
    first_time: float  #: [s] first point outside the tube
    max_deviation: float  #: largest |y - y_ref| (discrete: 1 where the value differs)
    max_time: float  #: [s] where the largest deviation is
    count: int  #: points outside the tube
    points: int  #: points compared

    def row(self) -> str:
        return (f"{self.name:<18} {self.first_time:>12.2f} {self.max_deviation:>14.6g} "
                f"{self.max_time:>10.2f} {self.count:>7d}/{self.points}")


# ------------------------------------------------------------------ CSV (fmpy's dialect)
def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV with a header row as float columns (``true``/``false`` read as 1/0)."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from exc
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header row and at least one data row")
    header = [h.strip().strip('"') for h in rows[0]]
    if header[0] != "time":
        raise ValueError(f"{path}: the first column must be 'time', got {header[0]!r}")
    words = {"true": 1.0, "false": 0.0}

    def number(text: str) -> float:
        text = text.strip().lower()
        return words[text] if text in words else float(text)

    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}:{i}: {len(row)} fields, the header has {len(header)}")
        try:
            data[i - 2] = [number(x) for x in row]
        except ValueError:
            raise ValueError(f"{path}:{i}: a field is not a number: {row}") from None
    return {name: data[:, j] for j, name in enumerate(header)}


def write_csv(path: str | Path, columns: Mapping[str, np.ndarray]) -> Path:
    """Write columns (``time`` first) with :func:`airspeed_fdi.csvio.write_csv`: every float
    as its round-trip ``repr`` (at most 17 significant digits), Booleans as 0/1."""
    from airspeed_fdi.csvio import write_csv as write

    return write(path, columns)


# ------------------------------------------------------------------ tubes
def _window_extrema(values: np.ndarray, time: np.ndarray, tol: float,
                    reduce: Any) -> np.ndarray:
    """reduce(values[j] for |t_j - t_i| <= tol), for every i (tol = 0: values itself)."""
    if tol <= 0.0:
        return values
    lo = np.searchsorted(time, time - tol - 1e-9, side="left")
    hi = np.searchsorted(time, time + tol + 1e-9, side="right")
    return np.array([reduce(values[a:b]) for a, b in zip(lo, hi, strict=True)])


def compare_real(name: str, time: np.ndarray, y: np.ndarray, ref: np.ndarray, rtol: float,
                 atol: float, time_tol: float = 0.0) -> Violation | None:
    """The tube test |y - y_ref| <= atol + rtol |y_ref| (widened over ``time_tol``)."""
    y, ref = np.asarray(y, dtype=float), np.asarray(ref, dtype=float)
    both_nan = np.isnan(y) & np.isnan(ref)
    tol = atol + rtol * np.abs(ref)
    lower = _window_extrema(ref - tol, time, time_tol, np.min)
    upper = _window_extrema(ref + tol, time, time_tol, np.max)
    with np.errstate(invalid="ignore"):
        bad = ~both_nan & ~((y >= lower) & (y <= upper))
        deviation = np.where(both_nan, 0.0, np.abs(y - ref))
    deviation = np.where(np.isnan(deviation), math.inf, deviation)
    if not bad.any():
        return None
    k, m = int(np.flatnonzero(bad)[0]), int(np.argmax(deviation))
    return Violation(name, float(time[k]), float(deviation[m]), float(time[m]),
                     int(bad.sum()), int(y.size))


def compare_discrete(name: str, time: np.ndarray, y: np.ndarray, ref: np.ndarray,
                     time_tol: float) -> Violation | None:
    """Exact values, each matched by a reference value within ``time_tol`` seconds."""
    y, ref = np.asarray(y, dtype=float), np.asarray(ref, dtype=float)
    lo = np.searchsorted(time, time - time_tol - 1e-9, side="left")
    hi = np.searchsorted(time, time + time_tol + 1e-9, side="right")
    bad = np.array([not np.any(ref[a:b] == v) for v, a, b in zip(y, lo, hi, strict=True)])
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    deviation = np.abs(y - ref)
    m = int(np.argmax(deviation))
    return Violation(name, float(time[k]), float(deviation[m]), float(time[m]),
                     int(bad.sum()), int(y.size))


def compare(actual: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
            kinds: Mapping[str, str], names: Sequence[str], rtol: float, atol: float,
            time_tol: float, real_time_tol: float = 0.0) -> list[Violation]:
    """Violations of every variable in ``names`` (empty list: all within tolerance)."""
    t_ref = np.asarray(reference["time"], dtype=float)
    t_act = np.asarray(actual["time"], dtype=float)
    if t_ref.shape != t_act.shape or not np.allclose(t_ref, t_act, rtol=0.0, atol=1e-6):
        raise ValueError(f"the simulated time grid ({t_act.size} points, {t_act[0]:g}.."
                         f"{t_act[-1]:g} s) differs from the reference's ({t_ref.size} "
                         f"points, {t_ref[0]:g}..{t_ref[-1]:g} s)")
    out = []
    for name in names:
        if kinds[name] in DISCRETE_TYPES:
            v = compare_discrete(name, t_ref, actual[name], reference[name], time_tol)
        else:
            v = compare_real(name, t_ref, actual[name], reference[name], rtol, atol,
                             real_time_tol)
        if v is not None:
            out.append(v)
    return out


#: failing variables drawn per figure; more go to further pages (<stem>-2.png, ...)
PANELS_PER_PAGE = 8
#: a positive variable spanning more decades than this is drawn on a log axis
LOG_AXIS_DECADES = 3.0


def use_log_axis(*series: np.ndarray) -> bool:
    """True if the values are all positive and span more than LOG_AXIS_DECADES decades
    (the GLRT statistics g1..g3 do)."""
    values = np.concatenate([np.asarray(x, dtype=float).ravel() for x in series])
    values = values[np.isfinite(values)]
    if values.size == 0 or np.any(values <= 0):
        return False
    return bool(np.log10(values.max() / values.min()) > LOG_AXIS_DECADES)


def page_paths(path: str | Path, pages: int) -> list[Path]:
    """``path`` for the first page, ``<stem>-2<suffix>`` ... for the others."""
    path = Path(path)
    return [path] + [path.with_name(f"{path.stem}-{k}{path.suffix}")
                     for k in range(2, pages + 1)]


def plot_violations(actual: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
                    violations: Sequence[Violation], path: str | Path, rtol: float,
                    atol: float, title: str = "") -> list[Path]:
    """Reference tube, simulated values and first violation of EVERY failing variable,
    PANELS_PER_PAGE per figure; returns the figure paths (``path`` first)."""
    violations = list(violations)
    pages = [violations[k:k + PANELS_PER_PAGE]
             for k in range(0, len(violations), PANELS_PER_PAGE)] or [[]]
    paths = page_paths(path, len(pages))
    t = np.asarray(reference["time"], dtype=float)
    for number, (shown, out) in enumerate(zip(pages, paths, strict=True), 1):
        _plot_page(actual, reference, shown, out, rtol, atol, t,
                   title + (f" (page {number} of {len(pages)}, {len(violations)} failing "
                            "variables)" if len(pages) > 1 else ""))
    return paths


def _plot_page(actual: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
               shown: Sequence[Violation], path: Path, rtol: float, atol: float,
               t: np.ndarray, title: str) -> Path:
    plt = pyplot()
    rows = max(1, len(shown))
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.4 * rows + 0.6), sharex=True,
                             squeeze=False)
    for ax, v in zip(axes[:, 0], shown, strict=False):
        ref = np.asarray(reference[v.name], dtype=float)
        y = np.asarray(actual[v.name], dtype=float)
        tol = atol + rtol * np.abs(ref)
        log = use_log_axis(ref, y)
        lower = np.maximum(ref - tol, ref * 1e-3) if log else ref - tol
        ax.fill_between(t, lower, ref + tol, color="0.8", step="mid", label="tube")
        ax.plot(t, ref, "k-", lw=0.7, label="reference")
        ax.plot(t, y, "C3-", lw=0.7, label="simulated")
        ax.axvline(v.first_time, color="C3", ls=":", lw=1.0)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(v.name + (" (log)" if log else ""))
        ax.set_title(f"{v.name}: first violation {v.first_time:.2f} s, largest deviation "
                     f"{v.max_deviation:.3g} at {v.max_time:.2f} s", fontsize=9)
        ax.legend(loc="upper left", fontsize=7, ncol=3)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10, y=1.0 - 0.05 / rows)
    return save(fig, path, dpi=100)


# ------------------------------------------------------------------ command
def register(subparsers: argparse._SubParsersAction) -> None:
    from airspeed_fdi.cli import non_negative

    p = subparsers.add_parser("check", help="check an FMU against a reference trace",
                              description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog=__doc__.split("\n\n", 2)[2])
    p.add_argument("fmu", type=Path, help="the .fmu to simulate")
    p.add_argument("--input", type=Path, required=True, help="input trace X_in.csv")
    p.add_argument("--reference", type=Path, required=True, help="expected outputs X_ref.csv")
    p.add_argument("--vars", nargs="+", default=None,
                   help="variables to compare (default: every column of the reference)")
    p.add_argument("--rtol", type=non_negative, default=DEFAULT_RTOL,
                   help=f"relative tolerance of real outputs (default {DEFAULT_RTOL:g})")
    p.add_argument("--atol", type=non_negative, default=DEFAULT_ATOL,
                   help=f"absolute tolerance of real outputs (default {DEFAULT_ATOL:g})")
    p.add_argument("--time-tol", type=non_negative, default=DEFAULT_TIME_TOL,
                   help="time tolerance [s] of Boolean/Integer outputs (default "
                        f"{DEFAULT_TIME_TOL:g})")
    p.add_argument("--real-time-tol", type=non_negative, default=0.0,
                   help="time tolerance [s] widening the tube of real outputs (default 0)")
    p.add_argument("--param", dest="params", type=key_value, action="append", default=[],
                   metavar="NAME=VALUE", help="FMU parameter value (repeatable)")
    p.add_argument("--plot", type=Path, default=None,
                   help="figure of the failing variables (default "
                        "out/check/<reference stem>.png; more than "
                        f"{PANELS_PER_PAGE} go to <stem>-2.png, ...)")
    p.add_argument("--update", action="store_true",
                   help="regenerate the reference from the FMU instead of comparing")
    p.set_defaults(func=run)


#: FMI calls of the set-up phase: a failure there is the parameters' fault (exit 2)
SETUP_CALLS = ("instantiate", "setupExperiment", "enterInitializationMode",
               "exitInitializationMode", "setReal", "setInteger", "setBoolean", "setString")


def check_params(params: Sequence[tuple[str, Any]], variables: Mapping[str, Any],
                 fmu_name: str) -> None:
    """UserError (one line) if a ``--param`` is not a parameter of the FMU, has the wrong
    type or lies outside the min/max of its model description."""
    allowed = sorted(n for n, v in variables.items() if v.causality == "parameter")
    for name, value in params:
        v = variables.get(name)
        if v is None or v.causality != "parameter":
            raise UserError(f"--param {name}: not a parameter of {fmu_name} (one of "
                            f"{', '.join(allowed)})")
        kind = v.type
        if kind == "Real":
            ok = isinstance(value, int | float) and not isinstance(value, bool) \
                and math.isfinite(value)
            want = "a finite number"
        elif kind in ("Integer", "Enumeration"):
            ok, want = isinstance(value, int) and not isinstance(value, bool), "an integer"
        elif kind == "Boolean":
            ok, want = isinstance(value, bool), "true or false"
        else:
            ok, want = isinstance(value, str), "a string"
        if not ok:
            raise UserError(f"--param {name}={value!r}: {name} is {kind}, expected {want}")
        if kind in ("Real", "Integer"):
            lo = float(v.min) if v.min not in (None, "") else -math.inf
            hi = float(v.max) if v.max not in (None, "") else math.inf
            if not lo <= value <= hi:
                raise UserError(f"--param {name}={value!r}: must be in [{lo:g}, {hi:g}] "
                                f"(the FMU's min/max)")


def _first_error(exc: Exception) -> str:
    """The first line the FMU logged as an error (else the exception's first line)."""
    log = getattr(exc, "log", [])
    errors = [r for r in log if getattr(r, "status", 0) >= 3] or list(log)
    text = str(errors[0].message if errors else exc).strip()
    return " ".join(text.splitlines()[0].split()) if text else type(exc).__name__


def run(args: argparse.Namespace) -> int:
    from fmpy import read_model_description

    from airspeed_fdi.cosim.fmu import FmuError
    from airspeed_fdi.cosim.trace import simulate_trace

    if not args.fmu.is_file():
        raise UserError(f"{args.fmu}: no such FMU (run `python build_fmu.py`)")
    try:
        variables = {v.name: v for v in read_model_description(str(args.fmu)).modelVariables}
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds on a damaged archive
        raise UserError(f"{args.fmu}: not a readable FMU: {exc}") from None
    check_params(args.params, variables, args.fmu.name)
    try:
        inputs = read_csv(args.input)
        reference = None if args.update else read_csv(args.reference)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    names = args.vars or ([n for n in reference if n != "time"] if reference else None)
    unknown = [n for n in names or [] if n not in variables]
    if unknown:
        raise UserError(f"--vars: {', '.join(unknown)} not a variable of {args.fmu.name}")
    try:
        actual = simulate_trace(args.fmu, inputs, dict(args.params), outputs=names)
    except ValueError as exc:
        raise UserError(f"{args.input}: {exc}") from None
    except KeyError as exc:
        raise UserError(str(exc.args[0])) from None
    except FmuError as exc:
        call = exc.call.removeprefix("fmi2")
        if args.params and call[:1].lower() + call[1:] in SETUP_CALLS:
            raise UserError(f"--param: {args.fmu.name} refused the parameters in "
                            f"{exc.call}: {_first_error(exc)}") from None
        print(f"airspeed-fdi check: the FMU failed: {exc}")
        return 1
    if args.update:
        write_csv(args.reference, actual)
        print(f"wrote {args.reference}: {len(actual) - 1} outputs x {actual['time'].size} "
              f"points from {args.fmu.name} on {args.input}")
        return 0
    kinds = {n: variables[n].type for n in names}
    missing = [n for n in names if n not in reference]
    if missing:
        raise UserError(f"{args.reference}: no column(s) {', '.join(missing)}")
    try:
        violations = compare(actual, reference, kinds, names, args.rtol, args.atol,
                             args.time_tol, args.real_time_tol)
    except ValueError as exc:
        print(f"FAIL {args.reference}: {exc}")
        return 1
    tolerances = (f"rtol {args.rtol:g}, atol {args.atol:g}, discrete time tolerance "
                  f"{args.time_tol:g} s")
    if not violations:
        print(f"PASS {args.reference.name}: {len(names)} variables x "
              f"{actual['time'].size} points within tolerance ({tolerances})")
        return 0
    print(f"FAIL {args.reference.name}: {len(violations)} of {len(names)} variables outside "
          f"the tolerance tube ({tolerances})")
    print(f"{'variable':<18} {'first [s]':>12} {'largest dev':>14} {'at [s]':>10} "
          f"{'points':>12}")
    for v in violations:
        print(v.row())
    plot = args.plot or Path("out") / "check" / f"{args.reference.stem}.png"
    paths = plot_violations(actual, reference, violations, plot, args.rtol, args.atol,
                            title=f"{args.fmu.name} vs {args.reference.name}")
    print(f"wrote {', '.join(map(str, paths))} ({len(violations)} failing variables)")
    return 1
