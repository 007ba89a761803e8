"""Drive a diagnoser FMU (FMI 2.0 or 3.0) sample by sample through fmpy's low-level slaves.

One loop for both FMI versions, used by the native FMU tests and benchmarks: set the seven
real inputs and ``gps_valid``, ``doStep(t, dt)``, read every output.  Row k of the result is
the record of sample k (read at t_k + dt).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

REAL_INPUTS = ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p")


class FmuDriver:
    """An instantiated and initialised FMU; ``step`` one sample, ``outputs`` the record."""

    def __init__(self, path: str | Path, parameters: Mapping[str, Any] | None = None,
                 instance: str = "diagnoser") -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.path = Path(path)
        self.md = read_model_description(str(path))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.unzip = extract(str(path))
        self.log: list[str] = []
        cs = self.md.coSimulation
        if self.fmi3:
            self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                                   modelIdentifier=cs.modelIdentifier, instanceName=instance)
            self.slave.instantiate(logMessage=self._log3)
            self.slave.enterInitializationMode()
        else:
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                                   modelIdentifier=cs.modelIdentifier, instanceName=instance)
            from fmpy.fmi2 import (
                defaultCallbacks,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
                fmi2StepFinishedTYPE,
            )
            cb = fmi2CallbackFunctions()
            self._logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.logger = self._logger
            cb.allocateMemory = defaultCallbacks.allocateMemory
            cb.freeMemory = defaultCallbacks.freeMemory
            cb.stepFinished = fmi2StepFinishedTYPE()
            self._cb = cb
            self.slave.instantiate(callbacks=cb)
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        self.vars = {v.name: v for v in self.md.modelVariables}
        for name, value in (parameters or {}).items():
            self.set(name, value)
        self.slave.exitInitializationMode()
        self.time = 0.0
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self._in_vr = [self.vars[n].valueReference for n in REAL_INPUTS]
        self._gps_vr = [self.vars["gps_valid"].valueReference]
        groups: dict[str, list[Any]] = {}
        for name in self.outputs:
            groups.setdefault(self.vars[name].type, []).append(name)
        self._groups = {k: (names, [self.vars[n].valueReference for n in names])
                        for k, names in groups.items()}

    def _log2(self, env: Any, instance: bytes, status: int, category: bytes,
              message: bytes) -> None:
        self.log.append(message.decode(errors="replace"))

    def _log3(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self.log.append(message.decode(errors="replace"))

    def set(self, name: str, value: Any) -> None:
        """Set one variable by name (its type from the modelDescription)."""
        v = self.vars[name]
        s = self.slave
        if v.type in ("Real", "Float64"):
            (s.setFloat64 if self.fmi3 else s.setReal)([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Int32"):
            (s.setInt32 if self.fmi3 else s.setInteger)([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            s.setBoolean([v.valueReference], [bool(value)])
        else:
            s.setString([v.valueReference], [str(value)])

    def step(self, inputs: tuple[float, ...], gps_valid: bool, dt: float) -> None:
        s = self.slave
        if self.fmi3:
            s.setFloat64(self._in_vr, list(inputs))
        else:
            s.setReal(self._in_vr, list(inputs))
        s.setBoolean(self._gps_vr, [bool(gps_valid)])
        s.doStep(self.time, dt)
        self.time += dt

    def record(self) -> dict[str, Any]:
        """Every output now, by name."""
        s = self.slave
        out: dict[str, Any] = {}
        for kind, (names, vrs) in self._groups.items():
            if kind in ("Real", "Float64"):
                values = (s.getFloat64 if self.fmi3 else s.getReal)(vrs)
            elif kind in ("Integer", "Int32"):
                values = (s.getInt32 if self.fmi3 else s.getInteger)(vrs)
            else:
                values = [bool(b) for b in s.getBoolean(vrs)]
            out.update(zip(names, values, strict=True))
        return out

    def get_state(self) -> Any:
        return self.slave.getFMUState() if self.fmi3 else self.slave.getFMUstate()

    def set_state(self, state: Any) -> None:
        (self.slave.setFMUState if self.fmi3 else self.slave.setFMUstate)(state)

    def serialize(self, state: Any) -> bytes:
        return bytes((self.slave.serializeFMUState if self.fmi3
                      else self.slave.serializeFMUstate)(state))

    def deserialize(self, data: bytes) -> Any:
        return (self.slave.deserializeFMUState if self.fmi3
                else self.slave.deSerializeFMUstate)(data)

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def run_fmu(path: str | Path, telemetry: Mapping[str, Any], dt: float,
            parameters: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Every output of the FMU for each sample of ``telemetry`` (the diagnoser's input
    names; ``alpha`` 0 and ``gps_valid`` true when absent), as arrays."""
    n = len(telemetry["v_pitot"])
    cols = [np.asarray(telemetry.get(k, np.zeros(n)), float) for k in REAL_INPUTS]
    gps = np.asarray(telemetry.get("gps_valid", np.ones(n, bool)), bool)
    drv = FmuDriver(path, parameters)
    rows = []
    try:
        for k in range(n):
            drv.step(tuple(float(c[k]) for c in cols), bool(gps[k]), dt)
            rows.append(drv.record())
    finally:
        drv.close()
    return {name: np.array([r[name] for r in rows]) for name in drv.outputs}


def temporary_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="adf_native_"))
