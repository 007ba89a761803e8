"""Adaptive thrust observer (32)-(37) and the gain bound (64)."""

from __future__ import annotations

import copy
import math
import pickle
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from airspeed_fdi.propeller import PropellerModel
from airspeed_fdi.thrust_observer import (
    G_M_S2,
    StabilityWarning,
    ThrustObserver,
    observer_derivative,
    stability_bound,
)

PROP = PropellerModel()
MASS, AREA, GAIN = 70.0, 2.0, 0.5
BOUNDS = {"n_max": 150.0, "u_max": 80.0, "theta_uu_max": 0.1, "theta_uualpha_max": 0.5,
          "alpha_max": 0.3}


def make(**kw: object) -> ThrustObserver:
    args = {"mass": MASS, "wing_area": AREA, "propeller": PROP, "gain": GAIN}
    args.update(kw)
    return ThrustObserver(**args)  # type: ignore[arg-type]


def state(o: ThrustObserver) -> list[float]:
    return [o.u_hat, o.theta_uu, o.theta_uualpha]


def deriv_kwargs(o: ThrustObserver) -> dict:
    return {"mass": o.mass, "wing_area": o.wing_area, "propeller": o.propeller,
            "gain": o.gain, "adaptation_gain": o.adaptation_gain}


# ------------------------------------------------------------------ synthetic plant
def make_plant(duration_s: float, th_uu: float, th_a: float = 0.0, alpha_square: bool = False,
               dt: float = 0.1, u0: float = 60.0) -> dict[str, np.ndarray]:
    """Longitudinal dynamics (18) with thrust (3) and drag (28), inputs held per sample.

    Integrated with 5 RK4 sub-steps per sample (independent of the observer code).
    """
    k = np.arange(int(round(duration_s / dt)))
    t = k * dt
    n = 95.0 + 8.0 * np.sin(2 * np.pi * t / 40.0) + 4.0 * np.sin(2 * np.pi * t / 13.0)
    theta = 0.05 * np.sin(2 * np.pi * t / 25.0)
    if alpha_square:
        alpha = 0.05 + 0.25 * np.sign(np.sin(2 * np.pi * t / 30.0 + 0.1))
    else:
        alpha = 0.06 + 0.04 * np.sin(2 * np.pi * t / 17.0)
    rho = 1.2
    tnn, tnu, kf = PROP.t_nn(rho), PROP.t_nu(rho), rho * AREA / (2.0 * MASS)
    u = np.empty(len(k))
    u[0] = u0
    h = dt / 5
    for i in range(len(k) - 1):
        c0 = -G_M_S2 * math.sin(theta[i]) + tnn * n[i] ** 2 / MASS
        c1 = tnu * n[i] / MASS
        c2 = kf * (th_uu + th_a * alpha[i])

        def f(x: float, c0: float = c0, c1: float = c1, c2: float = c2) -> float:
            return c0 + c1 * x + c2 * x * x

        x = u[i]
        for _ in range(5):
            a1 = f(x)
            a2 = f(x + h / 2 * a1)
            a3 = f(x + h / 2 * a2)
            a4 = f(x + h * a3)
            x += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        u[i + 1] = x
    return {"u": u, "n": n, "theta": theta, "alpha": alpha, "rho": np.full(len(k), rho)}


def run(o: ThrustObserver, plant: dict, v_pitot: np.ndarray | None = None, hold: bool = False,
        dt: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    v = plant["u"] if v_pitot is None else v_pitot
    r2 = np.empty(len(v))
    th = np.empty((len(v), 2))
    for i in range(len(v)):
        r2[i] = o.update(float(v[i]), float(plant["theta"][i]), float(plant["n"][i]), dt,
                         float(plant["rho"][i]), float(plant["alpha"][i]), hold=hold)
        th[i] = o.theta_uu, o.theta_uualpha
    return r2, th


# ------------------------------------------------------------------ (64)
def test_stability_bound_closed_form() -> None:
    # (-0.1 * 150 + 1.225 * 2 * 80 * (0.1 + 0.3 * 0.5)) / 70 = (-15 + 49) / 70
    b = stability_bound(-0.1, 150.0, 70.0, 1.225, 2.0, 80.0, 0.1, 0.5, 0.3)
    assert b == pytest.approx(34.0 / 70.0, rel=1e-14)
    assert stability_bound(-0.1, 150.0, 70.0, 1.225, 2.0, 80.0, -0.1) == \
        pytest.approx((-15.0 + 19.6) / 70.0, rel=1e-14)  # max|Theta|, one-parameter model
    assert stability_bound(-0.1, 150.0, 70.0, 1.225, 2.0, 80.0, 0.1, 0.5, 0.3,
                           conservative=True) == pytest.approx(49.0 / 70.0, rel=1e-14)
    # the bound of the Banshee defaults, as the observer computes it
    o = make(model="two", **BOUNDS)
    expected = (PROP.t_nu(1.225) * 150.0 + 1.225 * 2.0 * 80.0 * (0.1 + 0.3 * 0.5)) / 70.0
    assert o.gain_bound == pytest.approx(expected, rel=1e-14)
    assert make(**BOUNDS).gain_bound == pytest.approx(
        (PROP.t_nu(1.225) * 150.0 + 1.225 * 2.0 * 80.0 * 0.1) / 70.0, rel=1e-14)
    assert make().gain_bound is None


def test_bound_matches_lipschitz_constants() -> None:
    # (51): gamma_1 = rho S u_max / m is the Lipschitz constant of F1 on [0, u_max]
    rho, u_max = 1.1, 70.0
    u = np.linspace(0.0, u_max, 2001)
    f1 = rho * AREA * u ** 2 / (2 * MASS)
    gamma1 = np.max(np.abs(np.diff(f1) / np.diff(u)))
    assert gamma1 == pytest.approx(rho * AREA * u_max / MASS, rel=1e-3)
    b = stability_bound(0.0, 0.0, MASS, rho, AREA, u_max, 0.05)
    assert b == pytest.approx(rho * AREA * u_max / MASS * 0.05, rel=1e-14)


def test_warning_below_bound_and_strict() -> None:
    with pytest.warns(StabilityWarning, match=r"gain L = 0\.1 1/s is below .* L >= 0\.4857"):
        o = make(gain=0.1, model="two", **BOUNDS)
    assert o.gain == 0.1
    with pytest.raises(ValueError, match=r"gain L = 0\.1 1/s is below the stability bound"):
        make(gain=0.1, model="two", strict=True, **BOUNDS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make(gain=0.5, model="two", strict=True, **BOUNDS)  # 0.5 >= 0.486: silent
        make(gain=0.1, **BOUNDS)  # one-parameter bound is 0.066
    with pytest.raises(ValueError, match="n_max"):
        make(n_max=-1.0, u_max=80.0, theta_uu_max=0.1)


# ------------------------------------------------------------------ RK4
def test_derivative_closed_form() -> None:
    s = [30.0, -0.035, 0.2]
    d = observer_derivative(s, 31.0, 0.05, 80.0, 1.1, 0.1, mass=MASS, wing_area=AREA,
                            propeller=PROP, gain=GAIN, adaptation_gain=0.5)
    f1 = 1.1 * AREA * 30.0 ** 2 / (2 * MASS)  # (31)
    du = (-G_M_S2 * math.sin(0.05) + (PROP.t_nn(1.1) * 80.0 ** 2 + PROP.t_nu(1.1) * 80.0 * 30.0)
          / MASS + f1 * -0.035 + f1 * 0.1 * 0.2 + GAIN * 1.0)  # (32)
    np.testing.assert_allclose(d, [du, 0.5 * f1, 0.5 * f1 * 0.1], rtol=1e-14)  # (33)
    d_hold = observer_derivative(s, 31.0, 0.05, 80.0, 1.1, 0.1, mass=MASS, wing_area=AREA,
                                 propeller=PROP, gain=GAIN, hold=True)
    np.testing.assert_allclose(d_hold, [du - GAIN * 1.0, 0.0, 0.0], rtol=1e-14)


@pytest.mark.parametrize(("model", "alpha", "hold"), [
    ("one", 0.0, False), ("two", 0.12, False), ("one", 0.0, True), ("two", 0.12, True)])
def test_rk4_step_against_solve_ivp(model: str, alpha: float, hold: bool) -> None:
    dt = 0.05
    o = make(model=model, adaptation_gain=1e-3, u0=30.0, theta_uualpha0=0.01)
    s0 = state(o)
    o.update(31.0, 0.03, 80.0, dt, 1.1, alpha, hold=hold)
    assert o.last_substeps == 1
    sol = solve_ivp(lambda t, y: observer_derivative(y, 31.0, 0.03, 80.0, 1.1, alpha, hold=hold,
                                                     **deriv_kwargs(o)),
                    (0.0, dt), s0, method="DOP853", rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(state(o), sol.y[:, -1], rtol=0.0, atol=1e-8)


def test_rk4_is_fourth_order() -> None:
    errs = []
    for dt in (0.1, 0.05, 0.025):
        o = make(adaptation_gain=1e-3, u0=30.0)
        s0 = state(o)
        o.update(31.0, 0.03, 80.0, dt, 1.1)
        kw = deriv_kwargs(o)
        sol = solve_ivp(lambda t, y, kw=kw: observer_derivative(y, 31.0, 0.03, 80.0, 1.1, 0.0,
                                                                **kw),
                        (0.0, dt), s0, method="DOP853", rtol=1e-13, atol=1e-14)
        errs.append(abs(o.u_hat - sol.y[0, -1]))
    # local error O(dt^5): halving dt divides it by about 32
    assert 25.0 < errs[0] / errs[1] < 40.0
    assert 25.0 < errs[1] / errs[2] < 40.0


def test_substeps_with_paper_adaptation_gain() -> None:
    # gamma_a = 1 at 60 m/s: the (u, Theta) loop rings at ~F1 = 57 1/s; one 0.1 s RK4 step
    # would be unstable, so the step is split; each sub-step is a classic RK4 step.
    o = make(adaptation_gain=1.0, u0=60.0)
    s0 = np.array(state(o))
    o.update(62.0, 0.03, 80.0, 0.1, 1.1)
    ns = o.last_substeps
    assert ns > 1
    h = 0.1 / ns
    x = s0.copy()
    for _ in range(ns):
        def f(y: np.ndarray) -> np.ndarray:
            return observer_derivative(y, 62.0, 0.03, 80.0, 1.1, 0.0, **deriv_kwargs(o))
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(state(o), x, rtol=1e-12, atol=1e-13)
    sol = solve_ivp(lambda t, y: observer_derivative(y, 62.0, 0.03, 80.0, 1.1, 0.0,
                                                     **deriv_kwargs(o)),
                    (0.0, 0.1), s0, method="DOP853", rtol=1e-12, atol=1e-12)
    # stable, close to the exact flow (2 m/s initial error, oscillating at ~9 Hz)
    assert abs(o.u_hat - sol.y[0, -1]) < 0.1


# ------------------------------------------------------------------ convergence
def test_observer_tracks_plant_and_adapts_theta_uu() -> None:
    plant = make_plant(300.0, th_uu=-0.030)
    o = make(adaptation_gain=1e-3, theta_uu0=-0.035)
    r2, th = run(o, plant)
    assert r2[0] == 0.0  # u0=None: starts at the first v_pitot
    assert np.all(np.abs(th[1000:, 0] + 0.030) < 1e-3)  # within 3 % of the true Theta_uu
    assert abs(th[-1, 0] + 0.030) < 3e-4
    assert np.max(np.abs(r2[1000:])) < 0.1
    assert np.all(th[:, 1] == 0.0)  # one-parameter model


def test_adaptation_with_noisy_pitot() -> None:
    plant = make_plant(300.0, th_uu=-0.030)
    rng = np.random.default_rng(42)
    v = plant["u"] + 0.5 * rng.standard_normal(len(plant["u"]))
    o = make(adaptation_gain=1e-3, theta_uu0=-0.035)
    r2, th = run(o, plant, v_pitot=v)
    assert abs(th[1500:, 0].mean() + 0.030) < 1e-3
    # the innovation is the pitot noise (0.5 m/s) plus the noise-driven observer error
    assert 0.45 < r2[1000:].std() < 0.7
    assert abs(r2[1000:].mean()) < 0.05


def test_two_parameter_model_identifies_alpha_term() -> None:
    plant = make_plant(600.0, th_uu=-0.030, th_a=-0.05, alpha_square=True)
    two = make(model="two", adaptation_gain=1e-3)
    r2_two, th = run(two, plant)
    # averaged over the last 100 s (each alpha step kicks Theta_uu by a few 1e-3)
    assert th[-1000:, 0].mean() == pytest.approx(-0.030, abs=1e-3)
    assert th[-1000:, 1].mean() == pytest.approx(-0.05, abs=3e-3)
    assert np.all(np.abs(th[-1000:, 1] + 0.05) < 6e-3)
    one = make(model="one", adaptation_gain=1e-3)
    r2_one, _ = run(one, plant)
    tail = slice(3000, None)
    assert np.max(np.abs(r2_two[tail])) < 0.5 * np.max(np.abs(r2_one[tail]))
    assert np.std(r2_two[tail]) < 0.5 * np.std(r2_one[tail])


def test_one_parameter_model_ignores_alpha() -> None:
    a, b = make(u0=40.0, theta_uualpha0=0.3), make(u0=40.0)
    assert a.theta_uualpha == 0.0
    for k in range(50):
        ra = a.update(41.0, 0.02, 90.0, 0.1, 1.2, alpha=0.05 * k)
        rb = b.update(41.0, 0.02, 90.0, 0.1, 1.2)
        assert ra == rb and state(a) == state(b)


# ------------------------------------------------------------------ hold and timing
def test_hold_is_open_loop() -> None:
    plant = make_plant(60.0, th_uu=-0.030)
    o = make(adaptation_gain=1e-3)
    run(o, make_plant(30.0, th_uu=-0.030))
    frozen = (o.theta_uu, o.theta_uualpha)
    a, b = copy.deepcopy(o), copy.deepcopy(o)
    rng = np.random.default_rng(0)
    v_fault = plant["u"] + 5.0 + rng.standard_normal(len(plant["u"]))
    r_a, th_a = run(a, plant, hold=True)
    r_b, th_b = run(b, plant, v_pitot=v_fault, hold=True)
    assert a.u_hat == b.u_hat  # v_pitot has no effect in hold
    assert np.all(th_a == frozen) and np.all(th_b == frozen)
    np.testing.assert_allclose(r_b - r_a, v_fault - plant["u"], rtol=0, atol=1e-12)
    # and the prediction is the thrust model (32) without the L term, integrated by solve_ivp
    c = copy.deepcopy(o)
    c.update(50.0, 0.04, 100.0, 0.1, 1.2, hold=True)
    sol = solve_ivp(lambda t, y: observer_derivative(y, 0.0, 0.04, 100.0, 1.2, 0.0, hold=True,
                                                     **deriv_kwargs(o)),
                    (0.0, 0.1), state(o), method="DOP853", rtol=1e-13, atol=1e-13)
    assert c.u_hat == pytest.approx(sol.y[0, -1], abs=1e-8)


def test_residual_timing_convention() -> None:
    o = make(u0=50.0)
    assert o.v_thrust == 50.0
    for v in (51.0, 49.0, 52.0):
        prior = o.u_hat
        r2 = o.update(v, 0.0, 100.0, 0.1, 1.2)
        assert r2 == v - prior == o.innovation  # prediction made before this sample
        assert o.v_thrust == prior and o.u_hat != prior
        assert r2 == v - o.v_thrust


# ------------------------------------------------------------------ plumbing
def test_pickle_and_deepcopy_continue_identically() -> None:
    o = make(model="two", adaptation_gain=1e-2)
    for k in range(20):
        o.update(50.0 + 0.1 * k, 0.02, 95.0, 0.1, 1.15, 0.05)
    clones = [pickle.loads(pickle.dumps(o)), copy.deepcopy(o)]
    out = [o.update(52.0 - 0.1 * k, 0.0, 97.0, 0.1, 1.15, 0.07) for k in range(20)]
    for c in clones:
        assert [c.update(52.0 - 0.1 * k, 0.0, 97.0, 0.1, 1.15, 0.07) for k in range(20)] == out
        assert state(c) == state(o)
    np.testing.assert_array_equal(o.theta, [o.theta_uu, o.theta_uualpha])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"mass": 0.0}, "mass must be > 0"),
    ({"mass": -70.0}, "mass must be > 0"),
    ({"wing_area": 0.0}, "wing_area must be > 0"),
    ({"gain": 0.0}, "gain must be > 0"),
    ({"gain": math.nan}, "gain must be finite"),
    ({"model": "three"}, "model must be one of one, two"),
    ({"adaptation_gain": -1.0}, "adaptation_gain must be >= 0"),
    ({"theta_uu0": math.inf}, "theta_uu0 must be finite"),
    ({"u0": "fast"}, "u0 must be a number"),
    ({"propeller": 0.66}, "propeller must be a PropellerModel"),
    ({"rho_max": 0.0}, "rho_max must be > 0"),
])
def test_constructor_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make(**kwargs)


@pytest.mark.parametrize(("dt", "rho", "match"), [
    (0.0, 1.2, "dt must be > 0"), (-0.1, 1.2, "dt must be > 0"), (math.nan, 1.2, "dt"),
    (0.1, 0.0, "rho must be > 0"), (0.1, math.nan, "rho")])
def test_update_validation(dt: float, rho: float, match: str) -> None:
    o = make(u0=50.0)
    with pytest.raises(ValueError, match=match):
        o.update(50.0, 0.0, 100.0, dt, rho)
    assert o.u_hat == 50.0


def test_non_finite_input_raises_and_keeps_state() -> None:
    o = make(u0=50.0)
    s = state(o)
    with pytest.raises(ValueError, match="non-finite state"):
        o.update(math.nan, 0.0, 100.0, 0.1, 1.2)
    assert state(o) == s
