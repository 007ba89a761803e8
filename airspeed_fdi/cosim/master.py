"""A fixed-step co-simulation master over fmpy: FMUs wired output -> input by name.

The stepping is Jacobi, as FMI 2.0 co-simulation intends and as libcosim does: at each
communication point t_k every connected input is set from its source's output at t_k, then
every FMU does doStep(t_k, h).  Row k of the result holds every FMU's outputs at t_k (row 0:
after initialisation), so the diagnoser's record of the telemetry sample taken at t_k is in
row k+1.  A connection may negate a Boolean (the alarm -> ``speed_hold_enable`` feedback:
speed hold is released when the alarm is raised).  Any FMI failure stops the run with
:class:`~airspeed_fdi.cosim.fmu.FmuError`, which carries the FMU's log.
"""

from __future__ import annotations

import array
import operator
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description

from airspeed_fdi.cosim.fmu import Fmu, FmuError

_DTYPE = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64,
          "Boolean": np.bool_}


@dataclass(frozen=True)
class Connection:
    """``source`` output feeds ``target`` input, both written ``instance.variable``."""

    source: str
    target: str
    negate: bool = False  #: Boolean only: target = not source

    def split(self) -> tuple[str, str, str, str]:
        src_inst, _, src_var = self.source.partition(".")
        dst_inst, _, dst_var = self.target.partition(".")
        if not src_var or not dst_var:
            raise ValueError(f"connection {self.source} -> {self.target}: write "
                             f"'instance.variable' on both sides")
        return src_inst, src_var, dst_inst, dst_var


def connect_by_name(source: str, target: str, names: Iterable[str]) -> list[Connection]:
    """One connection per name: ``source.name -> target.name``."""
    return [Connection(f"{source}.{n}", f"{target}.{n}") for n in names]


@dataclass
class CoSimResult:
    """Outputs of every FMU at every communication point."""

    time: np.ndarray
    outputs: dict[str, dict[str, np.ndarray]]  #: instance -> variable -> values
    step_size: float
    log: list[str] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)  #: wall time [s] of each phase

    def columns(self) -> dict[str, np.ndarray]:
        """All outputs as flat columns: plain names, ``instance.name`` where names collide."""
        counts: dict[str, int] = {}
        for table in self.outputs.values():
            for name in table:
                counts[name] = counts.get(name, 0) + 1
        out = {"time": self.time}
        for inst, table in self.outputs.items():
            for name, values in table.items():
                out[name if counts[name] == 1 else f"{inst}.{name}"] = values
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write the columns as CSV (:func:`airspeed_fdi.csvio.write_csv`: fmpy's dialect,
        header row, floats at full round-trip precision, Booleans as 0/1)."""
        from airspeed_fdi.csvio import write_csv

        return write_csv(path, self.columns())


class Master:
    """Fixed-step Jacobi master; each :meth:`run` instantiates the FMUs afresh.

    Args:
        fmus: instance name -> .fmu path.
        connections: the connection table.
        step_size: communication step h [s].
    """

    def __init__(self, fmus: Mapping[str, str | Path], connections: Sequence[Connection],
                 step_size: float) -> None:
        if not step_size > 0.0:
            raise ValueError(f"step_size: must be > 0 s, got {step_size!r}")
        self.step_size = float(step_size)
        self.paths = {name: Path(p) for name, p in fmus.items()}
        self.variables = {}
        for name, path in self.paths.items():
            if not path.is_file():
                raise FileNotFoundError(f"{path}: no such FMU (run `python build_fmu.py`)")
            md = read_model_description(str(path))
            self.variables[name] = {v.name: v for v in md.modelVariables}
        self.connections = list(connections)
        for con in self.connections:
            src_inst, src_var, dst_inst, dst_var = con.split()
            for inst, var, causality in ((src_inst, src_var, "output"),
                                         (dst_inst, dst_var, "input")):
                if inst not in self.variables:
                    raise ValueError(f"connection {con.source} -> {con.target}: no FMU "
                                     f"instance {inst!r} (have {', '.join(self.variables)})")
                v = self.variables[inst].get(var)
                if v is None:
                    raise ValueError(f"connection {con.source} -> {con.target}: "
                                     f"{self.paths[inst].name} has no variable {var!r}")
                if v.causality != causality:
                    raise ValueError(f"connection {con.source} -> {con.target}: {inst}.{var} "
                                     f"is an {v.causality}, not an {causality}")
            if con.negate and self.variables[src_inst][src_var].type != "Boolean":
                raise ValueError(f"connection {con.source} -> {con.target}: only a Boolean "
                                 f"can be negated")

    def run(self, stop_time: float, parameters: Mapping[str, Mapping[str, Any]] | None = None,
            start_time: float = 0.0) -> CoSimResult:
        """Initialise every FMU with its ``parameters`` and step to ``stop_time`` [s].

        The number of steps is ``round((stop_time - start_time) / step_size)``; the FMUs are
        terminated and freed at the end, also when a call fails (FmuError is re-raised).
        """
        parameters = parameters or {}
        unknown = sorted(set(parameters) - set(self.paths))
        if unknown:
            raise ValueError(f"parameters for unknown FMU instance(s): {', '.join(unknown)}")
        n_steps = int(round((stop_time - start_time) / self.step_size))
        if n_steps < 1:
            raise ValueError(f"stop_time {stop_time!r}: less than one step of "
                             f"{self.step_size} s after start_time {start_time!r}")
        fmus: dict[str, Fmu] = {}
        t0 = time.perf_counter()
        try:
            for name, path in self.paths.items():
                fmus[name] = Fmu(path, name)
                fmus[name].initialize(parameters.get(name), start_time, stop_time)
            t1 = time.perf_counter()
            result = self._loop(fmus, start_time, n_steps)
            result.timing = {"initialize": t1 - t0, "steps": time.perf_counter() - t1}
            return result
        finally:
            for fmu in fmus.values():
                fmu.close()

    def _loop(self, fmus: dict[str, Fmu], start_time: float, n_steps: int) -> CoSimResult:
        h = self.step_size
        names = {inst: fmu.stream_order(fmu.names("output")) for inst, fmu in fmus.items()}
        readers = {inst: fmu.reader(names[inst]) for inst, fmu in fmus.items()}
        # per target FMU: (input names, [(source instance, source index, negate)])
        plan: dict[str, tuple[list[str], list[tuple[str, int, bool]]]] = {}
        for con in self.connections:
            src_inst, src_var, dst_inst, dst_var = con.split()
            inputs, sources = plan.setdefault(dst_inst, ([], []))
            inputs.append(dst_var)
            sources.append((src_inst, names[src_inst].index(src_var), con.negate))
        order = list(fmus)
        # per target: its writer (an input type is set only when one of its values changed:
        # nothing else sets these inputs) and the function picking its values from the
        # sources' current outputs (one itemgetter when they come from one FMU unnegated)
        writers = [(fmus[inst].writer(inputs, only_changed=True), _picker(sources, order))
                   for inst, (inputs, sources) in plan.items()]
        steppers = [fmu.stepper() for fmu in fmus.values()]
        read_all = [readers[inst] for inst in order]
        current = [read() for read in read_all]  # the outputs at t_k, in ``order``
        # the rows of each FMU, appended to one flat float array: no Python object per row
        # for the garbage collector to walk (lists of rows cost ~10 % of the loop in
        # collections); Integer and Boolean values are exact in float64
        tables = [array.array("d", row) for row in current]
        for k in range(n_steps):
            for write, pick in writers:
                write(pick(current))
            t_k = start_time + k * h
            for step in steppers:
                step(t_k, h)
            current = [read() for read in read_all]
            for table, row in zip(tables, current, strict=True):
                table.extend(row)
        t = start_time + h * np.arange(n_steps + 1)
        outputs = {}
        for inst, data in zip(order, tables, strict=True):
            fmu = fmus[inst]
            block = np.frombuffer(data, dtype=np.float64).reshape(n_steps + 1,
                                                                   len(names[inst]))
            outputs[inst] = {name: block[:, j].astype(_DTYPE.get(fmu.variable(name).type,
                                                                 np.float64))
                             for j, name in enumerate(names[inst])}
        log = [str(r) for fmu in fmus.values() for r in fmu.log]
        return CoSimResult(t, outputs, h, log)


def _picker(sources: Sequence[tuple[str, int, bool]], order: Sequence[str]
            ) -> Callable[[Sequence[Sequence[Any]]], Sequence[Any]]:
    """The function giving a target's input values from the current outputs of every FMU
    (``current[i]``: the outputs of ``order[i]``), for ``sources`` = [(source instance,
    index in its outputs, negate)] in the target's input order."""
    where = [(order.index(inst), i, neg) for inst, i, neg in sources]
    first = where[0][0]
    if all(inst == first and not neg for inst, _, neg in where):
        pick = operator.itemgetter(*(i for _, i, _ in where))
        if len(where) == 1:
            return lambda current: (pick(current[first]),)
        return lambda current: pick(current[first])
    return lambda current: [(not current[s][i]) if neg else current[s][i]
                            for s, i, neg in where]


__all__ = ["Connection", "CoSimResult", "FmuError", "Master", "connect_by_name"]
