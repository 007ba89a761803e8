"""Replay through the diagnoser FMU (``build_fmu.py`` -> ``build/fmus/AirspeedDiagnoser.fmu``).

The telemetry becomes an input table (written beside the results as
``AirspeedDiagnoser_in.csv`` if asked, first column ``time``, then the FMU's input names) and
goes through :func:`airspeed_fdi.cosim.trace.diagnose_trace`: stepped with the table's
sample time, the configuration as start values, the records shifted to line up with the
library's (each doStep diagnoses the inputs set before it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.cosim.trace import DIAGNOSER_FMU
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.signals import INPUT_NAMES

DEFAULT_FMU = DIAGNOSER_FMU  #: the one default (airspeed_fdi.cosim.trace.DIAGNOSER_FMU)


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

    Runs :func:`airspeed_fdi.cosim.trace.diagnose_trace` (the project's one FMU-on-a-trace
    path).  Raises :class:`FmuUnavailable` when the FMU is not there or fails on the trace.
    """
    from airspeed_fdi.cosim.fmu import FmuError
    from airspeed_fdi.cosim.trace import diagnose_trace

    fmu_path = Path(fmu_path)
    if not fmu_path.is_file():
        raise FmuUnavailable(f"{fmu_path}: no diagnoser FMU there; build it with "
                             "`python build_fmu.py` (or give --fmu PATH)")
    u = input_table(telemetry, dt)
    if input_csv is not None:
        write_table_csv(input_csv, {name: u[name] for name in u.dtype.names})
    columns = {name: u[name] for name in u.dtype.names}
    try:
        out = diagnose_trace(columns, dt, config, fmu_path)
    except (FmuError, ValueError, OSError) as exc:
        raise FmuUnavailable(f"{fmu_path}: the FMU could not run the trace: {exc}") from exc
    out["time"] = np.asarray(telemetry["time"], dtype=float)
    return out
