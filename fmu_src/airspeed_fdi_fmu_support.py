"""What the airspeed-fdi slaves share: registration from the variable tables, an interface
check against the FMU's own modelDescription.xml, the full FMU state as a pickle, and one
error path that never lets a Python exception reach pythonfmu.

Why the last point: pythonfmu 0.7 turns an exception escaping any slave method into
fmi2Fatal and releases the Python instance; freeing that FMU instance later releases it a
second time and crashes the host process (measured: segfault on fmi2FreeInstance once two
instances exist).  So every method pythonfmu calls is guarded here: a failure is logged at
status error with the Python message and traceback, the instance is marked failed, and each
later doStep is refused (fmi2Error with the shim, else fmi2Discard) naming the failure.

The statuses: pythonfmu 0.7 cannot return fmi2Error (an exception becomes fmi2Fatal, a
refused doStep fmi2Discard) and forwards messages only with loggingOn.  The FMU's linux64
binary is therefore a small shim over pythonfmu's (``fmi2_status_shim.c``): a failure is
reported to it with :meth:`GuardedSlave.report` and the current FMI call returns fmi2Error,
the message going to the host's logger.  Where the shim is absent (win64), the same message
is logged through pythonfmu and a refused step is fmi2Discard.

Travels in each FMU's ``resources/`` next to the slave script (a module name unique to this
project, FMI_NOTES trap 2).  It defines no Fmi2Slave subclass, so pythonfmu finds exactly one
slave class per script.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import operator
import pickle
import sys
import traceback
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_FMI_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_HERE = Path(__file__).resolve().parent


class StepRefused(ValueError):
    """A doStep request the slave cannot honour (step size): fmi2Error for that call only;
    the instance stays as it was and the next valid step proceeds."""


def _status_reporter(resources: str | None, model_identifier: str) -> Any:
    """The shim's ``airspeed_fdi_report(status, message)``, or None without the shim."""
    if not resources or not sys.platform.startswith("linux"):
        return None
    binary = Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"
    if not binary.is_file():
        return None
    try:
        fn = ctypes.CDLL(str(binary)).airspeed_fdi_report  # the already loaded library
    except (OSError, AttributeError):
        return None  # pythonfmu's own binary: no shim
    fn.argtypes = (ctypes.c_int, ctypes.c_char_p)
    fn.restype = ctypes.c_int
    return fn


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
    slave._variabilities = {v.name: v.variability for v in variables
                            if v.causality == "parameter"}
    # value reference -> attribute name, per FMI type, for the fast get/set paths
    slave._names_by_type = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
    slave._inputs_by_type = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
    for vr, var in slave.vars.items():
        kind = slave._variable_kinds[var.name]
        slave._names_by_type[kind][vr] = var.name
        if var.name not in slave._variabilities:
            slave._inputs_by_type[kind][vr] = var.name
    # per value-reference list (as a tuple): the getter / the attribute names, built once
    slave._get_cache = {kind: {} for kind in slave._names_by_type}
    slave._set_cache = {(kind, initialized): {} for kind in slave._names_by_type
                        for initialized in (False, True)}


def compile_off_the_call_stack(fn: Any, *args: Any) -> Any:
    """Run ``fn(*args)`` in a short-lived Python thread and return its result (re-raising
    its exception).

    Used for the warm-up that makes numba compile (or load) the library's kernels at
    instantiation.  It was introduced against the exit abort (``corrupted double-linked
    list``), which came less often with the compile in a thread (7 of 10 FMU2Slave
    processes aborted with it inside pythonfmu's call, 0 of 10 in a thread), probably
    because the compile's allocations then went to another malloc arena.  The abort's cause
    turned out to be pythonfmu's exit path (a use-after-free at every exit, see
    fmi2_status_shim.c), fixed in the shim; the thread is kept because it keeps numba's
    compiler off pythonfmu's call stack at no cost.  The kernels, once compiled, run in the
    host's thread.
    """
    import threading

    result: dict[str, Any] = {}

    def target() -> None:
        try:
            result["value"] = fn(*args)
        except BaseException as exc:  # handed to the calling thread
            result["error"] = exc

    thread = threading.Thread(target=target, name="airspeed-fdi-fmu-warm-up")
    thread.start()
    thread.join()
    if "error" in result:
        raise result["error"]
    return result.get("value")


#: the scipy modules numba's BLAS probe imports, by their names in ``scipy/linalg``
_CYTHON_LINALG = ("cython_blas", "cython_lapack")


@contextlib.contextmanager
def numba_blas_probe_without_scipy_linalg() -> Iterator[None]:
    """Within: scipy's ``cython_blas`` and ``cython_lapack`` are importable without the
    ``scipy.linalg`` package (each loaded alone from its file); after: their names are removed
    from ``sys.modules`` again.

    Why: numba's first compile or cache load in a process initialises its CPU target, whose
    ``numba.np.arraymath`` probes for BLAS at import with ``import scipy.linalg.cython_blas``.
    That imports the whole ``scipy.linalg`` package first (0.15-0.2 s here, most of it
    scipy's array-API layer), which the diagnoser never uses: a quarter of a warm
    instantiation.  The two Cython modules alone take ~3 ms.  Nothing changes for numba
    (the same extension modules: BLAS is found) nor for the host: a later ``import
    scipy.linalg.cython_blas`` imports the package as usual and gets the same module object
    (an extension module is initialised once per process).  A no-op when ``scipy.linalg``
    is imported already; where scipy's layout differs numba imports it as before.
    """
    import importlib.machinery
    import importlib.util

    loaded: dict[str, Any] = {}
    try:
        scipy_spec = None if "scipy.linalg" in sys.modules else importlib.util.find_spec("scipy")
        folders = [str(Path(f) / "linalg")
                   for f in (scipy_spec.submodule_search_locations or ())] if scipy_spec else []
        for name in _CYTHON_LINALG if folders else ():
            full = f"scipy.linalg.{name}"
            found = importlib.machinery.PathFinder.find_spec(name, folders)
            if full in sys.modules or found is None or found.origin is None:
                break
            spec = importlib.util.spec_from_file_location(full, found.origin)
            module = importlib.util.module_from_spec(spec)
            sys.modules[full] = loaded[full] = module
            spec.loader.exec_module(module)
    except Exception:  # noqa: BLE001 - another scipy: numba imports scipy.linalg itself
        pass
    try:
        yield
    finally:
        for full, module in loaded.items():
            if sys.modules.get(full) is module:
                del sys.modules[full]


def in_fmu(slave: Any) -> bool:
    """The slave runs from an FMU's resources/ (False when pythonfmu's builder instantiates
    it from the script's folder to write the modelDescription).  Told by pythonfmu's
    ``resources/slavemodule.txt``: fmpy's ``simulate_fmu`` extracts only resources/ and
    binaries/, so modelDescription.xml is not always beside them."""
    return bool(slave.resources) and (Path(slave.resources) / "slavemodule.txt").is_file()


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


def _one_item(name: str, values: dict[str, Any]) -> tuple[Any]:
    return (values[name],)


def _no_items(values: dict[str, Any]) -> tuple[()]:
    return ()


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
    initialized = False  #: exitInitializationMode succeeded: fixed parameters are locked
    _reporter: Any = None

    def initialize(self) -> None:
        """Called by exitInitializationMode; raise ValueError naming a bad parameter."""

    def advance(self, current_time: float, step_size: float) -> None:
        raise NotImplementedError

    def tune(self, changes: dict[str, Any]) -> None:
        """Apply tunable parameters set after initialisation (``name -> new value``); raise
        ValueError naming a bad value (nothing is applied then)."""
        raise ValueError(f"{', '.join(changes)}: no tunable parameters")

    # ------------------------------------------------------------------ error path
    def report(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        """Make the current FMI call return ``status`` (fmi2Error) with ``message``.

        Through the status shim when the FMU has it (the message reaches the host's logger
        whatever loggingOn); otherwise logged through pythonfmu (status unchanged)."""
        if self._reporter is None:
            self._reporter = _status_reporter(self.resources, type(self).__name__) or False
        if self._reporter and self._reporter(int(status), message.encode("utf-8",
                                                                       "replace")) == 0:
            return
        self.log(message, status)

    def _fail(self, where: str, exc: BaseException, permanent: bool = False) -> None:
        self.failure = f"{where}: {type(exc).__name__}: {exc}"
        self._failure_permanent = self._failure_permanent or permanent
        self.report(describe_exception(where, exc))

    def _guard(self, where: str, fn: Any, *args: Any, default: Any = None) -> Any:
        try:
            return fn(*args)
        except Exception as exc:  # never let an exception reach pythonfmu (see module doc)
            self._fail(where, exc)
            return default

    def exit_initialization_mode(self) -> None:
        try:
            self.initialize()
        except ValueError as exc:  # a bad parameter: its message names it and the bound
            self.failure = f"exitInitializationMode: {exc}"
            self._failure_permanent = True
            self.report(f"exitInitializationMode: {exc}")
        except Exception as exc:
            self._fail("exitInitializationMode", exc, permanent=True)
        else:
            self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failure is not None:
            self.report(f"doStep(t={current_time:g} s) refused: {self.failure}")
            return False
        try:
            self.advance(current_time, step_size)
        except StepRefused as exc:  # nothing was changed: the next valid step proceeds
            self.report(f"doStep(t={current_time:g} s, h={step_size:g} s) refused: {exc}")
            return False
        except Exception as exc:
            self._fail(f"doStep(t={current_time:g} s, h={step_size:g} s)", exc)
            return False
        return True

    # ------------------------------------------------------------------ guarded get/set
    # Fast paths: per value-reference list, an ``operator.itemgetter`` over the instance's
    # ``__dict__`` built once (one C call for all the names; pythonfmu's own get/set go
    # through a lambda and an isinstance test per variable) and the values converted with
    # one ``map``; setting is one ``dict.update``.  Anything else takes the general path,
    # which is exactly the former one: a value reference unknown or of the wrong type falls
    # back to pythonfmu's method for its error message, and after initialisation the fast
    # set path holds the inputs only (a parameter goes through _set_parameters).  A name the
    # class also defines (a property would bypass ``__dict__``) never takes the fast path.
    _CACHE_LIMIT = 1024  #: value-reference lists remembered per FMI type (then forgotten)

    def _fast_names(self, names: dict[int, str], key: tuple[int, ...]) -> tuple[str, ...] | None:
        """The attribute names of ``key`` when all are plain instance attributes, else None."""
        try:
            attrs = tuple(names[vr] for vr in key)
        except KeyError:
            return None
        cls, values = type(self), self.__dict__
        if any(hasattr(cls, a) or a not in values for a in attrs):
            return None
        return attrs

    def _getter(self, kind: str, key: tuple[int, ...]) -> Any:
        """The function ``__dict__ -> values of key``, cached (False: the general path)."""
        attrs = self._fast_names(self._names_by_type[kind], key)
        if attrs is None:
            getter: Any = False
        elif len(attrs) == 1:  # itemgetter of one name returns the value, not a tuple
            getter = functools.partial(_one_item, attrs[0])
        else:
            getter = operator.itemgetter(*attrs) if attrs else _no_items
        cache = self._get_cache[kind]
        if len(cache) >= self._CACHE_LIMIT:
            cache.clear()
        cache[key] = getter
        return getter

    def _get(self, kind: str, convert: Any, vrs: list[int], default: Any) -> list[Any]:
        key = tuple(vrs)
        getter = self._get_cache[kind].get(key)
        if getter is None:
            getter = self._getter(kind, key)
        if getter:
            try:
                return [*map(convert, getter(self.__dict__))]
            except Exception:  # noqa: BLE001 - the general path below says what is wrong
                pass
        names = self._names_by_type[kind]
        try:
            return [convert(getattr(self, names[vr])) for vr in vrs]
        except Exception:
            fallback = getattr(super(), f"get_{kind.lower()}")
            return self._guard(f"fmi2Get{kind}", fallback, vrs, default=[default] * len(vrs))

    def _set(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        key = tuple(vrs)
        cache = self._set_cache[kind, self.initialized]
        attrs = cache.get(key)
        if attrs is None:  # False: the general path
            names = (self._inputs_by_type if self.initialized else self._names_by_type)[kind]
            attrs = self._fast_names(names, key) or False
            if len(cache) >= self._CACHE_LIMIT:
                cache.clear()
            cache[key] = attrs
        if attrs and len(attrs) == len(values):
            self.__dict__.update(zip(attrs, values, strict=True))
            return
        self._set_general(kind, vrs, values)

    def _set_general(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        names = (self._inputs_by_type if self.initialized else self._names_by_type)[kind]
        try:
            for vr, value in zip(vrs, values, strict=True):
                setattr(self, names[vr], value)
        except KeyError:
            if self.initialized and all(vr in self._names_by_type[kind] for vr in vrs):
                self._guard(f"fmi2Set{kind}", self._set_parameters, kind, vrs, values)
            else:
                self._guard(f"fmi2Set{kind}", getattr(super(), f"set_{kind.lower()}"), vrs,
                            values)
        except Exception:
            fallback = getattr(super(), f"set_{kind.lower()}")
            self._guard(f"fmi2Set{kind}", fallback, vrs, values)

    def _set_parameters(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        """fmi2Set* after initialisation with a parameter among ``vrs``: inputs are set,
        tunable parameters go to :meth:`tune`, a fixed parameter refuses the whole call."""
        names = self._names_by_type[kind]
        inputs = self._inputs_by_type[kind]
        changes = {}
        for vr, value in zip(vrs, values, strict=True):
            name = names[vr]
            if vr in inputs:
                continue
            if self._variabilities[name] != "tunable":
                tunable = sorted(n for n, v in self._variabilities.items() if v == "tunable")
                self.report(f"fmi2Set{kind}: parameter {name!r} is fixed (FMI 2.0 variability "
                            f"'fixed'): it cannot change after exitInitializationMode; "
                            f"tunable: {', '.join(tunable) or 'none'}; value {value!r} "
                            f"ignored")
                return
            changes[name] = value
        if changes:
            try:
                self.tune(changes)
            except ValueError as exc:
                self.report(f"fmi2Set{kind}: {exc}; value(s) ignored")
                return
        for vr, value in zip(vrs, values, strict=True):
            setattr(self, names[vr], value)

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
