"""Propeller and engine: a non-linear k_T(J), k_Q(J), an engine torque map and shaft dynamics.

The propeller is NOT the diagnoser's bilinear model (4). Its coefficients are concave
quadratics in the advance ratio, the shape of the NACA two-blade tests (Lesley 1939, the
paper's Fig. 2): thrust rises from the static value to a blade-stall maximum and falls to zero
near J = 1.35; the linearisation at J = 1 is the bilinear model the diagnoser assumes::

    J = v / (n d_p)                                 advance ratio
    k_T(J) = k_T,0 + k_T,1 J + k_T,2 J^2            thrust coefficient
    k_Q(J) = k_Q,0 + k_Q,1 J + k_Q,2 J^2            torque coefficient
    F_T = k_T rho n^2 d_p^4                          (1)
    Q_p = k_Q rho n^2 d_p^5
    2 pi I dn/dt = Q_e(n, delta) - Q_p - Q_f(n)     shaft torque balance
    Q_e = (f_idle + (1 - f_idle) delta_e) Q_max(n),  Q_max(n) = Q_pk (1 - ((n - n_pk)/n_w)^2)
    d delta_e/dt = (delta_T - delta_e) / tau_e       throttle/carburettor lag
    dm_fuel/dt = -bsfc 2 pi n Q_e                    fuel burn

The values are in ``models/banshee.toml [propulsion]`` with their sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from airspeed_fdi.params import param


@dataclass(frozen=True)
class PropulsionParams:
    """Propeller, engine and fuel-burn parameters (SI units, shaft speed in rev/s)."""

    diameter: float = param(unit="m", description="propeller diameter d_p", lo=0.0,
                            strict_lo=True)
    pitch: float = param(unit="m", description="propeller geometric pitch P_p", lo=0.0,
                         strict_lo=True)
    kt_0: float = param(unit="1", description="k_T(J) constant term")
    kt_1: float = param(unit="1", description="k_T(J) linear term")
    kt_2: float = param(unit="1", description="k_T(J) quadratic term (< 0: concave)", hi=0.0)
    kq_0: float = param(unit="1", description="k_Q(J) constant term")
    kq_1: float = param(unit="1", description="k_Q(J) linear term")
    kq_2: float = param(unit="1", description="k_Q(J) quadratic term (< 0: concave)", hi=0.0)
    j_max: float = param(unit="1", description="advance ratio beyond which coefficients "
                         "are held (deep windmilling)", lo=0.0, strict_lo=True)
    inertia: float = param(unit="kg m2", description="propeller + engine rotating inertia",
                           lo=0.0, strict_lo=True)
    torque_peak: float = param(unit="N m", description="engine full-throttle peak torque Q_pk",
                               lo=0.0, strict_lo=True)
    n_torque_peak: float = param(unit="1/s", description="shaft speed of peak torque n_pk",
                                 lo=0.0, strict_lo=True)
    n_torque_width: float = param(unit="1/s", description="width n_w of the torque curve",
                                  lo=0.0, strict_lo=True)
    idle_fraction: float = param(unit="1", description="torque fraction at zero throttle",
                                 lo=0.0, hi=1.0)
    n_max: float = param(unit="1/s", description="rev limiter: torque cut above this speed",
                         lo=0.0, strict_lo=True)
    friction_0: float = param(unit="N m", description="engine friction torque, constant",
                              lo=0.0)
    friction_1: float = param(unit="N m s", description="engine friction torque per rev/s",
                              lo=0.0)
    throttle_time_constant: float = param(unit="s", description="throttle-to-torque lag",
                                          lo=0.0, strict_lo=True)
    bsfc: float = param(unit="kg/J", description="brake specific fuel consumption", lo=0.0)

    @property
    def pitch_ratio(self) -> float:
        """Non-dimensional pitch P' = P_p / d_p of (2)."""
        return self.pitch / self.diameter


def thrust_coefficient(j: float, p: PropulsionParams) -> float:
    """k_T(J) of the real (simulated) propeller."""
    j = min(j, p.j_max)
    return p.kt_0 + (p.kt_1 + p.kt_2 * j) * j


def torque_coefficient(j: float, p: PropulsionParams) -> float:
    """k_Q(J) of the real (simulated) propeller."""
    j = min(j, p.j_max)
    return p.kq_0 + (p.kq_1 + p.kq_2 * j) * j


def bilinear_fit(p: PropulsionParams, j0: float = 1.0) -> tuple[float, float]:
    """(k_T0, k_T1) of (4) tangent to k_T(J) at ``j0``: what a fit near cruise would give."""
    slope = p.kt_1 + 2.0 * p.kt_2 * j0
    return thrust_coefficient(j0, p) - slope * j0, slope


def max_engine_torque(n: float, p: PropulsionParams) -> float:
    """Full-throttle torque Q_max(n) [N m], zero beyond the curve and above the rev limiter."""
    x = (n - p.n_torque_peak) / p.n_torque_width
    q = p.torque_peak * (1.0 - x * x)
    if n > p.n_max:
        q *= max(0.0, 1.0 - (n - p.n_max) / 2.0)
    return max(q, 0.0)


def efficiency(j: float, p: PropulsionParams) -> float:
    """Propeller efficiency eta = J k_T / (2 pi k_Q)."""
    return j * thrust_coefficient(j, p) / (2.0 * math.pi * torque_coefficient(j, p))
