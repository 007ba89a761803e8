"""International Standard Atmosphere for the plant: clamped plain-float troposphere (0-11 km).

ICAO Doc 7488: T = T0 - L h, p = p0 (T/T0)^(g/(R L)), rho = p / (R T).  The constants and the
pressure-altitude inverse are :mod:`airspeed_fdi.atmosphere`'s; the functions here clamp
their argument instead of refusing it, as a simulated flight that leaves the range must not
stop mid-step.
"""

from __future__ import annotations

from airspeed_fdi.atmosphere import G0_M_S2 as G0  #: standard gravity [m/s2]
from airspeed_fdi.atmosphere import LAPSE_K_M as LAPSE  #: temperature lapse rate [K/m]
from airspeed_fdi.atmosphere import P0_PA as P0  #: sea-level pressure [Pa]
from airspeed_fdi.atmosphere import R_AIR_J_KG_K as R_AIR  #: gas constant of dry air
from airspeed_fdi.atmosphere import T0_K as T0  #: sea-level temperature [K]
from airspeed_fdi.atmosphere import isa_pressure_altitude

RHO0 = P0 / (R_AIR * T0)  #: sea-level density, 1.225 [kg/m3]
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
    return isa_pressure_altitude(max(p_pa, 1.0))


def density_at_pressure(p_pa: float) -> float:
    """ISA density [kg/m3] at the altitude whose ISA static pressure is ``p_pa``."""
    return RHO0 * (max(p_pa, 1.0) / P0) ** (EXP_RHO / EXP_P)
