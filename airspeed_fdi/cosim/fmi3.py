"""FMI 3.0 co-simulation FMUs in :func:`airspeed_fdi.cosim.trace.simulate_trace` (and so in
``airspeed-fdi check``): the same loop as for FMI 2.0, through fmpy's ``FMU3Slave``.

Row 0 holds the outputs after initialisation (their start values), row k + 1 the outputs
after the step from t_k with the inputs of row k.  A failing call raises
:class:`airspeed_fdi.cosim.fmu.FmuError` with the FMU's log.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.cosim.fmu import ERROR, FmuError, LogRecord

_FLOAT = ("Float64", "Float32")
_INT = ("Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64", "UInt16", "UInt8",
        "Enumeration")
_DTYPE = {"Boolean": np.bool_, **dict.fromkeys(_INT, np.int64)}


def is_fmi3(path: str | Path) -> bool:
    """True when the FMU's modelDescription says fmiVersion 3.x."""
    from fmpy import read_model_description

    return read_model_description(str(path)).fmiVersion.startswith("3")


def simulate_trace_fmi3(fmu_path: str | Path, time: np.ndarray, steps: np.ndarray,
                        inputs: Mapping[str, Any], parameters: Mapping[str, Any] | None,
                        outputs: Sequence[str] | None, required: Sequence[str] | None,
                        what: str, instance_name: str | None = None) -> dict[str, np.ndarray]:
    """:func:`simulate_trace` for an FMI 3.0 FMU (``time``/``steps`` already checked)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    name = instance_name or md.coSimulation.modelIdentifier
    names = [n for n in inputs if n != "time"]
    for n in names:
        if n not in variables or variables[n].causality != "input":
            raise ValueError(f"{what}: {n!r} is not an input of {Path(fmu_path).name}")
    all_inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    missing = [n for n in (all_inputs if required is None else required) if n not in inputs]
    if missing:
        raise ValueError(f"{what}: no column {', '.join(repr(n) for n in missing)} "
                         f"(every input of {Path(fmu_path).name} needs one)")
    out_names = list(outputs) if outputs is not None else \
        [v.name for v in md.modelVariables if v.causality == "output"]
    for n in out_names:
        if n not in variables:
            raise KeyError(f"{name}: no variable {n!r} in {Path(fmu_path).name}")
    log: list[LogRecord] = []

    def logger(env: Any, status: int, category: bytes, message: bytes) -> None:
        log.append(LogRecord(name, int(status), (category or b"").decode(errors="replace"),
                             (message or b"").decode(errors="replace")))

    unzip = extract(str(fmu_path))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)

    def call(label: str, fn: Any, *args: Any) -> Any:
        n_log = len(log)
        try:
            result = fn(*args)
        except FMICallException as exc:
            raise FmuError(name, label, int(getattr(exc, "status", ERROR)), log) from None
        if any(r.status >= ERROR for r in log[n_log:]):
            raise FmuError(name, label, ERROR, log)
        return result

    def setter(v: Any) -> Any:
        if v.type in _FLOAT:
            return slave.setFloat64, float
        if v.type in _INT:
            return slave.setInt32, int
        if v.type == "Boolean":
            return slave.setBoolean, bool
        return slave.setString, str

    def read() -> list[Any]:
        row = []
        for n in out_names:
            v = variables[n]
            get = slave.getFloat64 if v.type in _FLOAT else slave.getInt32 if v.type in _INT \
                else slave.getBoolean if v.type == "Boolean" else slave.getString
            row.append(call(f"fmi3Get{v.type}", get, [v.valueReference])[0])
        return row

    try:
        try:
            slave.instantiate(logMessage=logger, loggingOn=True)
        except Exception:
            raise FmuError(name, "fmi3InstantiateCoSimulation", 4, log) from None
        call("fmi3EnterInitializationMode", slave.enterInitializationMode, None,
             float(time[0]))
        for n, value in (parameters or {}).items():
            if n not in variables:
                raise KeyError(f"{name}: no variable {n!r} in {Path(fmu_path).name}")
            fn, cast = setter(variables[n])
            call(f"fmi3Set{variables[n].type}", fn, [variables[n].valueReference],
                 [cast(value)])
        call("fmi3ExitInitializationMode", slave.exitInitializationMode)
        columns = []
        for n in names:
            col = np.asarray(inputs[n])
            if col.shape != time.shape:
                raise ValueError(f"{what}: column {n!r} has {col.size} rows, time has "
                                 f"{time.size}")
            columns.append((setter(variables[n]), variables[n], col.tolist()))
        rows = [read()]
        for k in range(time.size):
            for (fn, cast), v, col in columns:
                call(f"fmi3Set{v.type}", fn, [v.valueReference], [cast(col[k])])
            call("fmi3DoStep", slave.doStep, float(time[k]), float(steps[k]))
            rows.append(read())
        call("fmi3Terminate", slave.terminate)
        slave.freeInstance()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    result: dict[str, np.ndarray] = {"time": np.append(time, time[-1] + steps[-1])}
    for j, n in enumerate(out_names):
        dtype = _DTYPE.get(variables[n].type, np.float64)
        result[n] = np.array([r[j] for r in rows], dtype=dtype)
    return result
