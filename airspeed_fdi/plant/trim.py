"""Trim: steady level flight at a given airspeed, altitude and mass.

Solves F_x(n) = 0 for the shaft speed (thrust balances drag along the path, with the angle of
attack from the lift balance), then the throttle that balances engine and propeller torque::

    T(n) cos(alpha_b) - D = 0,   Q_e(n, delta) = Q_p(n) + Q_f(n).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from airspeed_fdi.plant import dynamics as dyn
from airspeed_fdi.plant import isa


@dataclass(frozen=True)
class TrimPoint:
    airspeed: float  #: [m/s]
    altitude: float  #: [m]
    mass: float  #: [kg]
    n_prop: float  #: shaft speed [rev/s]
    throttle: float  #: [0..1]
    alpha: float  #: [rad]
    thrust: float  #: [N]
    drag: float  #: [N]
    advance_ratio: float  #: J [1]
    shaft_power: float  #: [W]


def level_inputs(rho: float) -> tuple[float, ...]:
    """Input tuple for level, wings-level flight with no wind and no faults."""
    u = [0.0] * dyn.N_INPUT
    u[dyn.U_KSCHED] = 1.0
    u[dyn.U_KT_SCALE] = 1.0
    u[dyn.U_KQ_SCALE] = 1.0
    u[dyn.U_ENG_SCALE] = 1.0
    u[dyn.U_RHO] = rho
    return tuple(u)


@functools.lru_cache(maxsize=64)
def trim_level(params: tuple[float, ...], airspeed: float, altitude: float,
               fuel: float) -> TrimPoint:
    """Trim of :mod:`dynamics` in level flight; raises ValueError when no trim exists.

    Pure (a bisection on plain floats), so remembered per process: campaign flights of one
    condition trim once.
    """
    rho = isa.density(altitude)
    u = level_inputs(rho)

    def state(n: float, thr: float) -> tuple[float, ...]:
        y = [0.0] * dyn.N_STATE
        y[dyn.X_H] = altitude
        y[dyn.X_V] = airspeed
        y[dyn.X_NPROP] = n
        y[dyn.X_THR] = thr
        y[dyn.X_FUEL] = fuel
        return tuple(y)

    def fx(n: float) -> float:
        return dyn.aero(state(n, 0.0), u, params, 0, 0, 0, 0, 0, 0)[dyn.A_FX]

    lo, hi = 1.0, params[dyn.P_NMAX]
    if fx(hi) < 0.0:
        raise ValueError(f"no level trim at {airspeed} m/s: thrust at the rev limit "
                         "is below drag")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if fx(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    n = 0.5 * (lo + hi)
    a = dyn.aero(state(n, 0.0), u, params, 0, 0, 0, 0, 0, 0)
    q_f = params[dyn.P_F0] + params[dyn.P_F1] * n
    q_need = a[dyn.A_QP] + q_f
    x = (n - params[dyn.P_NPK]) / params[dyn.P_NW]
    q_max = params[dyn.P_QPK] * (1.0 - x * x)
    idle = params[dyn.P_IDLE]
    thr = (q_need / q_max - idle) / (1.0 - idle)
    if not 0.0 <= thr <= 1.0:
        raise ValueError(f"no level trim at {airspeed} m/s: throttle would be {thr:.2f}")
    return TrimPoint(airspeed=airspeed, altitude=altitude, mass=a[dyn.A_MASS], n_prop=n,
                     throttle=thr, alpha=a[dyn.A_ALPHA_B], thrust=a[dyn.A_THRUST],
                     drag=a[dyn.A_DRAG], advance_ratio=a[dyn.A_J],
                     shaft_power=2.0 * math.pi * n * a[dyn.A_QP])
