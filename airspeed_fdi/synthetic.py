"""A synthetic telemetry trace consistent with the diagnoser's own models.

For tests and the quick demo, independent of the aircraft simulator: the aircraft flies a
square pattern at a nominal airspeed in a constant wind, the shaft speed is the one the
bilinear thrust model (3) needs to balance the drag model (29) and gravity, and the sensors
add seeded noise (pitot noise with occasional outliers, as heavy-tailed as the paper's R1).
An optional pitot fault follows (45) (step) or (46) (ramp).
"""

from __future__ import annotations

import math

import numpy as np

from airspeed_fdi.atmosphere import isa_density
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.propeller import PropellerModel

G = 9.80665  # standard gravity [m/s^2]


def pitot_fault(time: np.ndarray, kind: str, onset: float, magnitude: float,
                rate: float | None = None) -> np.ndarray:
    """Additive pitot fault f(t) [m/s]: ``"step"`` (45) or ``"ramp"`` (46) from ``onset`` [s].

    For the ramp, ``rate`` is the slope s_r [m/s^2] and ``magnitude`` the final value A_r;
    the ramp starts from zero at the onset (the paper writes s_r t with t counted from T_f).
    """
    time = np.asarray(time, dtype=float)
    if kind == "none":
        return np.zeros_like(time)
    if kind == "step":  # (45)
        return np.where(time >= onset, magnitude, 0.0)
    if kind == "ramp":  # (46)
        if rate is None or rate == 0.0:
            raise ValueError("rate: a ramp fault needs a non-zero slope s_r [m/s^2]")
        ramp = np.clip(rate * (time - onset), min(0.0, magnitude), max(0.0, magnitude))
        return np.where(time >= onset, ramp, 0.0)
    raise ValueError(f"kind: unknown pitot fault {kind!r} (none, step, ramp)")


def synthetic_flight(duration: float = 600.0, dt: float = 0.1, seed: int = 0,
                     fault: str = "none", onset: float = 300.0, magnitude: float = 0.0,
                     rate: float | None = None, airspeed: float = 50.0,
                     wind_speed: float = 6.8, wind_dir: float = math.radians(80.0),
                     altitude: float = 500.0, leg_time: float = 60.0,
                     config: DiagnoserConfig | None = None) -> dict[str, np.ndarray]:
    """Telemetry of a square-pattern flight (names of :data:`TELEMETRY_NAMES`) plus truth.

    Returns a dict with ``time, v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p,
    gps_valid, throttle`` and the truth ``v_air_true, fault_value``.
    """
    c = config or DiagnoserConfig()
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    t = np.arange(1, n + 1) * dt
    # Square pattern: 90 deg turns at 3 deg/s between legs of leg_time seconds.
    turn_rate = math.radians(3.0)
    turn_time = (math.pi / 2) / turn_rate
    phase = np.mod(t, leg_time + turn_time)
    legs = np.floor(t / (leg_time + turn_time))
    heading = legs * (math.pi / 2) + np.where(phase > leg_time,
                                              (phase - leg_time) * turn_rate, 0.0)
    # Slow airspeed variation about the command (autopilot hunting, gusts).
    v_air = airspeed + 1.0 * np.sin(2 * math.pi * t / 45.0) + 0.5 * np.sin(2 * math.pi * t / 7.0)
    dv_air = (1.0 * 2 * math.pi / 45.0 * np.cos(2 * math.pi * t / 45.0)
              + 0.5 * 2 * math.pi / 7.0 * np.cos(2 * math.pi * t / 7.0))
    # Ground velocity = air velocity + wind (the wind vector points where the wind blows).
    vn = v_air * np.cos(heading) + wind_speed * math.cos(wind_dir)
    ve = v_air * np.sin(heading) + wind_speed * math.sin(wind_dir)
    v_ground = np.hypot(vn, ve)
    course = np.arctan2(ve, vn)
    rho = isa_density(altitude)
    alpha = np.full(n, 0.04)
    theta = alpha.copy()  # level flight: flight-path angle zero
    # Shaft speed from the force balance (18) with thrust (3) and drag (29).
    prop = PropellerModel(diameter=c.prop_diameter, k_t0=c.k_t0, k_t1=c.k_t1)
    t_nn, t_nu = prop.t_nn(rho), prop.t_nu(rho)
    force = (c.mass * dv_air - 0.5 * rho * c.wing_area * v_air**2 * c.theta_uu0
             + c.mass * G * np.sin(theta))
    # T_nn n^2 + T_nu v n - force = 0, positive root
    n_prop = (-t_nu * v_air + np.sqrt((t_nu * v_air) ** 2 + 4 * t_nn * force)) / (2 * t_nn)
    f = pitot_fault(t, fault, onset, magnitude, rate)
    # Pitot noise: Gaussian 0.5 m/s with 1 % outliers three times as wide.
    noise = rng.normal(0.0, 0.5, n)
    outliers = rng.random(n) < 0.01
    noise[outliers] *= 3.0
    telemetry = {
        "time": t,
        "v_pitot": np.maximum(math.cos(0.04) * v_air + noise + f, 0.0),
        "v_gps": v_ground + rng.normal(0.0, 0.1, n),
        "psi_gps": np.angle(np.exp(1j * (course + rng.normal(0.0, 0.005, n)))),
        "theta": theta + rng.normal(0.0, 0.005, n),
        "n_prop": n_prop + rng.normal(0.0, 0.2, n),
        "alpha": alpha + rng.normal(0.0, 0.01, n),
        "h_p": altitude + rng.normal(0.0, 1.0, n),
        "gps_valid": np.ones(n, dtype=bool),
        "throttle": np.clip(n_prop / c.n_max, 0.0, 1.0),
        "v_air_true": v_air,
        "fault_value": f,
    }
    return telemetry
