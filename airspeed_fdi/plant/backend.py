"""Which implementation of :func:`airspeed_fdi.plant.dynamics.advance` a flight uses.

``"python"`` is the reference (plain floats, no compilation, what the FMU may run);
``"numba"`` compiles the very same source with ``numba.njit`` (same equations, results equal
to the reference to rounding, several times faster); ``"auto"`` takes numba when importable.
Within one process a given backend is deterministic, so a flight and the step-by-step loop
of the same scenario agree bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from airspeed_fdi.plant import dynamics

BACKENDS = ("auto", "python", "numba")
_cache: dict[str, tuple[Callable[..., Any], Callable[..., Any]]] = {}


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def resolve(name: str) -> str:
    """The backend actually used for ``name`` ("auto" -> "numba" or "python")."""
    if name not in BACKENDS:
        raise ValueError(f"backend {name!r} is not one of {', '.join(BACKENDS)}")
    if name == "auto":
        return "numba" if numba_available() else "python"
    if name == "numba" and not numba_available():
        raise ValueError("backend 'numba' requested but numba is not installed")
    return name


def functions(name: str) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """(advance, aero) for backend ``name`` (resolved); compiled once per process."""
    name = resolve(name)
    if name not in _cache:
        if name == "python":
            _cache[name] = (dynamics.advance, dynamics.aero)
        else:
            import numba

            jit = numba.njit(cache=True, fastmath=False)
            # the helpers are inlined at numba-IR level into their callers: the same
            # operations in the same order (bit-identical results), but no 59-float tuple
            # copies per call and the shared sin/cos of aero and derivative computed once
            inline = numba.njit(cache=True, fastmath=False, inline="always")
            forces = inline(dynamics.forces)
            aero = inline(_rebind(dynamics.aero, {"forces": forces}))
            derivative = inline(_rebind(dynamics.derivative, {"forces": forces}))
            add = inline(dynamics._add)
            combine = inline(dynamics._rk4_combine)
            advance = jit(_rebind(dynamics.advance, {"derivative": derivative, "_add": add,
                                                     "_rk4_combine": combine}))
            _cache[name] = (advance, aero)
    return _cache[name]


def _rebind(func: Callable[..., Any], names: dict[str, Any]) -> Callable[..., Any]:
    """A copy of ``func`` whose globals see the compiled helpers in ``names``."""
    import types

    glb = dict(func.__globals__)
    glb.update(names)
    new = types.FunctionType(func.__code__, glb, func.__name__, func.__defaults__,
                             func.__closure__)
    new.__module__ = func.__module__
    new.__qualname__ = func.__qualname__
    return new
