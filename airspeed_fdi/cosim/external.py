"""The composed system from the .ssp in two independent masters: fmpy's SSP simulator and
libcosim (the Open Simulation Platform's C++ engine, through libcosimpy).

Both return ``{instance: {output: array}}`` like :class:`~airspeed_fdi.cosim.master.Master`
so the results can be compared.  Their limits, measured with fmpy 0.3.32 and libcosimpy
0.0.6 (see README):

* fmpy.ssp sets and gets every connector one by one, starts every connector at 0.0 (the
  diagnoser's first step sees an all-zero sample), takes parameters only through a parameter
  set (Real, Integer, Boolean: no String), reads outputs after each step, so its row i holds
  the values our master has in row i+1, and its float time loop may add a step: the stop
  time is passed as (n - 1/2) h here.
* libcosim takes time in integer nanoseconds (a float step gives a NULL execution), ignores
  FMI 2.0 Enumeration variables, and its time-series observer has no Booleans: Booleans are
  read from a last-value observer after every step.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description

_DTYPE = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64,
          "Boolean": np.bool_}


def _component_variables(ssp: Path) -> dict[str, dict[str, Any]]:
    """instance -> {name: fmpy ScalarVariable} of every component FMU in the .ssp."""
    import tempfile
    import zipfile

    from fmpy.ssp.ssd import find_components, read_ssd

    ssd = read_ssd(str(ssp))
    out = {}
    with zipfile.ZipFile(ssp) as zf, tempfile.TemporaryDirectory() as tmp:
        for comp in find_components(ssd.system):
            path = zf.extract(comp.source, tmp)
            md = read_model_description(path)
            out[comp.name] = {v.name: v for v in md.modelVariables}
    return out


def run_fmpy_ssp(ssp: str | Path, n_steps: int, step_size: float,
                 parameters: Mapping[str, Mapping[str, Any]] | None = None
                 ) -> dict[str, dict[str, np.ndarray]]:
    """Simulate ``n_steps`` with ``fmpy.ssp.simulate_ssp``; row i = after step i."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    ssp = Path(ssp)
    variables = _component_variables(ssp)
    pset = ParameterSet(name="airspeed-fdi")
    for inst, values in (parameters or {}).items():
        for name, value in values.items():
            if variables[inst][name].type == "String":
                raise ValueError(f"{inst}.{name}: fmpy's SSP master cannot set String "
                                 f"parameters")
            p = Parameter(name=f"{inst}.{name}")
            p.value = value
            pset.parameters.append(p)
    rows = simulate_ssp(str(ssp), stop_time=(n_steps - 0.5) * step_size,
                        step_size=step_size, parameter_set=pset)
    out: dict[str, dict[str, np.ndarray]] = {inst: {} for inst in variables}
    for column in rows.dtype.names[1:]:
        inst, name = column.split(".", 1)
        if variables[inst][name].causality == "output":
            dtype = _DTYPE.get(variables[inst][name].type, np.float64)
            out[inst][name] = np.asarray(rows[column]).astype(dtype)
    out["time"] = {"time": np.asarray(rows["time"], dtype=float)}
    return out


def run_libcosim(ssp: str | Path, n_steps: int, step_size: float,
                 parameters: Mapping[str, Mapping[str, Any]] | None = None
                 ) -> dict[str, dict[str, np.ndarray]]:
    """Simulate ``n_steps`` in libcosim from the .ssp; row i = after step i, t = (i + 1) h
    (libcosim transfers the connections during initialisation, so its first step already
    sees the airframe's first sample)."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    step_ns = int(round(step_size * 1e9))  # integer nanoseconds (FMI_NOTES)
    execution = CosimExecution.from_ssp_file(str(Path(ssp)), step_size=step_ns)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    setters = {CosimVariableType.REAL: execution.real_initial_value,
               CosimVariableType.INTEGER: execution.integer_initial_value,
               CosimVariableType.BOOLEAN: execution.boolean_initial_value,
               CosimVariableType.STRING: execution.string_initial_value}
    readers = {CosimVariableType.REAL: observer.last_real_values,
               CosimVariableType.INTEGER: observer.last_integer_values,
               CosimVariableType.BOOLEAN: observer.last_boolean_values}
    outputs: dict[str, dict[CosimVariableType, list[tuple[str, int]]]] = {}
    for inst, index in slaves.items():
        described = {v.name.decode(): v for v in execution.slave_variables(index)}
        for name, value in (parameters or {}).get(inst, {}).items():
            if name not in described:
                raise ValueError(f"{inst}.{name}: libcosim does not expose this variable")
            v = described[name]
            setters[CosimVariableType(v.type)](index, v.reference, value)
        groups: dict[CosimVariableType, list[tuple[str, int]]] = {}
        for name, v in described.items():
            if CosimVariableCausality(v.causality) == CosimVariableCausality.OUTPUT:
                groups.setdefault(CosimVariableType(v.type), []).append((name, v.reference))
        outputs[inst] = groups
    rows: dict[str, dict[str, list[Any]]] = {inst: {} for inst in slaves}
    for _ in range(n_steps):
        if not execution.step(1):
            raise RuntimeError(f"libcosim step failed: {execution.status()}")
        for inst, groups in outputs.items():
            for kind, pairs in groups.items():
                values = readers[kind](slaves[inst], [ref for _, ref in pairs])
                for (name, _), value in zip(pairs, values, strict=True):
                    rows[inst].setdefault(name, []).append(value)
    out: dict[str, dict[str, np.ndarray]] = {}
    for inst, table in rows.items():
        kinds = {name: kind for kind, pairs in outputs[inst].items() for name, _ in pairs}
        out[inst] = {name: np.asarray(values, dtype=np.bool_ if kinds[name] ==
                                      CosimVariableType.BOOLEAN else None)
                     for name, values in table.items()}
    out["time"] = {"time": step_size * np.arange(1, n_steps + 1)}
    return out
