"""A thin wrapper over fmpy's ``FMU2Slave``: variables by name, the FMU's log, one error type.

:class:`Fmu` mirrors the FMI 2.0 co-simulation calls (``instantiate``, ``setup_experiment``,
``enter_initialization_mode``, ``do_step`` ...) under snake_case names; every failing call
raises :class:`FmuError`, which carries the call, its status and the FMU's last log lines.
An FMU that logs a message at status error while returning fmi2OK (the airspeed-fdi slaves
do that where pythonfmu cannot return an error, e.g. for an invalid parameter at
exitInitializationMode) fails the same way.  ``reader``/``writer`` give preallocated
fast paths for the stepping loop.
"""

from __future__ import annotations

import ctypes
import itertools
import operator
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Integer,
    fmi2Real,
    fmi2ValueReference,
    free,
)

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
ERROR = 3  # fmi2Error
FATAL = 4  # fmi2Fatal
_CTYPE = {"Real": fmi2Real, "Integer": fmi2Integer, "Enumeration": fmi2Integer,
          "Boolean": fmi2Boolean}
_TYPE_ORDER = ("Real", "Integer", "Boolean")
#: a C function returning int whose arguments ctypes passes as given (ctypes objects)
_RAW_FUNCTION = ctypes.CFUNCTYPE(ctypes.c_int)


@dataclass(frozen=True)
class LogRecord:
    """One message an FMU sent to the logger callback."""

    instance: str
    status: int
    category: str
    message: str

    def __str__(self) -> str:
        return f"[{STATUS[self.status] if self.status < len(STATUS) else self.status}] " \
               f"{self.instance}: {self.message}"


class FmuError(RuntimeError):
    """An FMI call failed (status discard, error or fatal, or an error was logged)."""

    def __init__(self, instance: str, call: str, status: int,
                 log: Sequence[LogRecord] = ()) -> None:
        self.instance, self.call, self.status, self.log = instance, call, status, list(log)
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        text = f"{instance}: {call} failed with status {label}"
        errors = [r for r in self.log if r.status >= ERROR] or self.log
        if errors:
            text += "; FMU log:\n" + "\n".join(f"  {line}" for r in errors[-8:]
                                               for line in str(r).splitlines())
        super().__init__(text)


# fmpy's native logger proxy (which formats the variadic message) keeps ONE Python logger in
# a global of its shared library: the last one registered receives the messages of every
# FMU in the process, and if that callback object is freed the proxy calls freed memory.
# So there is one logger for the process, created once and never freed, and each Fmu is
# told apart by the componentEnvironment pointer it passes to fmi2Instantiate.
_LOGS: dict[int, tuple[str, list[LogRecord]]] = {}
_KEYS = itertools.count(1)


def _dispatch(env: Any, instance: bytes, status: int, category: bytes,
              message: bytes) -> None:
    record = LogRecord((instance or b"").decode(errors="replace"), status,
                       (category or b"").decode(errors="replace"),
                       (message or b"").decode(errors="replace"))
    target = _LOGS.get(env or 0)
    if target is None:  # an FMU not instantiated through Fmu (fmpy.ssp, simulate_fmu)
        print(record)
    else:
        target[1].append(record)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
# libc's calloc and free as plain C function pointers (no Python thunk, never freed)
_ALLOCATE = ctypes.cast(calloc, fmi2CallbackAllocateMemoryTYPE)
_FREE = ctypes.cast(free, fmi2CallbackFreeMemoryTYPE)


def _finalize_pythonfmu(dll: Any) -> None:
    """Release pythonfmu's interpreter state while its library is still loaded.

    pythonfmu 0.7 keeps it in a static shared_ptr that the C++ runtime destroys at process
    exit, after which the library's destructor function resets the same pointer again: a
    double delete that corrupts the heap (valgrind: invalid read in
    finalizePythonInterpreter) and aborts a fraction of the processes at exit.  Resetting
    it here, once this Fmu's private copy of the library has no instance left, makes both
    exit-time steps no-ops; a later fmi2Instantiate creates a new state.
    """
    try:
        finalize = dll.finalizePythonInterpreter
    except AttributeError:  # not a pythonfmu FMU
        return
    finalize.restype = None
    finalize()


#: what an airspeed-fdi FMU bundles in resources/ that is never read in this process: its
#: copy of the airspeed_fdi package (this process imported airspeed_fdi, so the slave's
#: ``import airspeed_fdi`` gets that one: FMI_NOTES trap 2, checked by the slave against its
#: modelDescription.xml) and the numba kernel seed (read by ``airspeed_fdi._numba_cache``
#: beside the package that was imported).  Not extracting them (268 of ~290 files, 8.1 of
#: 8.9 MB) takes 0.05-0.1 s off each instantiation and as much off removing the folder.
_NOT_READ_HERE = ("resources/airspeed_fdi/", "resources/numba_seed/")


def _read_in_this_process(name: str) -> bool:
    return not name.startswith(_NOT_READ_HERE)


def _group(kinds: Sequence[str]) -> dict[str, list[int]]:
    groups: dict[str, list[int]] = {}
    for i, kind in enumerate(kinds):
        groups.setdefault("Integer" if kind == "Enumeration" else kind, []).append(i)
    return groups


class Fmu:
    """One instance of an FMI 2.0 co-simulation FMU.

    Args:
        path: the .fmu file.
        instance_name: defaults to the model identifier.
        debug_logging: ``loggingOn`` of fmi2Instantiate; pythonfmu forwards no message at all
            (not even errors) without it, so it is on by default.
    """

    def __init__(self, path: str | Path, instance_name: str | None = None, *,
                 debug_logging: bool = True) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such FMU (run `python build_fmu.py`)")
        self.model_description = md = read_model_description(str(self.path))
        if md.coSimulation is None:
            raise ValueError(f"{self.path}: not a co-simulation FMU")
        self.name = instance_name or md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in md.modelVariables}
        self.log: list[LogRecord] = []
        self.debug_logging = debug_logging
        self._unzip_dir = extract(str(self.path), include=_read_in_this_process)
        self._slave = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                                modelIdentifier=md.coSimulation.modelIdentifier,
                                instanceName=self.name)
        self._callbacks = self._make_callbacks()
        self._state = "loaded"  # loaded -> instantiated -> (fatal) -> freed

    # ------------------------------------------------------------------ plumbing
    def _make_callbacks(self) -> fmi2CallbackFunctions:
        from fmpy.logging import addLoggerProxy

        self._log_key = next(_KEYS)
        _LOGS[self._log_key] = (self.name, self.log)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _LOGGER
        callbacks.allocateMemory = _ALLOCATE
        callbacks.freeMemory = _FREE
        callbacks.componentEnvironment = self._log_key
        addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    def _call(self, call: str, fn: Callable[..., Any], *args: Any,
              check_log: bool = True) -> Any:
        n_log = len(self.log)
        try:
            result = fn(*args)
        except FMICallException as exc:
            raise self._failed(call, exc) from None
        if check_log:
            logged = [r.status for r in self.log[n_log:] if r.status >= ERROR]
            if logged:
                raise FmuError(self.name, call, max(logged), self.log)
        return result

    def variable(self, name: str) -> Any:
        try:
            return self.variables[name]
        except KeyError:
            raise KeyError(f"{self.name}: no variable {name!r} in {self.path.name}") from None

    def names(self, causality: str) -> list[str]:
        """Variable names with this causality, in modelDescription order."""
        return [v.name for v in self.variables.values() if v.causality == causality]

    # ------------------------------------------------------------------ FMI calls
    def instantiate(self) -> None:
        n_log = len(self.log)
        try:
            self._slave.instantiate(callbacks=self._callbacks, loggingOn=self.debug_logging)
        except Exception:
            raise FmuError(self.name, "fmi2Instantiate", FATAL, self.log[n_log:]) from None
        self._state = "instantiated"

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        self._call("fmi2SetupExperiment", self._slave.setupExperiment, None, start_time,
                   stop_time)

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)

    def do_step(self, current_time: float, step_size: float) -> None:
        self._call("fmi2DoStep", self._slave.doStep, current_time, step_size)

    def terminate(self) -> None:
        self._call("fmi2Terminate", self._slave.terminate)

    def reset(self) -> None:
        self._call("fmi2Reset", self._slave.reset)

    def get_state(self) -> Any:
        return self._call("fmi2GetFMUstate", self._slave.getFMUstate)

    def set_state(self, state: Any) -> None:
        self._call("fmi2SetFMUstate", self._slave.setFMUstate, state)

    def free_state(self, state: Any) -> None:
        self._call("fmi2FreeFMUstate", self._slave.freeFMUstate, state)

    def serialize_state(self, state: Any) -> bytes:
        return self._call("fmi2SerializeFMUstate", self._slave.serializeFMUstate, state)

    def deserialize_state(self, data: bytes) -> Any:
        return self._call("fmi2DeSerializeFMUstate", self._slave.deSerializeFMUstate, data)

    def initialize(self, parameters: Mapping[str, Any] | None = None, start_time: float = 0.0,
                   stop_time: float | None = None) -> None:
        """instantiate, setupExperiment, set ``parameters``, enter and exit initialisation."""
        self.instantiate()
        self.setup_experiment(start_time, stop_time)
        if parameters:
            self.set(parameters)
        self.enter_initialization_mode()
        self.exit_initialization_mode()

    def close(self) -> None:
        """Terminate and free the instance (not after fmi2Fatal) and remove the unzip folder."""
        if self._state == "instantiated":
            try:
                self._slave.terminate()
            except FMICallException:
                pass
            self._slave.fmi2FreeInstance(self._slave.component)
            _finalize_pythonfmu(self._slave.dll)
            self._slave.freeLibrary()
        # after fmi2Fatal no FMI function may be called: the instance is left as it is
        self._state = "freed"
        _LOGS.pop(self._log_key, None)
        shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self) -> Fmu:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ values by name
    def _coerce(self, v: Any, value: Any) -> Any:
        if v.type == "Enumeration" and isinstance(value, str):
            items = {item.name: int(item.value) for item in v.declaredType.items}
            if value not in items:
                raise ValueError(f"{self.name}.{v.name}: {value!r} is not one of "
                                 f"{', '.join(items)}")
            return items[value]
        if v.type in ("Integer", "Enumeration"):
            if isinstance(value, bool) or int(value) != value:
                raise ValueError(f"{self.name}.{v.name}: expected an integer, got {value!r}")
            return int(value)
        if v.type == "Boolean":
            return bool(value)
        if v.type == "String":
            return str(value)
        return float(value)

    def set(self, values: Mapping[str, Any]) -> None:
        """Set variables by name (an enumeration also takes its item name)."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            v = self.variable(name)
            kind = "Integer" if v.type == "Enumeration" else v.type
            vrs, vals = by_type.setdefault(kind, ([], []))
            vrs.append(v.valueReference)
            vals.append(self._coerce(v, value))
        setters = {"Real": self._slave.setReal, "Integer": self._slave.setInteger,
                   "Boolean": self._slave.setBoolean, "String": self._slave.setString}
        for kind, (vrs, vals) in by_type.items():
            self._call(f"fmi2Set{kind}", setters[kind], vrs, vals)

    def get(self, names: Iterable[str]) -> dict[str, Any]:
        """Current values by name (Booleans as bool, strings decoded)."""
        names = list(names)
        out: dict[str, Any] = {}
        getters = {"Real": self._slave.getReal, "Integer": self._slave.getInteger,
                   "Enumeration": self._slave.getInteger, "Boolean": self._slave.getBoolean,
                   "String": self._slave.getString}
        for name in names:
            v = self.variable(name)
            value = self._call(f"fmi2Get{v.type}", getters[v.type], [v.valueReference])[0]
            if v.type == "Boolean":
                value = bool(value)
            elif v.type == "String":
                value = value.decode() if isinstance(value, bytes) else value
            out[name] = value
        return out

    # ------------------------------------------------------------------ fast paths
    # The stepping loop calls the shared library's functions directly with preallocated
    # arrays; call them after instantiate.  fmpy's wrappers cost a few microseconds per call,
    # and even its bare function pointers convert every argument through their ``argtypes``
    # (~0.5 us a call): the fast paths use a second pointer to the same function without
    # argtypes and pass ready-made ctypes arguments of the exact C types.
    def _raw_function(self, call: str) -> Any:
        """``call`` of this FMU's library as a function pointer without argument conversion
        (the arguments must be ctypes objects of the C types; returns the fmi2Status)."""
        address = ctypes.cast(self._slave._functions[call], ctypes.c_void_p).value
        fn = _RAW_FUNCTION(address)
        fn.restype = ctypes.c_int
        return fn

    def reader(self, names: Sequence[str]) -> Callable[[], list[Any]]:
        """A function returning the current values of ``names`` (Real/Integer/Boolean/enum)
        with one FMI call per type; Booleans come back as 0/1 ints.  Fastest when the names
        are grouped by type (as :meth:`stream_order` sorts them)."""
        calls = self._prepare(names, "Get")
        grouped = [i for *_, idx, _ in calls for i in idx] == list(range(len(names)))
        component = ctypes.c_void_p(self._slave.component)
        raw = [(self._raw_function(call), vrs, ctypes.c_size_t(n), buf, idx, call)
               for _, _, vrs, n, buf, idx, call in calls]

        def read_grouped() -> list[Any]:
            out: list[Any] = []
            for fn, vrs, n, buf, _, call in raw:
                status = fn(component, vrs, n, buf)
                if status > 1:
                    raise self._failed(call, status)
                out += buf[:]
            return out

        def read() -> list[Any]:
            out: list[Any] = [None] * len(names)
            for fn, vrs, n, buf, idx, call in raw:
                status = fn(component, vrs, n, buf)
                if status > 1:
                    raise self._failed(call, status)
                for i, value in zip(idx, buf[:], strict=True):
                    out[i] = value
            return out

        return read_grouped if grouped else read

    def writer(self, names: Sequence[str], *, only_changed: bool = False
               ) -> Callable[[Sequence[Any]], None]:
        """A function setting ``names`` from a sequence of values, one FMI call per type.

        ``only_changed``: skip the call of a type whose values all equal those this writer
        set last (an FMU keeps an input's value until it is set again).  Only for a writer
        that alone sets these inputs (no other set, no fmi2SetFMUstate in between).
        """
        component = ctypes.c_void_p(self._slave.component)
        convert = {"fmi2SetReal": float, "fmi2SetInteger": int, "fmi2SetBoolean": bool}
        raw = []
        for _, _, vrs, n, buf, idx, call in self._prepare(names, "Set"):
            pick = operator.itemgetter(*idx) if len(idx) > 1 else (
                lambda values, i=idx[0]: (values[i],))
            raw.append((self._raw_function(call), vrs, ctypes.c_size_t(n), buf, pick,
                        convert[call], call, [None]))

        def write(values: Sequence[Any]) -> None:
            for fn, vrs, n, buf, pick, conv, call, last in raw:
                new = [*map(conv, pick(values))]
                if only_changed:
                    if new == last[0]:
                        continue
                    last[0] = new
                buf[:] = new
                status = fn(component, vrs, n, buf)
                if status > 1:
                    last[0] = None
                    raise self._failed(call, status)

        return write

    def stepper(self) -> Callable[[float, float], None]:
        """A function doing one doStep with minimal overhead (raises FmuError on failure)."""
        fn, component = self._raw_function("fmi2DoStep"), ctypes.c_void_p(self._slave.component)
        c_double, no_set_prior_state = ctypes.c_double, ctypes.c_int(1)

        def step(current_time: float, step_size: float) -> None:
            status = fn(component, c_double(current_time), c_double(step_size),
                        no_set_prior_state)
            if status > 1:
                raise self._failed("fmi2DoStep", status)

        return step

    def stream_order(self, names: Iterable[str]) -> list[str]:
        """``names`` grouped by FMI type (Real, Integer/enumeration, Boolean), order kept."""
        rank = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}
        return sorted(names, key=lambda n: rank.get(self.variable(n).type, 3))

    def _prepare(self, names: Sequence[str], direction: str) -> list[tuple[Any, ...]]:
        variables = [self.variable(n) for n in names]
        calls = []
        for kind, idx in _group([v.type for v in variables]).items():
            if kind not in _CTYPE:
                raise ValueError(f"{self.name}: cannot stream {kind} variables")
            vrs = (fmi2ValueReference * len(idx))(*(variables[i].valueReference for i in idx))
            buf = (_CTYPE[kind] * len(idx))()
            call = f"fmi2{direction}{kind}"
            calls.append((self._slave._functions[call], self._slave.component, vrs, len(idx),
                          buf, idx, call))
        return calls

    def _failed(self, call: str, status: int | FMICallException) -> FmuError:
        if isinstance(status, FMICallException):
            status = status.status
        if status >= FATAL:
            self._state = "fatal"
        return FmuError(self.name, call, status, self.log)
