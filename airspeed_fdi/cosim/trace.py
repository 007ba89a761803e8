"""Drive one FMU with an input trace (a table with ``time`` and input columns): the one
path by which the project runs an FMU on a trace (``airspeed-fdi check``, log replay
``--via-fmu``, the campaigns' ``--via-fmu-sample``, the co-simulation tests).

:func:`simulate_trace` drives any FMU; :func:`diagnose_trace` runs the diagnoser FMU
(default :data:`DIAGNOSER_FMU`) on telemetry and returns its records lined up with the
library's ``Diagnoser.run``.  Every input of the FMU must have a column (a missing one is an
error naming the column and the file, not a silent start value), unless ``required`` says
otherwise.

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

from airspeed_fdi.cosim.fmi3 import is_fmi3, simulate_trace_fmi3
from airspeed_fdi.cosim.fmu import Fmu

#: the diagnoser FMU that ``python build_fmu.py`` builds (relative to the checkout)
DIAGNOSER_FMU = Path("build") / "fmus" / "AirspeedDiagnoser.fmu"

_DTYPE = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64,
          "Boolean": np.bool_}


def simulate_trace(fmu_path: str | Path, inputs: Mapping[str, Any],
                   parameters: Mapping[str, Any] | None = None,
                   outputs: Sequence[str] | None = None,
                   instance_name: str | None = None, *,
                   required: Sequence[str] | None = None,
                   step_size: float | None = None,
                   source: str | Path | None = None) -> dict[str, np.ndarray]:
    """Outputs of the FMU at ``fmu_path`` driven by ``inputs`` (``time`` plus input columns).

    Args:
        inputs: ``time`` [s] (strictly increasing) and one column per FMU input to drive.
        parameters: parameter values by name, set before initialisation.
        outputs: output names to record (default: every output).
        required: inputs that must have a column (default: every input of the FMU; ``()``
            lets the missing ones keep their start values).
        step_size: a constant communication step h [s] (the rows at ``time[0] + k h``);
            default: from the time column (see the module docstring).
        source: the file the trace came from, named in error messages.

    Returns:
        ``time`` (N+1 communication points) and one array per recorded output.

    Raises:
        ValueError: a column is not an input of the FMU, or the time column is unusable.
        FmuError: an FMI call failed (the message carries the FMU's log).
    """
    what = f"input trace {source}" if source is not None else "input trace"
    if "time" not in inputs:
        raise ValueError(f"{what}: no 'time' column")
    time = np.asarray(inputs["time"], dtype=float)
    if time.ndim != 1 or time.size < 1 or not np.all(np.isfinite(time)):
        raise ValueError(f"{what}: 'time' must be a finite 1-D column")
    steps = np.diff(time)
    if np.any(steps <= 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        raise ValueError(f"{what}: time is not strictly increasing at row {k + 1} "
                         f"(t = {time[k + 1]!r} s)")
    if step_size is not None:
        if not step_size > 0.0:
            raise ValueError(f"{what}: step_size must be > 0 s, got {step_size!r}")
        steps = np.full(time.size, float(step_size))
        time = time[0] + float(step_size) * np.arange(time.size)
    elif steps.size == 0:
        steps = np.array([0.1])
    elif np.all(np.abs(steps - steps[0]) <= 1e-9 * steps[0]):
        h = float(f"{float(np.mean(steps)):.12g}")
        steps = np.full(time.size, h)
        time = time[0] + h * np.arange(time.size)
    else:
        steps = np.append(steps, steps[-1])
    if Path(fmu_path).is_file() and is_fmi3(fmu_path):  # the native FMI 3.0 diagnoser
        return simulate_trace_fmi3(fmu_path, time, steps, inputs, parameters, outputs,
                                   required, what, instance_name)
    with Fmu(fmu_path, instance_name) as fmu:
        names = [n for n in inputs if n != "time"]
        for n in names:
            if n not in fmu.variables or fmu.variable(n).causality != "input":
                raise ValueError(f"{what}: {n!r} is not an input of {Path(fmu_path).name}")
        missing = [n for n in (fmu.names("input") if required is None else required)
                   if n not in inputs]
        if missing:
            raise ValueError(f"{what}: no column {', '.join(repr(n) for n in missing)} "
                             f"(every input of {Path(fmu_path).name} needs one)")
        out_names = fmu.stream_order(outputs if outputs is not None else fmu.names("output"))
        columns = []
        for n in names:
            col = np.asarray(inputs[n])
            if col.shape != time.shape:
                raise ValueError(f"{what}: column {n!r} has {col.size} rows, time has "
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


def diagnose_trace(telemetry: Mapping[str, Any], dt: float, config: Any,
                   fmu_path: str | Path = DIAGNOSER_FMU,
                   source: str | Path | None = None) -> dict[str, np.ndarray]:
    """The diagnoser FMU's records of ``telemetry``, lined up with ``Diagnoser.run``'s.

    Args:
        telemetry: ``time`` [s] and every diagnoser input (``INPUT_NAMES``), one row per
            sample.
        dt: sample time [s]: the FMU is stepped with exactly this h from ``time[0]``.
        config: a :class:`airspeed_fdi.config.DiagnoserConfig`; its fields that are FMU
            parameters are set as start values.
        fmu_path: the diagnoser FMU (default :data:`DIAGNOSER_FMU`).
        source: the file the telemetry came from, named in error messages.

    Returns:
        ``time`` (the telemetry's) and one array per ``OUTPUT_NAMES`` entry, row k being the
        record after the step that consumed telemetry row k.
    """
    from fmpy import read_model_description

    from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

    names = {v.name for v in read_model_description(str(fmu_path)).modelVariables}
    parameters = {k: v for k, v in config.to_dict().items() if k in names}
    inputs = {"time": np.asarray(telemetry["time"], dtype=float)}
    inputs.update({k: telemetry[k] for k in INPUT_NAMES if k in telemetry})
    res = simulate_trace(fmu_path, inputs, parameters, outputs=list(OUTPUT_NAMES),
                         step_size=dt, source=source)
    n = inputs["time"].size
    return {"time": inputs["time"], **{k: res[k][1:n + 1] for k in OUTPUT_NAMES}}
