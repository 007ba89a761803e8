"""Diagnoser passes over fault-free flights with the alarm off, and the config fields that
exist per residual or per statistic (found by name, so a redesign that adds channels is
covered: ``r<i>_ar<j>`` prewhitening coefficients, ``gamma<i>`` thresholds on ``g<i>``)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

NEVER = 1e300  #: a threshold no statistic reaches: no hold and no alarm
_AR = re.compile(r"^(r\d+)_ar(\d+)$")
_GAMMA = re.compile(r"^gamma(\d+)$")


def ar_fields(config: Any) -> dict[str, list[str]]:
    """Residual name -> its prewhitening fields in lag order, e.g. r1 -> [r1_ar1, r1_ar2]."""
    out: dict[str, list[tuple[int, str]]] = {}
    for f in dataclasses.fields(config):
        m = _AR.match(f.name)
        if m:
            out.setdefault(m.group(1), []).append((int(m.group(2)), f.name))
    return {r: [name for _, name in sorted(v)] for r, v in sorted(out.items())}


def gamma_fields(config: Any) -> dict[str, str]:
    """Threshold field -> the statistic it applies to, e.g. gamma1 -> g1."""
    return {f.name: f"g{_GAMMA.match(f.name).group(1)}" for f in dataclasses.fields(config)
            if _GAMMA.match(f.name)}


def field_bounds(config: Any, name: str) -> tuple[float, float]:
    """(min, max) of a config field from its metadata (+-inf where open)."""
    f = {f.name: f for f in dataclasses.fields(config)}[name]
    lo, hi = f.metadata.get("min"), f.metadata.get("max")
    return (-np.inf if lo is None else float(lo), np.inf if hi is None else float(hi))


def free_running(config: Any) -> Any:
    """``config`` with every threshold at NEVER: the statistics of a detector never stopped
    (v2: the clog channel's ``gamma_clog`` too, so that no alarm rolls back or holds an
    estimator)."""
    extra = {"gamma_clog": NEVER} if hasattr(config, "gamma_clog") else {}
    return config.replace(**{g: NEVER for g in gamma_fields(config)}, **extra)


def run_free(config: Any, flights: Sequence[Any]) -> list[dict[str, np.ndarray]]:
    """Diagnoser outputs of each flight (:class:`~airspeed_fdi.identify.telemetry.Flight`)
    with the alarm off."""
    from airspeed_fdi.diagnoser import Diagnoser

    free = free_running(config)
    return [Diagnoser(free).run(f.telemetry, dt=f.dt) for f in flights]


def settled(config: Any, flight: Any, out: dict[str, np.ndarray],
            settle_s: float | None = None) -> np.ndarray:
    """Samples after the estimators settled and the GLRT window filled, inputs valid."""
    t = flight.telemetry["time"]
    settle = config.settle_time if settle_s is None else settle_s
    window = getattr(config, "glrt_window", 0)
    return (t - t[0] >= settle + window * flight.dt) & \
        np.asarray(out["input_ok"], bool)
