"""Propeller thrust, Section III: (1) F_T = k_T rho n^2 d^4, (2) pitch scaling, (3)-(4).

Units: shaft speed ``n`` in rev/s (1/s), inflow speed ``v`` in m/s, density ``rho`` in kg/m^3,
diameter ``d`` in m, thrust in N; ``k_T`` and the advance ratio ``J = v / (n d)`` are
dimensionless.  All methods work on floats and on numpy arrays (broadcast).

Banshee propeller constants
---------------------------
The Banshee flies a two-bladed 26 x 32 in wooden propeller: d = 0.6604 m, P = 0.8128 m,
P' = P/d = 32/26 = 1.23.  The paper takes k_T(J) from the NACA wind-tunnel tests of
E. P. Lesley, "Propeller tests to determine the effect of number of blades at two typical
solidities", NACA (1939) [24], choosing the tested two-bladed propeller whose P' equals the
Banshee's, so the pitch shift (2) is zero, and fits the linear law (4) over the nominal range
J = 0.9 ... 1.1 (Fig. 2).  Fig. 2 is not in our copy of the paper and the NACA tables were not
to hand, so the coefficients are an engineering estimate, not digitised data:

* a two-bladed propeller with P/D of about 1.2 (blade angle of about 28 deg at 0.75 R, since
  P/D = 0.75 pi tan(beta_0.75)) gives k_T of about 0.08-0.09 at J = 1.0, falling almost
  linearly to zero thrust near J = 1.3 (the zero-thrust advance ratio sits slightly above the
  geometric P/D, because the blade sections have positive zero-lift angle);
* NACA C_T curves of two-bladed propellers are close to straight between the stall knee
  (J of about 0.5-0.6 here) and zero thrust, so a fit on 0.9 ... 1.1 is the same line as the
  secant through k_T(1.0) = 0.085 (centre of the quoted band) and k_T(1.3) = 0.

Hence k_T1 = -0.085 / 0.3 = -0.283 and k_T0 = 0.085 - k_T1 = 0.368 (k_T = 0.113, 0.085, 0.057
at J = 0.9, 1.0, 1.1).  Check against the rest of the model: at J = 1.0 (n = 100 1/s,
v = 66 m/s, sea level) the thrust is 198 N, while the drag (29) with Theta_uu = -0.035,
S = 2 m^2 is 187 N: level flight balances to within the accuracy of the estimate.  Replace these
constants (in ``DiagnoserConfig``/``models/``) once measured k_T data for the airframe exist.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

INCH_M = 0.0254
BANSHEE_DIAMETER_M = 26 * INCH_M  #: 0.6604 m
BANSHEE_PITCH_M = 32 * INCH_M  #: 0.8128 m
BANSHEE_PITCH_RATIO = BANSHEE_PITCH_M / BANSHEE_DIAMETER_M  #: P' = 1.2308
_K_T_AT_J1 = 0.085  # k_T at J = 1.0, see the module docstring
_J_ZERO_THRUST = 1.3  # advance ratio of zero thrust, see the module docstring
BANSHEE_K_T1 = -_K_T_AT_J1 / (_J_ZERO_THRUST - 1.0)  #: -0.2833, slope of (4)
BANSHEE_K_T0 = _K_T_AT_J1 - BANSHEE_K_T1 * 1.0  #: 0.3683, intercept of (4)

N_MIN_REV_S = 1e-3  #: shaft speeds below this are floored in ``advance_ratio`` (J finite)

ArrayLike = float | npt.ArrayLike


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PropellerModel:
    """Linear thrust-coefficient model (4) k_T = k_t0 + k_t1 J of a fixed-pitch propeller.

    ``diameter`` d_p in m (> 0); ``k_t0``, ``k_t1`` dimensionless.
    """

    diameter: float = BANSHEE_DIAMETER_M
    k_t0: float = BANSHEE_K_T0
    k_t1: float = BANSHEE_K_T1

    def __post_init__(self) -> None:
        for name in ("diameter", "k_t0", "k_t1"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if self.diameter <= 0.0:
            raise ValueError(f"diameter: must be > 0 m, got {self.diameter!r}")

    def advance_ratio(self, n: ArrayLike, v: ArrayLike) -> float | np.ndarray:
        """Advance ratio J = v / (n d_p) (dimensionless); n in 1/s, v in m/s.

        Shaft speeds below ``N_MIN_REV_S`` are floored there, so J stays finite (and large)
        for a stopped propeller instead of dividing by zero.
        """
        if isinstance(n, (float, int)) and isinstance(v, (float, int)):
            return v / (max(n, N_MIN_REV_S) * self.diameter)
        return np.asarray(v, float) / (np.maximum(np.asarray(n, float), N_MIN_REV_S)
                                       * self.diameter)

    def k_t(self, J: ArrayLike) -> float | np.ndarray:
        """Thrust coefficient (4) k_T = k_T0 + k_T1 J (dimensionless)."""
        if not isinstance(J, (float, int)):
            J = np.asarray(J, float)
        return self.k_t0 + self.k_t1 * J  # (4)

    def t_nn(self, rho: ArrayLike) -> float | np.ndarray:
        """T_nn = k_T0 rho d^4 of (3), in N s^2 (thrust per (rev/s)^2); rho in kg/m^3."""
        if not isinstance(rho, (float, int)):
            rho = np.asarray(rho, float)
        return self.k_t0 * rho * self.diameter ** 4

    def t_nu(self, rho: ArrayLike) -> float | np.ndarray:
        """T_nu = k_T1 rho d^3 of (3), in N s^2/m (thrust per rev/s per m/s); rho in kg/m^3."""
        if not isinstance(rho, (float, int)):
            rho = np.asarray(rho, float)
        return self.k_t1 * rho * self.diameter ** 3

    def thrust(self, n: ArrayLike, v: ArrayLike, rho: ArrayLike) -> float | np.ndarray:
        """Thrust F_T in N from (3): T_nn n^2 + T_nu n v; n in 1/s, v in m/s, rho in kg/m^3.

        Equals (1) k_T(J) rho n^2 d^4 with (4) for n > 0, and is 0 at n = 0.
        """
        if not all(isinstance(z, (float, int)) for z in (n, v, rho)):
            n, v, rho = (np.asarray(z, float) for z in (n, v, rho))
        return self.t_nn(rho) * n * n + self.t_nu(rho) * n * v  # (3)


def pitch_scaled_k_t(k_t_ref: Callable[[ArrayLike], ArrayLike], J: ArrayLike,
                     pitch_ratio: float, pitch_ratio_ref: float) -> float | np.ndarray:
    """Thrust coefficient of a propeller of pitch ratio P' from a reference curve, (2).

    ``k_T(J) = k_T,ref(J - (P' - P'_ref))``: ``k_t_ref`` is the reference propeller's k_T as a
    function of J (e.g. ``PropellerModel.k_t``), ``pitch_ratio`` P' and ``pitch_ratio_ref``
    P'_ref are dimensionless (pitch / diameter).  A coarser pitch shifts the curve to higher J.
    """
    p = _finite("pitch_ratio", pitch_ratio)
    p_ref = _finite("pitch_ratio_ref", pitch_ratio_ref)
    if p <= 0.0:
        raise ValueError(f"pitch_ratio: must be > 0, got {pitch_ratio!r}")
    if p_ref <= 0.0:
        raise ValueError(f"pitch_ratio_ref: must be > 0, got {pitch_ratio_ref!r}")
    if not isinstance(J, (float, int)):
        J = np.asarray(J, float)
    return k_t_ref(J - (p - p_ref))  # (2)
