"""Pitot faults added to logged data, the paper's Section VIII-C method: the real noise stays.

``v_pitot* = v_pitot + f`` with (45) a step ``f = A_s`` for ``t >= T_f`` or (46) a ramp of
slope ``s_r`` up to ``A_r`` (counted from ``T_f``: (46) writes ``s_r t``; taking t from
the onset keeps f continuous at T_f, as the step/ramp pair in Table III implies).  Both come
from :func:`airspeed_fdi.synthetic.pitot_fault`.  A third kind, ``clog``, models a blocked
pitot (total-pressure port): from ``T_f`` the reading relaxes from the logged value towards
the value it had at ``T_f`` with time constant ``tau``,
``v* = v_0 + (v - v_0) exp(-(t - T_f) / tau)``, so the logged noise fades with it.

Spec strings (the ``--inject`` option), times in s of the table's ``time`` column:
``step:8@600`` (A_s = 8 m/s at 600 s), ``ramp:5,0.35@600`` (A_r = 5 m/s, s_r = 0.35 m/s^2),
``clog@600`` or ``clog:20@600`` (tau = 20 s, default 10 s); amplitudes may be negative.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from airspeed_fdi.synthetic import pitot_fault

KINDS = ("step", "ramp", "clog")
DEFAULT_CLOG_TAU_S = 10.0
_SPEC = re.compile(r"^\s*(step|ramp|clog)\s*(?::\s*([^@]*?))?\s*@\s*([^@]+?)\s*$")


@dataclass(frozen=True)
class FaultSpec:
    """One injected pitot fault."""

    kind: str  #: "step" (45), "ramp" (46) or "clog"
    onset_s: float  #: T_f [s]
    amplitude: float = 0.0  #: A_s or A_r [m/s]
    slope: float = 0.0  #: s_r [m/s^2] (ramp)
    tau_s: float = DEFAULT_CLOG_TAU_S  #: time constant [s] (clog)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"fault kind {self.kind!r} is not one of {', '.join(KINDS)}")
        for name in ("onset_s", "amplitude", "slope", "tau_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"fault {name} must be finite, got {getattr(self, name)!r}")
        if self.onset_s < 0:
            raise ValueError(f"fault onset must be >= 0 s, got {self.onset_s!r}")
        if self.kind == "ramp" and self.slope <= 0:
            raise ValueError(f"ramp slope s_r must be > 0 m/s^2, got {self.slope!r}")
        if self.kind == "clog" and self.tau_s < 0:
            raise ValueError(f"clog time constant must be >= 0 s, got {self.tau_s!r}")

    @property
    def label(self) -> str:
        if self.kind == "step":
            return f"step {self.amplitude:+g} m/s at {self.onset_s:g} s"
        if self.kind == "ramp":
            return (f"ramp to {self.amplitude:+g} m/s at {self.slope:g} m/s^2 from "
                    f"{self.onset_s:g} s")
        return f"clog (tau {self.tau_s:g} s) at {self.onset_s:g} s"

    @property
    def slug(self) -> str:
        """File-name-safe form, e.g. ``step+8@600``."""
        if self.kind == "step":
            return f"step{self.amplitude:+g}@{self.onset_s:g}"
        if self.kind == "ramp":
            return f"ramp{self.amplitude:+g}x{self.slope:g}@{self.onset_s:g}"
        return f"clog{self.tau_s:g}@{self.onset_s:g}"


def parse_fault(text: str) -> FaultSpec:
    """``"step:8@600"`` -> FaultSpec; ValueError naming the spec and the expected form."""
    form = "expected step:A@T, ramp:A,S@T or clog[:TAU]@T (m/s, m/s^2, s)"
    m = _SPEC.match(text)
    if not m:
        raise ValueError(f"fault {text!r}: {form}")
    kind, args, onset = m.group(1), m.group(2), m.group(3)
    try:
        t_f = float(onset)
        values = [float(a) for a in args.split(",")] if args else []
    except ValueError:
        raise ValueError(f"fault {text!r}: {form}") from None
    if kind == "step" and len(values) == 1:
        return FaultSpec("step", t_f, amplitude=values[0])
    if kind == "ramp" and len(values) == 2:
        return FaultSpec("ramp", t_f, amplitude=values[0], slope=values[1])
    if kind == "clog" and len(values) <= 1:
        return FaultSpec("clog", t_f, tau_s=values[0] if values else DEFAULT_CLOG_TAU_S)
    raise ValueError(f"fault {text!r}: {form}")


def fault_signal(spec: FaultSpec, time: np.ndarray, v_pitot: np.ndarray) -> np.ndarray:
    """The additive fault f(t) [m/s] for the logged ``v_pitot`` at ``time`` [s]."""
    t = np.asarray(time, dtype=float)
    if spec.kind == "step":  # (45)
        return pitot_fault(t, "step", spec.onset_s, spec.amplitude)
    if spec.kind == "ramp":  # (46), slope with the sign of A_r
        rate = math.copysign(spec.slope, spec.amplitude) if spec.amplitude else spec.slope
        return pitot_fault(t, "ramp", spec.onset_s, spec.amplitude, rate)
    v = np.asarray(v_pitot, dtype=float)
    after = t >= spec.onset_s
    if not after.any():
        return np.zeros_like(t)
    k0 = int(np.argmax(after))
    known = np.flatnonzero(np.isfinite(v[: k0 + 1]))  # the reading when the port blocks
    v0 = float(v[known[-1]]) if known.size else float(np.nanmean(v[after]))
    decay = np.exp(-(t - spec.onset_s) / spec.tau_s) if spec.tau_s > 0 else 0.0
    target = v0 + (v - v0) * decay
    return np.where(after, target - v, 0.0)


def inject(telemetry: dict[str, np.ndarray], spec: FaultSpec
           ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """A copy of ``telemetry`` with the fault added to ``v_pitot``, and the fault f(t)."""
    f = fault_signal(spec, telemetry["time"], telemetry["v_pitot"])
    out = dict(telemetry)
    out["v_pitot"] = np.asarray(telemetry["v_pitot"], dtype=float) + f
    return out, f
