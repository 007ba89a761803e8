"""Adaptive thrust observer, Section VI, (18)-(37), and its gain bound (64), Appendix B.

Forward speed from the longitudinal force balance (18) with the propeller thrust (3) and the
aerodynamic force (28)/(29) whose parameters Theta are adapted on line:

    u_hat'  = -g sin(theta) + (T_nn n^2 + T_nu n u_hat)/m
              + F1(u_hat) Theta_uu [+ F2(u_hat) Theta_uualpha] + L (v_pitot - u_hat)     (32)
    Theta'  = gamma_a F(u_hat) (v_pitot - u_hat)                                   (33)/(34)
    F1 = rho S u^2 / (2 m),  F2 = rho S u^2 alpha / (2 m)                              (31)

``model="one"`` is (29)/(36) (Theta_uualpha = 0, alpha unused), ``model="two"`` is (28)/(34).
gamma_a is ``adaptation_gain`` (1 = the paper's law).  The residual R2 (37) is the innovation
v_pitot - u_hat.

Discretisation: classic 4th-order Runge-Kutta over the sample interval dt with the inputs
(v_pitot, theta, n, rho, alpha) held constant.  The (u_hat, Theta) loop oscillates at about
sqrt(gamma_a) F1, and F1 grows with u^2 (about 11 1/s at 25 m/s, 46 1/s at 50 m/s for m = 70 kg,
S = 2 m^2), so with the paper's gamma_a = 1 a single RK4 step of 0.1 s would leave RK4's
stability region above about 35 m/s.  ``update`` therefore splits dt into the fewest equal RK4
sub-steps h with rho_J h <= ``RK4_MAX_STEP`` (rho_J: an estimate of the spectral radius of the
observer's Jacobian at the current state); with a moderate adaptation gain, or in hold, this is
a single step.  ``last_substeps`` reports the count.

Tuning note: in SI units gamma_a = 1 makes Theta a noise integrator (F1 ~ 50 1/s): on
``airspeed_fdi.synthetic`` at 50 m/s with 0.5 m/s pitot noise, Theta_uu then swings with a
standard deviation of about 2 (true value -0.035) and R2 has 2.2 m/s standard deviation;
gamma_a = 1e-3 gives 0.006 and 0.56 m/s, gamma_a = 1e-4 gives 0.0007 and 0.53 m/s.  The
paper's unit-free Lyapunov weights (55) leave this scaling open.

Timing convention: ``update`` returns R2 = v_pitot - u_hat with u_hat *before* the step, i.e.
the prediction for this sample made from the previous samples; ``v_thrust`` is that same
prediction (so R2 = v_pitot - v_thrust, and with the EKF's prior ``v_gps2air`` R3 = R2 - R1
exactly); ``u_hat`` is the state after the step, the prediction for the next sample.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import numpy.typing as npt

from airspeed_fdi.propeller import PropellerModel

G_M_S2 = 9.80665  #: gravity
RK4_MAX_STEP = 1.0  #: largest spectral-radius x sub-step product per RK4 sub-step
MAX_SUBSTEPS = 1000  #: cap on RK4 sub-steps per update (guards absurd inputs)
MODELS = ("one", "two")


class StabilityWarning(UserWarning):
    """The observer gain L is below the stability bound (64)."""


def _number(name: str, value: object, *, lo: float | None = None, strict: bool = False,
            owner: str = "ThrustObserver") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{owner}: {name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{owner}: {name} must be finite, got {value!r}")
    if lo is not None and (v < lo or (strict and v == lo)):
        rel = ">" if strict else ">="
        raise ValueError(f"{owner}: {name} must be {rel} {lo:g}, got {value!r}")
    return v


def stability_bound(t_nu: float, n_max: float, mass: float, rho: float, wing_area: float,
                    u_max: float, theta_uu_max: float, theta_uualpha_max: float = 0.0,
                    alpha_max: float = 0.0, *, conservative: bool = False) -> float:
    """Lower bound (64) on the observer gain L, in 1/s.

    L >= (T_nu n_max + rho S u_max (max|Theta_uu| + alpha_max max|Theta_uualpha|)) / m, with
    ``t_nu`` T_nu in N s^2/m (negative for a real propeller), ``n_max`` in 1/s, ``mass`` in kg,
    ``rho`` in kg/m^3, ``wing_area`` S in m^2, ``u_max`` in m/s, ``alpha_max`` in rad.

    (64) evaluates T_nu n at n_max.  Since T_nu < 0, the worst case over n in [0, n_max] is
    really n = 0; ``conservative=True`` uses max(T_nu n_max, 0) instead (not in the paper).
    """
    owner = "stability_bound"
    t_nu = _number("t_nu", t_nu, owner=owner)
    n_max = _number("n_max", n_max, lo=0.0, owner=owner)
    mass = _number("mass", mass, lo=0.0, strict=True, owner=owner)
    rho = _number("rho", rho, lo=0.0, strict=True, owner=owner)
    wing_area = _number("wing_area", wing_area, lo=0.0, strict=True, owner=owner)
    u_max = _number("u_max", u_max, lo=0.0, owner=owner)
    th_uu = abs(_number("theta_uu_max", theta_uu_max, owner=owner))
    th_a = abs(_number("theta_uualpha_max", theta_uualpha_max, owner=owner))
    alpha = abs(_number("alpha_max", alpha_max, owner=owner))
    prop_term = t_nu * n_max
    if conservative:
        prop_term = max(prop_term, 0.0)
    return (prop_term + rho * wing_area * u_max * (th_uu + alpha * th_a)) / mass  # (64)


def observer_derivative(state: npt.ArrayLike, v_pitot: float, theta: float, n: float,
                        rho: float, alpha: float, *, mass: float, wing_area: float,
                        propeller: PropellerModel, gain: float, adaptation_gain: float = 1.0,
                        hold: bool = False) -> np.ndarray:
    """Right-hand side of (32)-(34), ``state = [u_hat, Theta_uu, Theta_uualpha]`` (reference).

    Units as :class:`ThrustObserver`.  ``hold`` drops the L term and the adaptation.  For the
    one-parameter model (36) pass ``alpha = 0`` (then F2 = 0 and Theta_uualpha stays put).
    """
    u, th_uu, th_a = (float(s) for s in np.asarray(state, float))
    t_nn = propeller.t_nn(rho)
    t_nu = propeller.t_nu(rho)
    f1 = rho * wing_area * u * u / (2.0 * mass)  # (31)
    f2 = f1 * alpha
    e = v_pitot - u
    du = (-G_M_S2 * math.sin(theta) + (t_nn * n * n + t_nu * n * u) / mass  # (32)
          + f1 * th_uu + f2 * th_a + (0.0 if hold else gain * e))
    ga = 0.0 if hold else adaptation_gain
    return np.array([du, ga * f1 * e, ga * f2 * e])  # (33)/(34)


class ThrustObserver:
    """Adaptive observer (32)-(36) of forward speed from propeller thrust; gives R2 (37).

    ``mass`` m in kg, ``wing_area`` S in m^2, ``propeller`` the thrust model (3)-(4), ``gain``
    L in 1/s, ``model`` "one" (29)/(36) or "two" (28)/(34), initial ``theta_uu0`` (1) and
    ``theta_uualpha0`` (1/rad; ignored, i.e. 0, for model "one"), ``adaptation_gain`` gamma_a
    scaling (33) (1 = paper), ``u0`` initial u_hat in m/s (None: the first v_pitot).

    Optional bounds for the stability check (64): ``n_max`` (1/s), ``u_max`` (m/s),
    ``theta_uu_max``, ``theta_uualpha_max``, ``alpha_max`` (rad), ``rho_max`` (kg/m^3).  When
    ``n_max``, ``u_max`` and ``theta_uu_max`` are all given and ``gain`` is below the bound,
    a :class:`StabilityWarning` is issued (``ValueError`` if ``strict``); ``gain_bound`` keeps
    the bound (None if not checked).  The Theta_uualpha term enters only for model "two".

    Attributes after each :meth:`update`: ``innovation`` (R2, m/s), ``v_thrust`` (the
    prediction R2 was taken against, m/s), ``u_hat`` (state after the step, m/s), ``theta_uu``,
    ``theta_uualpha``, ``last_substeps``.  All plain floats: the object pickles and deep-copies.
    """

    def __init__(self, mass: float, wing_area: float, propeller: PropellerModel, gain: float,
                 model: str = "one", theta_uu0: float = -0.035, theta_uualpha0: float = 0.0,
                 adaptation_gain: float = 1.0, u0: float | None = None, *,
                 n_max: float | None = None, u_max: float | None = None,
                 theta_uu_max: float | None = None, theta_uualpha_max: float | None = None,
                 alpha_max: float | None = None, rho_max: float = 1.225,
                 strict: bool = False) -> None:
        self.mass = _number("mass", mass, lo=0.0, strict=True)
        self.wing_area = _number("wing_area", wing_area, lo=0.0, strict=True)
        if not isinstance(propeller, PropellerModel):
            raise ValueError(f"ThrustObserver: propeller must be a PropellerModel, "
                             f"got {type(propeller).__name__}")
        self.propeller = propeller
        self.gain = _number("gain", gain, lo=0.0, strict=True)
        if model not in MODELS:
            raise ValueError(f"ThrustObserver: model must be one of {', '.join(MODELS)}, "
                             f"got {model!r}")
        self.model = model
        self.adaptation_gain = _number("adaptation_gain", adaptation_gain, lo=0.0)
        self.theta_uu = _number("theta_uu0", theta_uu0)
        self.theta_uualpha = _number("theta_uualpha0", theta_uualpha0) if model == "two" else 0.0
        self.u_hat = float("nan") if u0 is None else _number("u0", u0)
        self._initialised = u0 is not None
        self.v_thrust = self.u_hat
        self.innovation = 0.0
        self.last_substeps = 0
        # per-unit-density thrust constants of (3): T_nn = k_T0 d^4 rho, T_nu = k_T1 d^3 rho
        d = propeller.diameter
        self._tnn_per_rho = propeller.k_t0 * d ** 4
        self._tnu_per_rho = propeller.k_t1 * d ** 3
        self._sqrt_ga = math.sqrt(self.adaptation_gain)
        self.gain_bound: float | None = None
        rho_max = _number("rho_max", rho_max, lo=0.0, strict=True)
        if n_max is not None and u_max is not None and theta_uu_max is not None:
            two = model == "two"
            self.gain_bound = stability_bound(
                propeller.t_nu(rho_max), n_max, self.mass, rho_max, self.wing_area, u_max,
                theta_uu_max, (theta_uualpha_max or 0.0) if two else 0.0,
                (alpha_max or 0.0) if two else 0.0)
            if self.gain < self.gain_bound:
                msg = (f"ThrustObserver: gain L = {self.gain:g} 1/s is below the stability "
                       f"bound (64) L >= {self.gain_bound:.6g} 1/s")
                if strict:
                    raise ValueError(msg)
                warnings.warn(StabilityWarning(msg), stacklevel=2)

    @property
    def theta(self) -> np.ndarray:
        """Adapted parameters [Theta_uu, Theta_uualpha] as a new array (2,)."""
        return np.array([self.theta_uu, self.theta_uualpha])

    def update(self, v_pitot: float, theta: float, n: float, dt: float, rho: float,
               alpha: float = 0.0, hold: bool = False) -> float:
        """Advance the observer by ``dt`` s; returns R2 = v_pitot - u_hat(before the step), m/s.

        ``v_pitot`` in m/s, pitch ``theta`` in rad, shaft speed ``n`` in 1/s, ``rho`` in
        kg/m^3, ``alpha`` in rad (used by model "two" only).  ``hold=True`` (Section VIII, once
        detection has started): Theta frozen and the L (v_pitot - u_hat) term dropped, i.e.
        open-loop prediction from thrust; v_pitot then enters only the returned residual.
        """
        if not dt > 0.0:
            raise ValueError(f"ThrustObserver.update: dt must be > 0 s, got {dt!r}")
        if not rho > 0.0:
            raise ValueError(f"ThrustObserver.update: rho must be > 0 kg/m^3, got {rho!r}")
        if not self._initialised:
            self.u_hat = float(v_pitot)
            self._initialised = True
        m = self.mass
        u = self.u_hat
        t1 = self.theta_uu
        t2 = self.theta_uualpha
        innov = v_pitot - u  # (37) R2 = v_pitot - u_hat
        if hold:
            L = 0.0
            ga = 0.0
        else:
            L = self.gain
            ga = self.adaptation_gain
        al = alpha if self.model == "two" else 0.0
        # inputs held over the step: u' = c0 + c1 u + kf u^2 (t1 + al t2) + L (v - u)   (32)
        c0 = -G_M_S2 * math.sin(theta) + self._tnn_per_rho * rho * n * n / m
        c1 = self._tnu_per_rho * rho * n / m
        kf = rho * self.wing_area / (2.0 * m)  # (31) F1 = kf u^2, F2 = F1 alpha
        # sub-steps: spectral radius of the (u, Theta) Jacobian, roughly
        f1 = kf * u * u
        lam = abs(c1 + 2.0 * kf * u * (t1 + al * t2) - L)
        osc = 0.0 if ga == 0.0 else self._sqrt_ga * math.sqrt(
            (1.0 + al * al) * f1 * (f1 + 2.0 * kf * abs(u * innov)))
        ns = 1
        if (lam + osc) * dt > RK4_MAX_STEP:
            ns = min(MAX_SUBSTEPS, math.ceil((lam + osc) * dt / RK4_MAX_STEP))
        h = dt / ns
        v = v_pitot
        for _ in range(ns):
            # classic RK4; k = (du, dTheta_uu / F-common factor g, with dTheta_uualpha = g al)
            f1 = kf * u * u
            e = v - u
            du1 = c0 + c1 * u + f1 * (t1 + al * t2) + L * e  # (32)
            g1 = ga * f1 * e  # (33)
            ua = u + 0.5 * h * du1
            t1a = t1 + 0.5 * h * g1
            t2a = t2 + 0.5 * h * g1 * al
            f1 = kf * ua * ua
            e = v - ua
            du2 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g2 = ga * f1 * e
            ua = u + 0.5 * h * du2
            t1a = t1 + 0.5 * h * g2
            t2a = t2 + 0.5 * h * g2 * al
            f1 = kf * ua * ua
            e = v - ua
            du3 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g3 = ga * f1 * e
            ua = u + h * du3
            t1a = t1 + h * g3
            t2a = t2 + h * g3 * al
            f1 = kf * ua * ua
            e = v - ua
            du4 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g4 = ga * f1 * e
            u += h / 6.0 * (du1 + 2.0 * du2 + 2.0 * du3 + du4)
            dth = h / 6.0 * (g1 + 2.0 * g2 + 2.0 * g3 + g4)
            t1 += dth
            t2 += dth * al
        if not (math.isfinite(u) and math.isfinite(t1) and math.isfinite(t2)):
            raise ValueError(f"ThrustObserver.update: non-finite state from inputs "
                             f"(v_pitot={v_pitot!r}, theta={theta!r}, n={n!r}, alpha={alpha!r})")
        self.innovation = innov
        self.v_thrust = self.u_hat
        self.u_hat = u
        self.theta_uu = t1
        self.theta_uualpha = t2
        self.last_substeps = ns
        return innov
