"""Airframe: mass, wing, lift/drag polar and the angle of attack from the lift balance.

Lift is linear in the angle of attack up to stall, drag is the parabolic polar::

    C_L = C_La (alpha - alpha_0),          C_D = C_D0 + K C_L^2,
    alpha = alpha_0 + C_L / C_La           (lift balance, C_L = L / (q S)).

The values are in ``models/banshee.toml [airframe]`` with their sources.
"""

from __future__ import annotations

from dataclasses import dataclass

from airspeed_fdi.params import param


@dataclass(frozen=True)
class AirframeParams:
    """Mass and aerodynamics of the airframe (SI units, angles in rad)."""

    mass_empty: float = param(unit="kg", description="mass without fuel", lo=0.0,
                              strict_lo=True)
    fuel_mass: float = param(unit="kg", description="fuel mass at launch", lo=0.0)
    wing_area: float = param(unit="m2", description="reference (wing) area S", lo=0.0,
                             strict_lo=True)
    span: float = param(unit="m", description="wing span b", lo=0.0, strict_lo=True)
    cl_alpha: float = param(unit="1/rad", description="lift-curve slope C_La", lo=0.0,
                            strict_lo=True)
    alpha_0: float = param(unit="rad", description="zero-lift angle of attack", lo=-0.2, hi=0.2)
    alpha_stall: float = param(unit="rad", description="stall angle of attack", lo=0.0,
                               strict_lo=True)
    cd0: float = param(unit="1", description="zero-lift drag coefficient C_D0", lo=0.0,
                       strict_lo=True)
    k_induced: float = param(unit="1", description="induced-drag factor K = 1/(pi e AR)",
                             lo=0.0)
    roll_time_constant: float = param(unit="s", description="roll-mode time constant "
                                      "at the design airspeed", lo=0.0, strict_lo=True)
    roll_rate_per_aileron: float = param(unit="1/s", description="steady roll rate per unit "
                                         "(normalised) aileron at the design airspeed",
                                         lo=0.0, strict_lo=True)
    aileron_time_constant: float = param(unit="s", description="aileron servo lag",
                                         lo=0.0, strict_lo=True)
    aileron_max: float = param(unit="1", description="largest normalised aileron", lo=0.0,
                               strict_lo=True)
    design_airspeed: float = param(unit="m/s", description="airspeed at which roll "
                                   "time constant and authority are given", lo=0.0,
                                   strict_lo=True)

    @property
    def mass(self) -> float:
        """Launch mass [kg]."""
        return self.mass_empty + self.fuel_mass

    @property
    def aspect_ratio(self) -> float:
        return self.span**2 / self.wing_area

    @property
    def cl_stall(self) -> float:
        """Largest usable lift coefficient, C_La (alpha_stall - alpha_0)."""
        return self.cl_alpha * (self.alpha_stall - self.alpha_0)


def lift_coefficient(alpha: float, cl_alpha: float, alpha_0: float) -> float:
    """C_L = C_La (alpha - alpha_0)."""
    return cl_alpha * (alpha - alpha_0)


def alpha_from_lift(cl: float, cl_alpha: float, alpha_0: float) -> float:
    """Angle of attack [rad] that gives lift coefficient ``cl`` (lift balance)."""
    return alpha_0 + cl / cl_alpha


def drag_coefficient(cl: float, cd0: float, k_induced: float) -> float:
    """C_D = C_D0 + K C_L^2."""
    return cd0 + k_induced * cl * cl
