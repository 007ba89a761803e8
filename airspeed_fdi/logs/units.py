"""Unit conversions for log readers: every signal enters the table in SI (angles in rad).

``UNITS`` maps a unit name (as written in a CSV column mapping) to ``(quantity, scale,
offset)``: ``si = value * scale + offset``.  The quantity is checked against the signal the
column feeds, so ``v_pitot = "airspeed:deg"`` is an error, not a silent wrong number.
"""

from __future__ import annotations

import math

import numpy as np

from airspeed_fdi.atmosphere import isa_pressure_altitude as pressure_altitude  # noqa: F401

KNOT_M_S = 1852.0 / 3600.0
FOOT_M = 0.3048

#: unit name -> (quantity, scale to SI, offset)
UNITS: dict[str, tuple[str, float, float]] = {
    # speed [m/s]
    "m/s": ("speed", 1.0, 0.0), "cm/s": ("speed", 0.01, 0.0), "mm/s": ("speed", 0.001, 0.0),
    "km/h": ("speed", 1 / 3.6, 0.0), "knots": ("speed", KNOT_M_S, 0.0),
    "kt": ("speed", KNOT_M_S, 0.0), "knot": ("speed", KNOT_M_S, 0.0),
    "kn": ("speed", KNOT_M_S, 0.0),
    "mph": ("speed", 0.44704, 0.0), "ft/s": ("speed", FOOT_M, 0.0),
    # angle [rad]
    "rad": ("angle", 1.0, 0.0), "deg": ("angle", math.pi / 180, 0.0),
    "cdeg": ("angle", math.pi / 18000, 0.0), "mrad": ("angle", 1e-3, 0.0),
    # shaft speed [rev/s]
    "rev/s": ("rate", 1.0, 0.0), "1/s": ("rate", 1.0, 0.0), "hz": ("rate", 1.0, 0.0),
    "rpm": ("rate", 1 / 60, 0.0), "rad/s": ("rate", 1 / (2 * math.pi), 0.0),
    # length [m]
    "m": ("length", 1.0, 0.0), "ft": ("length", FOOT_M, 0.0), "cm": ("length", 0.01, 0.0),
    "mm": ("length", 0.001, 0.0), "km": ("length", 1000.0, 0.0),
    # time [s]
    "s": ("time", 1.0, 0.0), "ms": ("time", 1e-3, 0.0), "us": ("time", 1e-6, 0.0),
    "ns": ("time", 1e-9, 0.0), "min": ("time", 60.0, 0.0),
    # fraction [1]
    "1": ("fraction", 1.0, 0.0), "%": ("fraction", 0.01, 0.0),
    "permille": ("fraction", 0.001, 0.0),
    # PWM [us] -> fraction, 1000..2000 us
    "pwm": ("fraction", 1e-3, -1.0),
    # logical
    "bool": ("bool", 1.0, 0.0),
}

#: the quantity of each telemetry signal
QUANTITY: dict[str, str] = {
    "time": "time", "v_pitot": "speed", "v_gps": "speed", "psi_gps": "angle",
    "theta": "angle", "n_prop": "rate", "alpha": "angle", "h_p": "length",
    "gps_valid": "bool", "throttle": "fraction",
}

#: the SI unit a signal is assumed to be in when a mapping names no unit
DEFAULT_UNIT: dict[str, str] = {
    "time": "s", "v_pitot": "m/s", "v_gps": "m/s", "psi_gps": "rad", "theta": "rad",
    "n_prop": "rev/s", "alpha": "rad", "h_p": "m", "gps_valid": "bool", "throttle": "1",
}


def unit_scale(signal: str, unit: str) -> tuple[float, float]:
    """``(scale, offset)`` turning ``unit`` into the SI unit of ``signal``; ValueError if
    the unit is unknown or measures another quantity."""
    key = unit.strip().lower()
    if key not in UNITS:
        raise ValueError(f"unknown unit {unit!r} for {signal} (known: {', '.join(UNITS)})")
    quantity, scale, offset = UNITS[key]
    want = QUANTITY.get(signal)
    if want is not None and quantity != want:
        raise ValueError(f"unit {unit!r} measures {quantity}, but {signal} is a {want} "
                         f"(e.g. {DEFAULT_UNIT[signal]!r})")
    return scale, offset


def pitch_from_quaternion(w: np.ndarray, x: np.ndarray, y: np.ndarray,
                          z: np.ndarray) -> np.ndarray:
    """Pitch angle [rad] of the Hamilton quaternion (w, x, y, z) body-to-NED (PX4 ``q``):
    theta = asin(2 (w y - z x)), clipped to [-pi/2, pi/2]."""
    s = 2.0 * (np.asarray(w) * np.asarray(y) - np.asarray(z) * np.asarray(x))
    return np.arcsin(np.clip(s, -1.0, 1.0))


def wrap_pi(angle: np.ndarray) -> np.ndarray:
    """Angle wrapped into (-pi, pi] [rad]."""
    a = np.asarray(angle, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)
