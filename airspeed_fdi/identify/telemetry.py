"""Fault-free telemetry for fitting and calibration: checked, converted, n_prop filled.

Each flight is a telemetry dict with the names of :mod:`airspeed_fdi.signals` (as
:meth:`airspeed_fdi.Diagnoser.run` takes it).  :func:`prepare` checks what the fit and the
calibration need and says in one line what is wrong (which signal, which flight, what was
expected): a missing signal, a signal with too few valid samples, a time base with gaps,
values in another unit (degrees for rad, rpm for rev/s, km/h for m/s).  A flight without
propeller speed but with throttle gets ``n_prop`` from the static throttle map of
:mod:`airspeed_fdi.logs.nprop_fallback`, fitted on the whole flight (it is fault free).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from airspeed_fdi.signals import BY_NAME

#: signals the force balance, the EKF and the observer need (n_prop may come from throttle)
REQUIRED = ("time", "v_pitot", "v_gps", "psi_gps", "theta", "h_p")
MIN_VALID_FRACTION = 0.5  #: a needed signal must be finite on at least half the samples
GAP_FACTOR = 1.5  #: a time step longer than this times the median is a gap
#: (signal, largest credible median |x| in its SI unit, what a larger value looks like)
UNIT_CHECKS = (("v_pitot", 120.0, "km/h or kt"), ("v_gps", 120.0, "km/h or kt"),
               ("theta", 3.2, "degrees"), ("psi_gps", 7.0, "degrees"),
               ("alpha", 1.6, "degrees"), ("n_prop", 1000.0, "rpm"))


class TelemetryError(ValueError):
    """A flight cannot be used: the message names the flight and the signal."""


@dataclass
class Flight:
    """One checked flight: float arrays, its name, and how n_prop was obtained."""

    name: str
    telemetry: dict[str, np.ndarray]
    dt: float
    nprop_map: Any = None  #: the ThrottleMap used when the flight had no propeller speed
    notes: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        t = self.telemetry["time"]
        return float(t[-1] - t[0]) + self.dt if t.size else 0.0


def _expect(sig: str) -> str:
    s = BY_NAME[sig]
    return f"{s.description} in {s.unit or 'no unit'}"


def _column(tel: Mapping[str, Any], sig: str, name: str, n: int | None) -> np.ndarray:
    try:
        x = np.asarray(tel[sig], dtype=float).ravel()
    except (TypeError, ValueError):
        raise TelemetryError(f"{name}: signal {sig!r} is not numeric (expected "
                             f"{_expect(sig)})") from None
    if n is not None and x.size != n:
        raise TelemetryError(f"{name}: signal {sig!r} has {x.size} samples, 'time' has {n}")
    return x


def check_flight(tel: Mapping[str, Any], name: str, dt: float | None = None,
                 need_nprop: bool = True) -> dict[str, np.ndarray]:
    """The flight's signals as float arrays, or TelemetryError naming what is wrong.

    ``need_nprop``: require ``n_prop`` or ``throttle`` (the thrust observer's input).
    """
    if not isinstance(tel, Mapping):
        raise TelemetryError(f"{name}: a flight must be a telemetry dict (signal -> array), "
                             f"got {type(tel).__name__}")
    for sig in REQUIRED:
        if sig not in tel:
            raise TelemetryError(f"{name}: signal {sig!r} is missing (expected "
                                 f"{_expect(sig) if sig != 'time' else 'time in s'})")
    t = _column(tel, "time", name, None)
    if t.size < 20:
        raise TelemetryError(f"{name}: only {t.size} samples; a fit needs minutes of flight")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise TelemetryError(f"{name}: 'time' must be finite and increasing (s)")
    steps = np.diff(t)
    step = float(np.median(steps)) if dt is None else float(dt)
    gaps = np.flatnonzero(steps > GAP_FACTOR * step)
    if gaps.size:
        k = int(gaps[0])
        raise TelemetryError(f"{name}: 'time' has {gaps.size} gap(s), the first of "
                             f"{steps[k]:.3g} s at t = {t[k]:.1f} s (expected a uniform "
                             f"{step:g} s grid; split the flight there, e.g. LOG@START:STOP)")
    out = {"time": t}
    for sig in (*REQUIRED[1:], "n_prop", "throttle", "alpha", "gps_valid"):
        if sig in tel:
            out[sig] = _column(tel, sig, name, t.size)
    for sig in REQUIRED[1:]:
        frac = float(np.mean(np.isfinite(out[sig])))
        if frac < MIN_VALID_FRACTION:
            raise TelemetryError(f"{name}: signal {sig!r} is valid on {100 * frac:.0f} % of "
                                 f"the samples (expected {_expect(sig)} on at least "
                                 f"{100 * MIN_VALID_FRACTION:.0f} %)")
    for sig, limit, looks in UNIT_CHECKS:
        if sig in out and np.isfinite(out[sig]).any():
            med = float(np.nanmedian(np.abs(out[sig])))
            if med > limit:
                raise TelemetryError(f"{name}: signal {sig!r} has median |value| {med:.4g}, "
                                     f"which looks like {looks} (expected {_expect(sig)})")
    has_n = "n_prop" in out and np.mean(np.isfinite(out["n_prop"])) >= MIN_VALID_FRACTION
    has_thr = "throttle" in out and np.mean(np.isfinite(out["throttle"])) >= MIN_VALID_FRACTION
    if need_nprop and not (has_n or has_thr):
        raise TelemetryError(f"{name}: neither 'n_prop' ({_expect('n_prop')}) nor 'throttle' "
                             "(0..1) is logged: the thrust observer (R2) cannot run")
    if not has_n:
        out.pop("n_prop", None)
    return out


def fill_nprop(flight: dict[str, np.ndarray], config: Any, name: str) -> Any:
    """Fill a missing ``n_prop`` from the throttle map fitted on the whole flight (in place).

    Returns the :class:`~airspeed_fdi.logs.nprop_fallback.ThrottleMap`, or None when the
    flight has its own propeller speed.  TelemetryError when the map cannot be fitted.
    """
    from airspeed_fdi.logs.nprop_fallback import fit_throttle_map

    if "n_prop" in flight:
        return None
    t = flight["time"]
    try:
        fmap = fit_throttle_map(flight, config, (float(t[0]), float(t[-1]) + 1.0))
    except ValueError as exc:
        raise TelemetryError(f"{name}: {exc}") from None
    flight["n_prop"] = fmap(flight["throttle"])
    return fmap


def flight_names(n: int, names: Sequence[str] | None) -> list[str]:
    """Names for messages: the given ones, else ``telemetries[i]``."""
    if names is None:
        return [f"telemetries[{i}]" for i in range(n)]
    if len(names) != n:
        raise ValueError(f"names: {len(names)} names for {n} telemetries")
    return [str(x) for x in names]


def prepare(telemetries: Sequence[Mapping[str, Any]], config: Any,
            names: Sequence[str] | None = None, dt: float | None = None) -> list[Flight]:
    """Check every flight and fill n_prop from throttle where it is missing."""
    if isinstance(telemetries, Mapping) or not isinstance(telemetries, Sequence):
        raise TelemetryError("telemetries: expected a list of telemetry dicts (one per "
                             "fault-free flight)")
    if not telemetries:
        raise TelemetryError("telemetries: no flight given")
    flights = []
    for tel, name in zip(telemetries, flight_names(len(telemetries), names), strict=True):
        arrays = check_flight(tel, name, dt)
        step = float(np.median(np.diff(arrays["time"]))) if dt is None else float(dt)
        fmap = fill_nprop(arrays, config, name)
        f = Flight(name, arrays, step, fmap)
        if fmap is not None:
            f.notes.append(f"{name}: no propeller speed; n_prop from throttle, "
                           f"{fmap.describe()['model']}")
        flights.append(f)
    return flights
