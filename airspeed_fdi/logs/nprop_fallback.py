"""Propeller speed from throttle, for logs without rpm (common on small electric aircraft).

The thrust observer (32) needs the shaft speed n.  Without it, a static map
``n = c0 + c1 d + c2 d^2`` of the throttle d (0..1) stands in, fitted on a stretch of the
same log taken to be fault free:

1. on that stretch the pitot airspeed is trusted, u = v_pitot (25), smoothed over
   ``smooth_s`` (centred; the fit is an offline calibration) and differentiated;
2. the thrust the aircraft needed follows from the force balance (18) with the drag model
   (29) at the configured Theta_uu0:  F_T = m (du/dt + g sin(theta)) - 1/2 rho S u^2 Theta_uu0;
3. the bilinear thrust (3)  T_nn n^2 + T_nu u n = F_T  is solved for the shaft speed n
   that delivers it (positive root);
4. n is regressed on the throttle by least squares (quadratic, or linear when the quadratic
   would not be increasing over the throttle range seen).

Outside the stretch n comes from the throttle alone, so R2 (37) stays sensitive to pitot
faults; the map is static (no battery sag, no lag), which widens R2's fault-free spread.
The table's report flags the fallback and carries the map and its fit residual.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from airspeed_fdi.atmosphere import G0_M_S2, isa_density
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.propeller import PropellerModel

MIN_FIT_SAMPLES = 50  #: fewer usable samples than this: no map
MIN_THROTTLE = 0.02  #: samples with less throttle (gliding, windmilling) are not used


@dataclass(frozen=True)
class ThrottleMap:
    """n_prop [rev/s] = c0 + c1 throttle + c2 throttle^2, fitted on [fit_start_s, fit_stop_s)."""

    c0: float
    c1: float
    c2: float
    fit_start_s: float
    fit_stop_s: float
    n_samples: int  #: samples used in the fit
    rms_rev_s: float  #: rms of the fit residual [rev/s]

    def __call__(self, throttle: np.ndarray) -> np.ndarray:
        d = np.asarray(throttle, dtype=float)
        return np.maximum(self.c0 + self.c1 * d + self.c2 * d * d, 0.0)

    def describe(self) -> dict:
        d = asdict(self)
        d["model"] = (f"n = {self.c0:.4g} + {self.c1:.4g} d + {self.c2:.4g} d^2 rev/s "
                      f"(fit rms {self.rms_rev_s:.3g} rev/s)")
        return d


def required_shaft_speed(u: np.ndarray, du: np.ndarray, theta: np.ndarray, h_p: np.ndarray,
                         config: DiagnoserConfig) -> np.ndarray:
    """Shaft speed [rev/s] whose thrust (3) balances (18) with drag (29); NaN if none.

    u [m/s], du [m/s^2], theta [rad], h_p [m].
    """
    rho = isa_density(np.clip(np.nan_to_num(h_p), -4999.0, 19999.0))
    prop = PropellerModel(diameter=config.prop_diameter, k_t0=config.k_t0, k_t1=config.k_t1)
    t_nn, t_nu = prop.t_nn(rho), prop.t_nu(rho)
    # (18) with (29): m du/dt = -m g sin(theta) + 1/2 rho S u^2 Theta_uu + F_T
    force = config.mass * (du + G0_M_S2 * np.sin(theta)) \
        - 0.5 * rho * config.wing_area * u * u * config.theta_uu0
    # (3) T_nn n^2 + T_nu u n - F_T = 0, positive root
    disc = (t_nu * u) ** 2 + 4.0 * t_nn * force
    with np.errstate(invalid="ignore", divide="ignore"):
        n = (-t_nu * u + np.sqrt(disc)) / (2.0 * t_nn)
    return np.where((disc >= 0) & (t_nn > 0) & (n > 0), n, np.nan)


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return x.copy()
    kernel = np.ones(width) / width
    good = np.isfinite(x)
    num = np.convolve(np.where(good, x, 0.0), kernel, mode="same")
    den = np.convolve(good.astype(float), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0.99, num / den, np.nan)


def fit_throttle_map(telemetry: dict[str, np.ndarray], config: DiagnoserConfig,
                     window: tuple[float, float], smooth_s: float = 1.0) -> ThrottleMap:
    """Fit the static throttle -> n_prop map on ``window`` = (start, stop) [s] of the table.

    ValueError (naming the window) when too few usable samples are in it.
    """
    t = np.asarray(telemetry["time"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    width = max(1, int(round(smooth_s / dt)))
    u = _smooth(np.asarray(telemetry["v_pitot"], dtype=float), width)
    du = np.gradient(u, dt) if u.size > 1 else np.zeros_like(u)
    theta = _smooth(np.asarray(telemetry["theta"], dtype=float), width)
    n_req = required_shaft_speed(u, du, theta, np.asarray(telemetry["h_p"], float), config)
    d = np.asarray(telemetry["throttle"], dtype=float)
    start, stop = window
    use = (t >= start) & (t < stop) & np.isfinite(n_req) & np.isfinite(d) & \
        (d > MIN_THROTTLE) & (u > 1.0)
    k = int(np.count_nonzero(use))
    if k < MIN_FIT_SAMPLES:
        raise ValueError(f"n_prop fallback: only {k} usable samples (throttle > "
                         f"{MIN_THROTTLE}, airspeed and pitch valid, thrust balance solvable) "
                         f"in the fit window {start:g}-{stop:g} s; need {MIN_FIT_SAMPLES}")
    x, y = d[use], n_req[use]
    coef = None
    if np.ptp(x) > 0.05:
        c2, c1, c0 = np.polyfit(x, y, 2)
        lo, hi = float(x.min()), float(x.max())
        if min(c1 + 2 * c2 * lo, c1 + 2 * c2 * hi) > 0:  # increasing over the range seen
            coef = (c0, c1, c2)
    if coef is None:
        if np.ptp(x) > 1e-6:
            c1, c0 = np.polyfit(x, y, 1)
        else:  # constant throttle: n proportional to throttle through the mean
            c1, c0 = float(np.mean(y) / np.mean(x)), 0.0
        coef = (c0, c1, 0.0)
    resid = y - (coef[0] + coef[1] * x + coef[2] * x * x)
    rms = float(math.sqrt(np.mean(resid ** 2)))
    return ThrottleMap(float(coef[0]), float(coef[1]), float(coef[2]), float(start),
                       float(stop), k, rms)


def default_window(time: np.ndarray) -> tuple[float, float]:
    """The first third of the table, at most 600 s: the stretch taken as fault free."""
    t = np.asarray(time, dtype=float)
    if t.size == 0:
        return (0.0, 0.0)
    span = float(t[-1] - t[0])
    return (float(t[0]), float(t[0] + min(span / 3.0, 600.0)) + 1e-9)
