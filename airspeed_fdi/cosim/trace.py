"""Drive one FMU with an input trace (a table with ``time`` and input columns).

Row k of the trace is set as the inputs at t_k, then doStep(t_k, h_k) with
h_k = t_{k+1} - t_k (the last step repeats the previous one).  A uniformly sampled trace
(all h_k equal to 1e-9 relative, as CSV round-off leaves them) is stepped with one constant
h, rounded to 12 significant digits, so that 0.1 s stays exactly the 0.1 a library run
uses.  The result has one row per communication point,
t_0 ... t_N: row 0 holds the outputs after initialisation, row k+1 the outputs after the
step that consumed input row k (the convention of fmpy's ``simulate_fmu`` and of
:class:`airspeed_fdi.cosim.master.Master`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.cosim.fmu import Fmu

_DTYPE = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64,
          "Boolean": np.bool_}


def simulate_trace(fmu_path: str | Path, inputs: Mapping[str, Any],
                   parameters: Mapping[str, Any] | None = None,
                   outputs: Sequence[str] | None = None,
                   instance_name: str | None = None) -> dict[str, np.ndarray]:
    """Outputs of the FMU at ``fmu_path`` driven by ``inputs`` (``time`` plus input columns).

    Args:
        inputs: ``time`` [s] (strictly increasing) and one column per FMU input to drive;
            inputs not given keep their start values.
        parameters: parameter values by name, set before initialisation.
        outputs: output names to record (default: every output).

    Returns:
        ``time`` (N+1 communication points) and one array per recorded output.

    Raises:
        ValueError: a column is not an input of the FMU, or the time column is unusable.
        FmuError: an FMI call failed (the message carries the FMU's log).
    """
    if "time" not in inputs:
        raise ValueError("input trace: no 'time' column")
    time = np.asarray(inputs["time"], dtype=float)
    if time.ndim != 1 or time.size < 1 or not np.all(np.isfinite(time)):
        raise ValueError("input trace: 'time' must be a finite 1-D column")
    steps = np.diff(time)
    if np.any(steps <= 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        raise ValueError(f"input trace: time is not strictly increasing at row {k + 1} "
                         f"(t = {time[k + 1]!r} s)")
    if steps.size == 0:
        steps = np.array([0.1])
    elif np.all(np.abs(steps - steps[0]) <= 1e-9 * steps[0]):
        h = float(f"{float(np.mean(steps)):.12g}")
        steps = np.full(time.size, h)
        time = time[0] + h * np.arange(time.size)
    else:
        steps = np.append(steps, steps[-1])
    with Fmu(fmu_path, instance_name) as fmu:
        names = [n for n in inputs if n != "time"]
        for n in names:
            if fmu.variable(n).causality != "input":
                raise ValueError(f"input trace: {n!r} is not an input of {Path(fmu_path).name}")
        out_names = fmu.stream_order(outputs if outputs is not None else fmu.names("output"))
        columns = []
        for n in names:
            col = np.asarray(inputs[n])
            if col.shape != time.shape:
                raise ValueError(f"input trace: column {n!r} has {col.size} rows, time has "
                                 f"{time.size}")
            kind = fmu.variable(n).type
            columns.append(col.astype(bool).astype(int).tolist() if kind == "Boolean"
                           else col.astype(float).tolist())
        fmu.initialize(parameters, float(time[0]))
        read, write, step = fmu.reader(out_names), fmu.writer(names), fmu.stepper()
        rows = [read()]
        input_rows = zip(*columns, strict=True) if columns else [()] * time.size
        for k, row in enumerate(input_rows):
            write(row)
            step(float(time[k]), float(steps[k]))
            rows.append(read())
        result: dict[str, np.ndarray] = {"time": np.append(time, time[-1] + steps[-1])}
        for j, n in enumerate(out_names):
            dtype = _DTYPE.get(fmu.variable(n).type, np.float64)
            result[n] = np.array([r[j] for r in rows], dtype=dtype)
    return result
