"""Replay through the diagnoser FMU (``build_fmu.py`` -> ``build/fmus/AirspeedDiagnoser.fmu``).

The telemetry goes to fmpy as an input table (written beside the results as
``AirspeedDiagnoser_in.csv``, first column ``time``, then the FMU's input names), with
``output_interval`` = the table's sample time (fmpy would otherwise pick its own step,
FMI_NOTES trap 1) and the configuration as start values.  Each doStep diagnoses the inputs
set before it, so fmpy's result row k + 1 is the record of telemetry row k; the rows are
shifted back to line up with the library's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

DEFAULT_FMU = Path("build/fmus/AirspeedDiagnoser.fmu")


class FmuUnavailable(RuntimeError):
    """The FMU file is missing or fmpy cannot run it (message says what to do)."""


def input_table(telemetry: dict[str, np.ndarray], dt: float) -> np.ndarray:
    """fmpy's structured input array: ``time`` then the FMU inputs (gps_valid Boolean).

    The times are ``t0 + k dt``, computed as fmpy computes its communication points, so
    each point falls exactly on a sample (fmpy interpolates real inputs linearly: a time a
    rounding error off would blend in 1e-15 of the next sample).
    """
    n = len(telemetry["time"])
    dtype = [("time", np.float64)] + [(k, np.bool_ if k == "gps_valid" else np.float64)
                                      for k in INPUT_NAMES]
    u = np.zeros(n, dtype=dtype)
    t0 = float(telemetry["time"][0]) if n else 0.0
    u["time"] = t0 + np.arange(n) * dt
    for name in INPUT_NAMES:
        if name == "gps_valid":
            u[name] = np.asarray(telemetry[name], dtype=bool)
        else:
            # NaN is how the table marks a missing sample; the FMU sees it as the library
            # does (input_ok false), fmpy passes it through unchanged
            u[name] = np.asarray(telemetry[name], dtype=float)
    return u


def run_fmu(telemetry: dict[str, np.ndarray], dt: float, config: Any,
            fmu_path: str | Path = DEFAULT_FMU,
            input_csv: str | Path | None = None) -> dict[str, np.ndarray]:
    """Diagnose ``telemetry`` with the FMU; arrays named as ``OUTPUT_NAMES``, one per row.

    Raises :class:`FmuUnavailable` when the FMU is not there or fmpy fails on it.
    """
    fmu_path = Path(fmu_path)
    if not fmu_path.is_file():
        raise FmuUnavailable(f"{fmu_path}: no diagnoser FMU there; build it with "
                             "`python build_fmu.py` (or give --fmu PATH)")
    try:
        import fmpy
    except ImportError as exc:  # pragma: no cover - fmpy is a dependency
        raise FmuUnavailable(f"fmpy is not installed: {exc}") from exc
    u = input_table(telemetry, dt)
    if input_csv is not None:
        write_table_csv(input_csv, {name: u[name] for name in u.dtype.names})
    n = len(u)
    t0 = float(u["time"][0]) if n else 0.0
    start = config.to_dict()
    try:
        md = fmpy.read_model_description(str(fmu_path))
        names = {v.name for v in md.modelVariables}
        start = {k: v for k, v in start.items() if k in names}
        res = fmpy.simulate_fmu(str(fmu_path), start_time=t0, stop_time=t0 + n * dt,
                                output_interval=dt, input=u, output=list(OUTPUT_NAMES),
                                start_values=start)
    except Exception as exc:  # fmpy raises plain Exceptions carrying the FMI status
        raise FmuUnavailable(f"{fmu_path}: fmpy could not simulate the FMU: {exc}") from exc
    if len(res) < n + 1:
        raise FmuUnavailable(f"{fmu_path}: fmpy returned {len(res)} rows for {n} samples")
    out = {"time": np.asarray(telemetry["time"], dtype=float)}
    for name in OUTPUT_NAMES:
        out[name] = np.asarray(res[name])[1:n + 1]
    return out
