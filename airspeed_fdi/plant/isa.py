"""International Standard Atmosphere, troposphere only (0-11 km), as plain-float functions.

ICAO Doc 7488: T = T0 - L h, p = p0 (T/T0)^(g/(R L)), rho = p / (R T).
"""

from __future__ import annotations

G0 = 9.80665  #: standard gravity [m/s2]
R_AIR = 287.05287  #: specific gas constant of dry air [J/(kg K)]
T0 = 288.15  #: sea-level temperature [K]
P0 = 101325.0  #: sea-level pressure [Pa]
RHO0 = P0 / (R_AIR * T0)  #: sea-level density, 1.225 [kg/m3]
LAPSE = 0.0065  #: temperature lapse rate [K/m]
EXP_P = G0 / (R_AIR * LAPSE)  #: 5.2559, pressure exponent
EXP_RHO = EXP_P - 1.0  #: 4.2559, density exponent


def density(h_m: float) -> float:
    """Air density [kg/m3] at geometric altitude ``h_m`` [m] (clamped to 0..11 km)."""
    h = min(max(h_m, 0.0), 11000.0)
    return RHO0 * (1.0 - LAPSE * h / T0) ** EXP_RHO


def pressure(h_m: float) -> float:
    """Static pressure [Pa] at altitude ``h_m`` [m] (clamped to -500..11 km)."""
    h = min(max(h_m, -500.0), 11000.0)
    return P0 * (1.0 - LAPSE * h / T0) ** EXP_P


def pressure_altitude(p_pa: float) -> float:
    """Pressure altitude [m] of static pressure ``p_pa`` [Pa] (inverse of :func:`pressure`)."""
    return T0 / LAPSE * (1.0 - (max(p_pa, 1.0) / P0) ** (1.0 / EXP_P))


def density_at_pressure(p_pa: float) -> float:
    """ISA density [kg/m3] at the altitude whose ISA static pressure is ``p_pa``."""
    return RHO0 * (max(p_pa, 1.0) / P0) ** (EXP_RHO / EXP_P)
