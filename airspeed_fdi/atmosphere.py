"""International Standard Atmosphere (ISA, ICAO Doc 7488) from pressure altitude.

The thrust relations (1)/(3) and the drag model (28)/(29) need the air density rho; the Banshee
measures pressure altitude h_p (Table I), so rho is taken from the ISA at h_p.  Two layers:
troposphere (temperature lapse 0.0065 K/m up to 11 km) and the isothermal lower stratosphere
(216.65 K, 11 km to 20 km).  Outside ``[H_P_MIN_M, H_P_MAX_M]`` (or for non-finite input) the
functions raise ``ValueError`` naming ``h_p``.

Scalars (``float``/``int``) take a ``math`` fast path and return ``float``; anything else is
treated as an array and returns a float64 ``numpy.ndarray`` of the same shape.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

G0_M_S2 = 9.80665  #: standard gravity
R_AIR_J_KG_K = 287.05287  #: specific gas constant of dry air (ISA)
T0_K = 288.15  #: sea-level temperature
P0_PA = 101325.0  #: sea-level pressure
LAPSE_K_M = 0.0065  #: tropospheric temperature lapse rate
H_TROPOPAUSE_M = 11000.0  #: top of the troposphere
H_P_MIN_M = -5000.0  #: lowest pressure altitude accepted
H_P_MAX_M = 20000.0  #: top of the isothermal layer (highest altitude accepted)
T11_K = T0_K - LAPSE_K_M * H_TROPOPAUSE_M  #: 216.65 K, temperature of the isothermal layer
_EXP = G0_M_S2 / (R_AIR_J_KG_K * LAPSE_K_M)  #: barometric exponent g0/(R L) = 5.2559
P11_PA = P0_PA * (T11_K / T0_K) ** _EXP  #: 22632.06 Pa at the tropopause
_H_SCALE_M = R_AIR_J_KG_K * T11_K / G0_M_S2  #: scale height of the isothermal layer, 6341.6 m

ArrayLike = float | npt.ArrayLike


def _check_scalar(h_p: float) -> float:
    h = float(h_p)
    if not H_P_MIN_M <= h <= H_P_MAX_M:  # also rejects nan
        raise ValueError(f"h_p: pressure altitude {h_p!r} m outside the ISA range "
                         f"[{H_P_MIN_M:g}, {H_P_MAX_M:g}] m")
    return h


def _check_array(h_p: npt.ArrayLike) -> np.ndarray:
    h = np.asarray(h_p, dtype=float)
    ok = (h >= H_P_MIN_M) & (h <= H_P_MAX_M)
    if not np.all(ok):
        bad = h[~ok].flat[0]
        raise ValueError(f"h_p: pressure altitude {bad!r} m outside the ISA range "
                         f"[{H_P_MIN_M:g}, {H_P_MAX_M:g}] m")
    return h


def isa_temperature(h_p: ArrayLike) -> float | np.ndarray:
    """ISA temperature in K at pressure altitude ``h_p`` in m."""
    if isinstance(h_p, (float, int)):
        h = _check_scalar(h_p)
        return T0_K - LAPSE_K_M * h if h <= H_TROPOPAUSE_M else T11_K
    h = _check_array(h_p)
    return np.where(h <= H_TROPOPAUSE_M, T0_K - LAPSE_K_M * h, T11_K)


def isa_pressure(h_p: ArrayLike) -> float | np.ndarray:
    """ISA static pressure in Pa at pressure altitude ``h_p`` in m.

    Troposphere p = p0 (T/T0)^(g0/(R L)); isothermal layer p = p11 exp(-(h - 11 km)/H).
    """
    if isinstance(h_p, (float, int)):
        h = _check_scalar(h_p)
        if h <= H_TROPOPAUSE_M:
            return P0_PA * ((T0_K - LAPSE_K_M * h) / T0_K) ** _EXP
        return P11_PA * math.exp(-(h - H_TROPOPAUSE_M) / _H_SCALE_M)
    h = _check_array(h_p)
    tropo = P0_PA * ((T0_K - LAPSE_K_M * np.minimum(h, H_TROPOPAUSE_M)) / T0_K) ** _EXP
    strato = P11_PA * np.exp(-(np.maximum(h, H_TROPOPAUSE_M) - H_TROPOPAUSE_M) / _H_SCALE_M)
    return np.where(h <= H_TROPOPAUSE_M, tropo, strato)


def isa_density(h_p: ArrayLike) -> float | np.ndarray:
    """ISA air density rho in kg/m^3 at pressure altitude ``h_p`` in m (rho = p / (R T)).

    1.225 kg/m^3 at 0 m, 0.7364 at 5000 m, 0.3639 at 11000 m, 0.0880 at 20000 m.
    """
    if isinstance(h_p, (float, int)):
        h = _check_scalar(h_p)
        if h <= H_TROPOPAUSE_M:
            t = T0_K - LAPSE_K_M * h
            return P0_PA * (t / T0_K) ** _EXP / (R_AIR_J_KG_K * t)
        return (P11_PA * math.exp(-(h - H_TROPOPAUSE_M) / _H_SCALE_M)
                / (R_AIR_J_KG_K * T11_K))
    return isa_pressure(h_p) / (R_AIR_J_KG_K * isa_temperature(h_p))


def isa_pressure_altitude(p_pa: ArrayLike) -> float | np.ndarray:
    """ISA pressure altitude [m] of static pressure ``p_pa`` [Pa], troposphere.

    The inverse of :func:`isa_pressure` below 11 km: h = T0/L (1 - (p/p0)^(R L/g0)).  Works on
    floats and arrays; a non-positive or non-finite pressure gives NaN (callers that clamp do
    so before calling).
    """
    if isinstance(p_pa, (float, int)):
        p = float(p_pa)
        if not (p > 0.0 and math.isfinite(p)):
            return math.nan
        return T0_K / LAPSE_K_M * (1.0 - (p / P0_PA) ** (1.0 / _EXP))
    p = np.asarray(p_pa, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = T0_K / LAPSE_K_M * (1.0 - np.power(p / P0_PA, 1.0 / _EXP))
    return np.where((p > 0.0) & np.isfinite(p), h, np.nan)
