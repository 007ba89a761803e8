"""Thrust map k_T(J) (3)-(4) and drag parameter(s) Theta (29)/(28) from the force balance (18).

On fault-free flight the pitot airspeed is trusted, u = v_pitot (25); smoothed (centred, over
``SMOOTH_S``: this is an offline fit) and differentiated, it gives every sample one equation
of (18) with the thrust (3) and the aerodynamic force (28)/(29), linear in the
unknowns p = [k_T0, k_T1, Theta_uu (, Theta_uualpha)]:

    m (du/dt + g sin theta) / rho = k_T0 d^4 n^2 + k_T1 d^3 n u + 1/2 S u^2 Theta_uu
                                    [+ 1/2 S u^2 alpha Theta_uualpha]

Cruise data cannot separate them: the modelled force is a quadratic form in (n, u), and near
one cruise ray (J = u/(n d) nearly fixed) data determine its value there and its two slopes
dF/du, dF/dn, which by Euler's theorem (F = (n dF/dn + u dF/du)/2) are only two numbers: the
curvature in J, i.e. the split between thrust and drag, needs a range of J.  Even fitted on
the simulator's noise-free truth signals, k_T at the Kestrel's cruise J comes out twice the
plant's (the plant's curved k_T(J) and induced drag are outside (4) and (29)), while the
force's slopes match within 3 % (docs/your-aircraft.md).  The fit is therefore Bayesian
least squares with a prior on the propeller: the base configuration's k_T line, shifted in J
by the pitch-ratio scaling (2) when the propeller pitch is known (k_T(J) = k_T,ref(J - (P' -
P'_ref)), reference P'_ref = the Banshee's 1.23, the propeller the defaults describe).  The
data pull the parameters as far as they can; a parameter whose posterior standard deviation
stays above ``UNIDENTIFIED`` of its prior's is reported as not identified, with the prior
named as the assumption used.  The residuals of (18) are strongly autocorrelated
(turbulence), so their variance is inflated by (1 + rho_1)/(1 - rho_1) before weighing the
data against the prior.  Only ratios to the mass enter the observer (32): a wrong mass
scales k_T and Theta alike and leaves the diagnosis unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from airspeed_fdi.atmosphere import G0_M_S2, isa_density
from airspeed_fdi.logs.nprop_fallback import _smooth
from airspeed_fdi.propeller import BANSHEE_PITCH_RATIO

#: centred smoothing of every signal before differentiation [s]
SMOOTH_S = 2.0
PRIOR_REL_STD_PITCH = 0.3  #: prior std of k_T0, k_T1 relative to |value|, pitch known
PRIOR_REL_STD = 0.6  #: the same without the pitch (the base propeller's line as it is)
THETA_PRIOR_STD = 1.0  #: Theta's prior std: practically uninformative
UNIDENTIFIED = 0.5  #: posterior/prior std ratio above which a parameter is "not identified"
REL_STD_MAX = 0.25  #: posterior std / |value| above which it is "poorly determined"
MIN_SAMPLES = 200  #: usable samples needed (20 s at 10 Hz)
NAMES = ("k_t0", "k_t1", "theta_uu0", "theta_uualpha0")


@dataclass
class BalanceFit:
    """Result of :func:`fit_force_balance` (parameters named as DiagnoserConfig fields)."""

    values: dict[str, float]
    std: dict[str, float]  #: posterior standard deviation
    prior: dict[str, tuple[float, float]]  #: (mean, std) of the prior; known ones absent
    identified: dict[str, bool]  #: the data moved it well away from its prior's spread
    determined: dict[str, bool]  #: identified and within REL_STD_MAX of its value
    force_rms_n: float  #: rms of the residual of (18) [N]
    r2: float  #: share of the variance of m (du/dt + g sin theta) explained
    n_samples: int
    j_range: tuple[float, float]  #: 5th and 95th percentile of the advance ratio seen
    inflation: float  #: residual variance inflation for autocorrelation
    warnings: list[str] = field(default_factory=list)
    #: (measured, modelled) force [N] per sample, thinned, for the report's figure
    trace: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))


def prior_propeller(k_t0: float, k_t1: float, prop_diameter: float,
                    prop_pitch: float | None) -> tuple[float, float, str]:
    """Prior (k_T0, k_T1) and the assumption's wording: the base line, pitch-scaled by (2)."""
    if prop_pitch is None:
        return k_t0, k_t1, (f"the base configuration's thrust line k_T = {k_t0:.4g} "
                            f"{k_t1:+.4g} J (no prop_pitch given for the pitch scaling (2))")
    shift = prop_pitch / prop_diameter - BANSHEE_PITCH_RATIO
    k0 = k_t0 - k_t1 * shift  # (2): k_T(J) = k_T,ref(J - (P' - P'_ref))
    return k0, k_t1, (f"the base thrust line shifted by the pitch scaling (2) to P' = "
                      f"{prop_pitch / prop_diameter:.3g}: k_T = {k0:.4g} {k_t1:+.4g} J")


#: m du/dt of (18) from the GPS velocity (inertial) rather than from the pitot: gusts change
#: the airspeed without a force and the autopilot answers them with throttle, which biases a
#: fit on d(v_pitot)/dt (closed-loop identification).  Measured on 3 x 3 Kestrel flights of
#: 400 s (moderate turbulence): R^2 of (18) 0.29-0.38 -> 0.72-0.85.
INERTIAL = True
WIND_WINDOW_S = 120.0  #: the mean wind is fitted per window of this length [s]


def mean_wind(vn: np.ndarray, ve: np.ndarray, v_air: np.ndarray) -> tuple[float, float]:
    """Constant wind (w_n, w_e) [m/s] with |v_ground - w| = v_air in the least-squares sense.

    Linear in (w_n, w_e, c = |w|^2): 2 v_g . w - c = |v_g|^2 - v_air^2.
    """
    ok = np.isfinite(vn) & np.isfinite(ve) & np.isfinite(v_air)
    if ok.sum() < 10:
        return 0.0, 0.0
    A = np.column_stack([2 * vn[ok], 2 * ve[ok], -np.ones(ok.sum())])
    b = vn[ok] ** 2 + ve[ok] ** 2 - v_air[ok] ** 2
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    return float(sol[0]), float(sol[1])


def inertial_acceleration(tel: dict[str, np.ndarray], u: np.ndarray, dt: float,
                          width: int) -> np.ndarray:
    """Acceleration along the air-relative velocity [m/s^2] from the GPS velocity.

    With the wind w constant over ``WIND_WINDOW_S``, d(v_air)/dt = d(v_ground)/dt, and its
    component along v_air = v_ground - w is what (18)'s m du/dt is; unlike the derivative of
    the pitot airspeed it holds no gust (a gust changes the airspeed without a force).
    Falls back to du/dt of the pitot where the GPS is invalid.
    """
    v = np.asarray(tel["v_gps"], float)
    psi = np.asarray(tel["psi_gps"], float)
    valid = np.asarray(tel.get("gps_valid", np.ones_like(v)), float) > 0.5
    vn = np.where(valid, v * np.cos(psi), np.nan)
    ve = np.where(valid, v * np.sin(psi), np.nan)
    vn_s, ve_s = _smooth(vn, width), _smooth(ve, width)
    an, ae = np.gradient(vn_s, dt), np.gradient(ve_s, dt)
    n_win = max(1, int(round(WIND_WINDOW_S / dt)))
    wn, we = np.zeros_like(v), np.zeros_like(v)
    for a in range(0, v.size, n_win):
        sl = slice(a, min(v.size, a + n_win))
        wn[sl], we[sl] = mean_wind(vn_s[sl], ve_s[sl], u[sl])
    an_air, ae_air = vn_s - wn, ve_s - we
    norm = np.hypot(an_air, ae_air)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = (an * an_air + ae * ae_air) / norm
    return np.where(np.isfinite(along), along, np.gradient(u, dt))


def _lag1(x: np.ndarray) -> float:
    x = x - x.mean()
    den = float(np.dot(x, x))
    return float(np.dot(x[1:], x[:-1]) / den) if den > 0 else 0.0


def fit_force_balance(flights: Sequence[dict[str, np.ndarray]], dts: Sequence[float], *,
                      mass: float, wing_area: float, prop_diameter: float,
                      prior: dict[str, tuple[float, float]], known: dict[str, float],
                      two_parameter: bool = False) -> BalanceFit:
    """Fit the unknowns of p by (18) on fault-free flights (module docstring).

    ``flights``: telemetry dicts with v_pitot [m/s], theta [rad], n_prop [1/s], h_p [m]
    (alpha [rad] for ``two_parameter``); ``prior``: (mean, std) per unknown parameter;
    ``known``: fixed values.  ValueError when fewer than MIN_SAMPLES samples are usable.
    """
    names = NAMES if two_parameter else NAMES[:3]
    ys, xs, per_flight = [], [], []
    for tel, dt in zip(flights, dts, strict=True):
        width = max(1, int(round(SMOOTH_S / dt)))
        u = _smooth(np.asarray(tel["v_pitot"], float), width)
        du = inertial_acceleration(tel, u, dt, width) if INERTIAL else np.gradient(u, dt)
        theta = _smooth(np.asarray(tel["theta"], float), width)
        n = _smooth(np.asarray(tel["n_prop"], float), width)
        alpha = _smooth(np.asarray(tel.get("alpha", np.zeros_like(u)), float), width)
        rho = isa_density(np.clip(np.nan_to_num(np.asarray(tel["h_p"], float)), -4999.0,
                                  19999.0))
        ok = np.isfinite(u) & np.isfinite(du) & np.isfinite(theta) & np.isfinite(n) \
            & np.isfinite(alpha) & (n > 1.0)
        if ok.any():
            ok &= u > max(3.0, 0.5 * float(np.median(u[ok])))
        d = prop_diameter
        cols = {"k_t0": d**4 * n * n, "k_t1": d**3 * n * u, "theta_uu0": 0.5 * wing_area * u * u,
                "theta_uualpha0": 0.5 * wing_area * u * u * alpha}
        y = mass * (du + G0_M_S2 * np.sin(theta)) / rho
        ys.append(y[ok] * 1.0)
        xs.append({k: cols[k][ok] for k in names})
        per_flight.append((rho[ok], u[ok], n[ok]))
    y = np.concatenate(ys) if ys else np.zeros(0)
    if y.size < MIN_SAMPLES:
        raise ValueError(f"force balance (18): only {y.size} usable samples (airspeed, pitch, "
                         f"propeller speed and altitude valid, in flight); need {MIN_SAMPLES}")
    cols = {k: np.concatenate([x[k] for x in xs]) for k in names}
    rho_all = np.concatenate([p[0] for p in per_flight])
    u_all = np.concatenate([p[1] for p in per_flight])
    n_all = np.concatenate([p[2] for p in per_flight])
    free = [k for k in names if k not in known]
    rhs = y - sum((known[k] * cols[k] for k in names if k in known), np.zeros_like(y))
    A = np.column_stack([cols[k] for k in free]) if free else np.zeros((y.size, 0))
    # ordinary LS first, for the residual variance and its autocorrelation
    p_ls = np.linalg.lstsq(A, rhs, rcond=None)[0] if free else np.zeros(0)
    res_ls = rhs - A @ p_ls
    bounds = np.cumsum([0] + [len(a) for a in ys])
    rhos = [_lag1(res_ls[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)
            if b - a > 10]
    r1 = float(np.clip(np.mean(rhos) if rhos else 0.0, 0.0, 0.999))
    inflation = (1.0 + r1) / (1.0 - r1)
    sigma2 = float(np.mean(res_ls**2)) * inflation
    # Bayesian LS: posterior precision = A'A / sigma2 + P0^-1
    m0 = np.array([prior[k][0] for k in free])
    s0 = np.array([prior[k][1] for k in free])
    prec = A.T @ A / sigma2 + np.diag(1.0 / s0**2)
    cov = np.linalg.inv(prec)
    p = cov @ (A.T @ rhs / sigma2 + m0 / s0**2)
    std = np.sqrt(np.diag(cov))
    values = dict(known)
    values.update({k: float(v) for k, v in zip(free, p, strict=True)})
    out_std = {k: 0.0 for k in known}
    out_std.update({k: float(s) for k, s in zip(free, std, strict=True)})
    identified = {k: True for k in known}
    identified.update({k: bool(s / s0[i] <= UNIDENTIFIED) for i, (k, s) in
                       enumerate(zip(free, std, strict=True))})
    determined = {k: bool(identified[k] and out_std[k] <= REL_STD_MAX * abs(values[k]))
                  for k in identified}
    model = sum((values[k] * cols[k] for k in names), np.zeros_like(y))
    resid = y - model
    force_rms = float(np.sqrt(np.mean((resid * rho_all) ** 2)))
    r2 = float(1.0 - np.var(resid * rho_all) / max(np.var(y * rho_all), 1e-12))
    J = u_all / (n_all * prop_diameter)
    step = max(1, y.size // 3000)
    return BalanceFit(values, out_std, {k: prior[k] for k in free}, identified, determined,
                      force_rms, r2,
                      int(y.size), (float(np.percentile(J, 5)), float(np.percentile(J, 95))),
                      inflation, trace=((y * rho_all)[::step], (model * rho_all)[::step]))


def zero_thrust_j(k_t0: float, k_t1: float) -> float:
    """Advance ratio of zero thrust of the line (4), inf when k_T1 >= 0."""
    return -k_t0 / k_t1 if k_t1 < 0 else math.inf
