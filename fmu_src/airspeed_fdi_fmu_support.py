"""What the airspeed-fdi slaves share: registration from the variable tables, an interface
check against the FMU's own modelDescription.xml, the full FMU state as a pickle, and one
error path that never lets a Python exception reach pythonfmu.

Why the last point: pythonfmu 0.7 turns an exception escaping any slave method into
fmi2Fatal and releases the Python instance; freeing that FMU instance later releases it a
second time and crashes the host process (measured: segfault on fmi2FreeInstance once two
instances exist).  So every method pythonfmu calls is guarded here: a failure is logged at
status error with the Python message and traceback, the instance is marked failed, and each
later doStep returns fmi2Discard naming the failure.

Travels in each FMU's ``resources/`` next to the slave script (a module name unique to this
project, FMI_NOTES trap 2).  It defines no Fmi2Slave subclass, so pythonfmu finds exactly one
slave class per script.
"""

from __future__ import annotations

import pickle
import traceback
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_FMI_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


def register_variables(slave: Any, variables: Any) -> None:
    """Give ``slave`` one attribute per variable (value = its start) and register each once.

    ``variables`` are :class:`airspeed_fdi.fmi.variables.FmuVariable`.  The attribute has the
    variable's full name, also a dotted one (``fault.type``: ``getattr(slave, "fault.type")``);
    explicit getters and setters keep pythonfmu from binding a dotted name to its last part
    (FMI_NOTES trap 8).
    """
    for v in variables:
        setattr(slave, v.name, v.start)
        kwargs = dict(causality=Fmi2Causality[v.causality],
                      variability=Fmi2Variability[v.variability],
                      description=v.description,
                      getter=lambda name=v.name: getattr(slave, name),
                      setter=lambda value, name=v.name: setattr(slave, name, value))
        if v.initial is not None:
            kwargs["initial"] = Fmi2Initial[v.initial]
        slave.register_variable(_FMI_CLASS[v.kind](v.name, **kwargs), nested=False)
    slave._variable_kinds = {v.name: v.kind for v in variables}
    # value reference -> attribute name, per FMI type, for the fast get/set paths
    slave._names_by_type = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
    for vr, var in slave.vars.items():
        slave._names_by_type[slave._variable_kinds[var.name]][vr] = var.name


def check_interface(slave: Any) -> None:
    """Refuse to instantiate when the registered variables differ from modelDescription.xml.

    Guards FMI_NOTES trap 2: when the host process had already imported another version of
    ``airspeed_fdi``, the slave would run that copy and could register different variables
    (value references would silently point at the wrong variables).  Skipped at build time,
    when there is no modelDescription.xml beside ``resources/`` yet.
    """
    if not slave.resources:
        return
    xml = Path(slave.resources).parent / "modelDescription.xml"
    if not xml.is_file():
        return
    declared = {}
    for sv in ET.parse(xml).getroot().iter("ScalarVariable"):
        declared[sv.get("name")] = (int(sv.get("valueReference")), sv[0].tag)
    registered = {v.name: (vr, slave._variable_kinds[v.name])
                  for vr, v in slave.vars.items()}
    if declared != registered:
        diff = sorted(set(declared.items()) ^ set(registered.items()))[:6]
        import airspeed_fdi

        raise RuntimeError(
            f"{type(slave).__name__}: the variables registered by the slave differ from "
            f"modelDescription.xml (first differences: {diff}); the slave runs airspeed_fdi "
            f"from {Path(airspeed_fdi.__file__).parent}, probably not this FMU's own copy: "
            f"load the FMU in a process that has not imported another airspeed_fdi")


def describe_exception(where: str, exc: BaseException) -> str:
    """A log message with the Python exception and the innermost frames of its traceback."""
    frames = traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-4)
    return f"{where}: {type(exc).__name__}: {exc}\n{''.join(frames).rstrip()}"


class GuardedSlave:
    """Mixin placed before ``Fmi2Slave``: guarded FMI calls and the full FMU state.

    A subclass implements ``initialize()`` (at exitInitializationMode: check the parameters,
    build the library object) and ``advance(current_time, step_size)`` (one doStep).

    The FMU state (fmi2GetFMUstate) is one ``bytes`` pickle of every registered variable and
    of the attributes named in ``state_attributes`` (the library objects: EKF x and P,
    observer, GLRT windows, latches).  pythonfmu's own hooks keep only the registered
    variables and serialise through JSON, which cannot hold numpy (FMI_NOTES trap 7).
    Restoring unpickles a fresh copy, so one saved state can be restored any number of
    times; restoring also clears a failure raised by a step (not one from initialisation).
    """

    state_attributes: tuple[str, ...] = ()
    failure: str | None = None  #: why this instance refuses to step, once something failed
    _failure_permanent = False

    def initialize(self) -> None:
        """Called by exitInitializationMode; raise ValueError naming a bad parameter."""

    def advance(self, current_time: float, step_size: float) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ error path
    def _fail(self, where: str, exc: BaseException, permanent: bool = False) -> None:
        self.failure = f"{where}: {type(exc).__name__}: {exc}"
        self._failure_permanent = self._failure_permanent or permanent
        self.log(describe_exception(where, exc), Fmi2Status.error)

    def _guard(self, where: str, fn: Any, *args: Any, default: Any = None) -> Any:
        try:
            return fn(*args)
        except Exception as exc:  # never let an exception reach pythonfmu (see module doc)
            self._fail(where, exc)
            return default

    def exit_initialization_mode(self) -> None:
        try:
            self.initialize()
        except Exception as exc:
            self._fail("exitInitializationMode", exc, permanent=True)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failure is not None:
            self.log(f"doStep(t={current_time:g} s) refused: {self.failure}",
                     Fmi2Status.error)
            return False
        try:
            self.advance(current_time, step_size)
        except Exception as exc:
            self._fail(f"doStep(t={current_time:g} s, h={step_size:g} s)", exc)
            return False
        return True

    # ------------------------------------------------------------------ guarded get/set
    # Fast paths: one attribute lookup per value reference (pythonfmu's own get/set go
    # through a lambda and an isinstance test per variable); a value reference of the wrong
    # type falls back to pythonfmu's method for its error message.
    def _get(self, kind: str, convert: Any, vrs: list[int], default: Any) -> list[Any]:
        names = self._names_by_type[kind]
        try:
            return [convert(getattr(self, names[vr])) for vr in vrs]
        except Exception:
            fallback = getattr(super(), f"get_{kind.lower()}")
            return self._guard(f"fmi2Get{kind}", fallback, vrs, default=[default] * len(vrs))

    def _set(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        names = self._names_by_type[kind]
        try:
            for vr, value in zip(vrs, values, strict=True):
                setattr(self, names[vr], value)
        except Exception:
            fallback = getattr(super(), f"set_{kind.lower()}")
            self._guard(f"fmi2Set{kind}", fallback, vrs, values)

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get("Real", float, vrs, 0.0)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get("Integer", int, vrs, 0)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get("Boolean", bool, vrs, False)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get("String", str, vrs, "")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set("Real", vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set("Boolean", vrs, values)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set("String", vrs, values)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> bytes:
        return self._guard("fmi2GetFMUstate", self._pickle_state, default=b"")

    def _pickle_state(self) -> bytes:
        values = {v.name: v.getter() for v in self.vars.values()}
        extra = {name: getattr(self, name) for name in self.state_attributes}
        return pickle.dumps((values, extra, self.failure), protocol=pickle.HIGHEST_PROTOCOL)

    def _set_fmu_state(self, state: bytes) -> None:
        self._guard("fmi2SetFMUstate", self._unpickle_state, state)

    def _unpickle_state(self, state: bytes) -> None:
        values, extra, failure = pickle.loads(state)
        for name, value in {**values, **extra}.items():
            setattr(self, name, value)
        if not self._failure_permanent:
            self.failure = failure

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return state

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> bytes:
        return bytes(data)
