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
(first violation time, largest deviation and where) and a plot.  ``--update`` regenerates
the reference from the FMU, deliberately (CI never does).
"""

from __future__ import annotations

import argparse
import csv
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.cli import UserError
from airspeed_fdi.figures import pyplot, save

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-9
DEFAULT_TIME_TOL = 0.1  # [s] one telemetry sample
DISCRETE_TYPES = ("Boolean", "Integer", "Enumeration")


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


def plot_violations(actual: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
                    violations: Sequence[Violation], path: str | Path, rtol: float,
                    atol: float, title: str = "") -> Path:
    """Reference tube, simulated values and violations of (at most six) failing variables."""
    plt = pyplot()

    shown = list(violations)[:6]
    t = np.asarray(reference["time"], dtype=float)
    fig, axes = plt.subplots(len(shown), 1, figsize=(10, 2.4 * len(shown) + 0.6),
                             sharex=True, squeeze=False)
    for ax, v in zip(axes[:, 0], shown, strict=True):
        ref = np.asarray(reference[v.name], dtype=float)
        y = np.asarray(actual[v.name], dtype=float)
        tol = atol + rtol * np.abs(ref)
        ax.fill_between(t, ref - tol, ref + tol, color="0.8", step="mid", label="tube")
        ax.plot(t, ref, "k-", lw=0.7, label="reference")
        ax.plot(t, y, "C3-", lw=0.7, label="simulated")
        ax.axvline(v.first_time, color="C3", ls=":", lw=1.0)
        ax.set_ylabel(v.name)
        ax.set_title(f"{v.name}: first violation {v.first_time:.2f} s, largest deviation "
                     f"{v.max_deviation:.3g} at {v.max_time:.2f} s", fontsize=9)
        ax.legend(loc="upper left", fontsize=7, ncol=3)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return save(fig, path, dpi=100)


# ------------------------------------------------------------------ command
def _key_value(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    try:
        return key.strip(), tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return key.strip(), raw


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("check", help="check an FMU against a reference trace",
                              description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog=__doc__.split("\n\n", 2)[2])
    p.add_argument("fmu", type=Path, help="the .fmu to simulate")
    p.add_argument("--input", type=Path, required=True, help="input trace X_in.csv")
    p.add_argument("--reference", type=Path, required=True, help="expected outputs X_ref.csv")
    p.add_argument("--vars", nargs="+", default=None,
                   help="variables to compare (default: every column of the reference)")
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL,
                   help=f"relative tolerance of real outputs (default {DEFAULT_RTOL:g})")
    p.add_argument("--atol", type=float, default=DEFAULT_ATOL,
                   help=f"absolute tolerance of real outputs (default {DEFAULT_ATOL:g})")
    p.add_argument("--time-tol", type=float, default=DEFAULT_TIME_TOL,
                   help="time tolerance [s] of Boolean/Integer outputs (default "
                        f"{DEFAULT_TIME_TOL:g})")
    p.add_argument("--real-time-tol", type=float, default=0.0,
                   help="time tolerance [s] widening the tube of real outputs (default 0)")
    p.add_argument("--param", dest="params", type=_key_value, action="append", default=[],
                   metavar="NAME=VALUE", help="FMU parameter value (repeatable)")
    p.add_argument("--plot", type=Path, default=None,
                   help="figure of the failing variables (default "
                        "out/check/<reference stem>.png)")
    p.add_argument("--update", action="store_true",
                   help="regenerate the reference from the FMU instead of comparing")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from airspeed_fdi.cosim.fmu import FmuError
    from airspeed_fdi.cosim.trace import simulate_trace

    if not args.fmu.is_file():
        raise UserError(f"{args.fmu}: no such FMU (run `python build_fmu.py`)")
    try:
        inputs = read_csv(args.input)
        reference = None if args.update else read_csv(args.reference)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    names = args.vars or ([n for n in reference if n != "time"] if reference else None)
    try:
        actual = simulate_trace(args.fmu, inputs, dict(args.params), outputs=names)
    except ValueError as exc:
        raise UserError(f"{args.input}: {exc}") from None
    except KeyError as exc:
        raise UserError(str(exc.args[0])) from None
    except FmuError as exc:
        print(f"airspeed-fdi check: the FMU failed: {exc}")
        return 1
    if args.update:
        write_csv(args.reference, actual)
        print(f"wrote {args.reference}: {len(actual) - 1} outputs x {actual['time'].size} "
              f"points from {args.fmu.name} on {args.input}")
        return 0
    from fmpy import read_model_description

    variables = {v.name: v for v in read_model_description(str(args.fmu)).modelVariables}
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
    plot_violations(actual, reference, violations, plot, args.rtol, args.atol,
                    title=f"{args.fmu.name} vs {args.reference.name}")
    print(f"wrote {plot}")
    return 1
