"""Wind EKF (5)-(17): closed forms, Jacobian, fast path vs numpy reference, convergence."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from airspeed_fdi.wind_ekf import (
    V_REL_FLOOR_M_S,
    WindEKF,
    fuse_airspeed,
    joseph_update,
    measurement,
    measurement_jacobian,
    wind_ekf_step,
    wrap_angle,
)


def ground_velocity(v_air: float, heading: float, v_w: float, psi_w: float
                    ) -> tuple[float, float]:
    """Ground speed and course from airspeed vector + wind vector (v_g = v_rel + v_w)."""
    vx = v_air * math.cos(heading) + v_w * math.cos(psi_w)
    vy = v_air * math.sin(heading) + v_w * math.sin(psi_w)
    return math.hypot(vx, vy), math.atan2(vy, vx)


# ------------------------------------------------------------------ measurement (9), (10)
def test_measurement_tail_head_and_cross_wind() -> None:
    # wind blowing along the course: airspeed = ground speed - wind speed; against: +
    assert measurement([3.0, 0.2, 1.0], 20.0, 0.2) == pytest.approx(17.0, rel=1e-14)
    assert measurement([3.0, 0.2 + math.pi, 1.0], 20.0, 0.2) == pytest.approx(23.0, rel=1e-14)
    # cross wind: Pythagoras; pitot scale multiplies
    assert measurement([3.0, math.pi / 2, 0.9], 4.0, 0.0) == pytest.approx(0.9 * 5.0, rel=1e-14)


def test_measurement_matches_vector_geometry() -> None:
    rng = np.random.default_rng(3)
    for _ in range(100):
        v_air, hdg, v_w, psi_w = rng.uniform(5, 60), rng.uniform(-4, 4), rng.uniform(0, 20), \
            rng.uniform(-4, 4)
        v_g, psi_g = ground_velocity(v_air, hdg, v_w, psi_w)
        assert measurement([v_w, psi_w, 1.0], v_g, psi_g) == pytest.approx(v_air, rel=1e-10)


def test_measurement_floor() -> None:
    # wind cancels ground speed: the root of (9) is floored, h and H stay finite
    x = [10.0, 0.5, 1.2]
    assert measurement(x, 10.0, 0.5) == pytest.approx(1.2 * V_REL_FLOOR_M_S, rel=1e-12)
    assert measurement([0.0, 0.0, 1.0], 0.0, 0.0) == V_REL_FLOOR_M_S
    assert np.all(np.isfinite(measurement_jacobian(x, 10.0, 0.5)))
    ekf = WindEKF()
    r1 = ekf.update(0.5, 0.0, 0.0)  # v_w = v_gps = 0 at start-up
    assert r1 == pytest.approx(0.5 - V_REL_FLOOR_M_S, rel=1e-12)
    assert np.all(np.isfinite(ekf.x)) and np.all(np.isfinite(ekf.P))


def test_jacobian_against_central_differences() -> None:
    rng = np.random.default_rng(11)
    for _ in range(200):
        x = np.array([rng.uniform(0.5, 20.0), rng.uniform(-math.pi, math.pi),
                      rng.uniform(0.8, 1.2)])
        v_gps, psi_gps = rng.uniform(10.0, 60.0), rng.uniform(-math.pi, math.pi)
        H = measurement_jacobian(x, v_gps, psi_gps)
        steps = np.array([1e-5, 1e-6, 1e-7])
        fd = np.empty(3)
        for i in range(3):
            dx = np.zeros(3)
            dx[i] = steps[i]
            fd[i] = (measurement(x + dx, v_gps, psi_gps)
                     - measurement(x - dx, v_gps, psi_gps)) / (2 * steps[i])
        scale = np.maximum(np.abs(H), np.abs(measurement(x, v_gps, psi_gps)) * 1e-3)
        np.testing.assert_array_less(np.abs(H - fd), 1e-6 * scale)


# ------------------------------------------------------------------ class vs reference
def random_inputs(rng: np.random.Generator) -> tuple[float, float, float]:
    return rng.uniform(10.0, 60.0), rng.uniform(10.0, 60.0), rng.uniform(-math.pi, math.pi)


def test_fast_path_agrees_with_reference_each_step() -> None:
    rng = np.random.default_rng(5)
    ekf = WindEKF(q=(1e-3, 1e-4, 1e-7), r=0.3, x0=(2.0, 0.4, 1.02), p0=(9.0, 1.0, 1e-3))
    q = np.diag(ekf.Q)
    for _ in range(2000):
        z, v_gps, psi_gps = random_inputs(rng)
        x0, P0 = ekf.x, ekf.P
        r1 = ekf.update(z, v_gps, psi_gps)
        x_ref, P_ref, innov_ref, S_ref = wind_ekf_step(x0, P0, q, ekf.r, z, v_gps, psi_gps)
        assert r1 == ekf.innovation
        assert r1 == pytest.approx(innov_ref, rel=1e-12, abs=1e-12)
        assert ekf.innovation_var == pytest.approx(S_ref, rel=1e-12)
        assert ekf.v_gps2air == pytest.approx(measurement(x0, v_gps, psi_gps), rel=1e-12)
        np.testing.assert_allclose(ekf.x, x_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-12, atol=1e-12 * np.abs(P_ref).max())


def test_reference_step_is_fuse_plus_joseph() -> None:
    x = np.array([4.0, 1.0, 0.97])
    P = np.array([[2.0, 0.1, 0.001], [0.1, 0.5, 0.0], [0.001, 0.0, 1e-4]])
    q = np.array([1e-3, 1e-4, 1e-8])
    H, K, S, innov = fuse_airspeed(x, P + np.diag(q), 24.0, 0.25, 27.0, 0.3)
    np.testing.assert_allclose(H, measurement_jacobian(x, 27.0, 0.3), rtol=1e-15)
    assert S == pytest.approx(H @ (P + np.diag(q)) @ H + 0.25, rel=1e-14)
    np.testing.assert_allclose(K, (P + np.diag(q)) @ H / S, rtol=1e-14)
    assert innov == pytest.approx(24.0 - measurement(x, 27.0, 0.3), rel=1e-14)
    x_new, P_new, innov2, S2 = wind_ekf_step(x, P, q, 0.25, 24.0, 27.0, 0.3)
    np.testing.assert_allclose(x_new, x + K * innov, rtol=1e-14)
    np.testing.assert_allclose(P_new, joseph_update(P + np.diag(q), H, K, 0.25), rtol=1e-14)
    # with the optimal gain the Joseph form equals the short form (I - K H) P
    P_short = (np.eye(3) - np.outer(K, H)) @ (P + np.diag(q))
    np.testing.assert_allclose(P_new, P_short, rtol=1e-10, atol=1e-14)


def test_trajectory_agrees_with_reference() -> None:
    rng = np.random.default_rng(9)
    ekf = WindEKF()
    x, P, q = ekf.x, ekf.P, np.diag(ekf.Q)
    for _ in range(500):
        z, v_gps, psi_gps = random_inputs(rng)
        ekf.update(z, v_gps, psi_gps)
        x, P, _, _ = wind_ekf_step(x, P, q, ekf.r, z, v_gps, psi_gps)
    np.testing.assert_allclose(ekf.x, x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ekf.P, P, rtol=1e-9, atol=1e-12)


def test_joseph_form_keeps_P_symmetric_positive_definite() -> None:
    rng = np.random.default_rng(2024)
    ekf = WindEKF(q=(1e-4, 1e-5, 1e-8), r=0.25)
    min_eig = math.inf
    for k in range(10_000):
        z, v_gps, psi_gps = random_inputs(rng)
        if k % 7 == 0:  # occasionally an outlier
            z += rng.standard_cauchy()
        ekf.update(z, v_gps, psi_gps)
        if k % 50 == 0 or k > 9_900:
            P = ekf.P
            assert np.array_equal(P, P.T)
            min_eig = min(min_eig, float(np.linalg.eigvalsh(P)[0]))
    assert min_eig > 0.0
    assert np.all(np.isfinite(ekf.P))


def test_joseph_update_reference_is_symmetric_psd() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        A = rng.normal(size=(3, 3))
        P = A @ A.T + 1e-6 * np.eye(3)
        H = rng.normal(size=3)
        K = rng.normal(size=3)  # any gain, not only the optimal one
        Pn = joseph_update(P, H, K, 0.5)
        np.testing.assert_allclose(Pn, Pn.T, rtol=1e-12, atol=1e-12)
        assert np.linalg.eigvalsh(0.5 * (Pn + Pn.T))[0] > -1e-10


# ------------------------------------------------------------------ convergence
def circle_flight(seed: int, ekf: WindEKF, v_w: float = 6.8, psi_w: float = 1.4,
                  a: float = 0.95, v_air: float = 25.0, period_s: float = 60.0,
                  duration_s: float = 600.0, dt: float = 0.1, sigma: float = 0.5
                  ) -> np.ndarray:
    """Fly circles at constant airspeed; pitot = a v_air + N(0, sigma^2). Returns residuals."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / dt))
    r1 = np.empty(n)
    for k in range(n):
        v_g, psi_g = ground_velocity(v_air, 2 * math.pi * k * dt / period_s, v_w, psi_w)
        r1[k] = ekf.update(a * v_air + sigma * rng.standard_normal(), v_g, psi_g)
    return r1


@pytest.mark.parametrize("seed", range(8))
def test_converges_to_true_wind_on_circle_flight(seed: int) -> None:
    # 10 laps of 60 s at 25 m/s in a 6.8 m/s wind blowing towards 1.4 rad, pitot scale 0.95.
    # p0 of the scale 1e-4: with 1e-3 the scale can absorb the wind in the first lap and a
    # fraction of the seeds then lock onto a wrong wind (see the report of this module).
    ekf = WindEKF(q=(1e-4, 1e-5, 1e-8), r=0.25, x0=(0.0, 0.0, 1.0), p0=(25.0, 3.0, 1e-4))
    r1 = circle_flight(seed, ekf)
    assert ekf.v_w == pytest.approx(6.8, abs=0.25)
    assert abs(wrap_angle(ekf.psi_w - 1.4)) < 0.08
    assert ekf.a == pytest.approx(0.95, abs=0.005)
    # the residual is then the pitot noise: zero mean, standard deviation sigma
    tail = r1[3000:]
    assert abs(tail.mean()) < 0.05
    assert tail.std() == pytest.approx(0.5, rel=0.1)
    assert ekf.innovation_var == pytest.approx(0.25, rel=0.1)


def test_from_wrong_direction_and_sign_normalisation() -> None:
    # start with the wind pointing the wrong way: v_w may go negative in an update and is
    # mapped to (|v_w|, psi_w + pi); the filter still ends at the true wind
    ekf = WindEKF(x0=(5.0, 0.0, 1.0), p0=(25.0, 3.0, 1e-4))
    circle_flight(1, ekf, psi_w=-2.5)
    assert ekf.v_w >= 0.0
    assert ekf.v_w == pytest.approx(6.8, abs=0.25)
    assert abs(wrap_angle(ekf.psi_w + 2.5)) < 0.08


def test_negative_wind_speed_is_mapped_back() -> None:
    ekf = WindEKF(x0=(0.1, 0.0, 1.0), p0=(25.0, 0.1, 1e-6))
    x_prior = ekf.x
    ekf.update(25.0, 20.0, 0.0)  # h = 19.9 -> v_w pushed well below zero
    x_ref, P_ref, _, _ = wind_ekf_step(x_prior, np.diag([25.0, 0.1, 1e-6]), np.diag(ekf.Q),
                                       ekf.r, 25.0, 20.0, 0.0)
    assert ekf.v_w > 0.0
    assert abs(wrap_angle(ekf.psi_w - math.pi)) < 0.2
    np.testing.assert_allclose(ekf.x, x_ref, rtol=1e-12)
    np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-12, atol=1e-15)
    # the mapping does not change the predicted measurement
    raw = np.array([-ekf.v_w, ekf.psi_w - math.pi, ekf.a])
    assert measurement(raw, 20.0, 0.0) == pytest.approx(measurement(ekf.x, 20.0, 0.0))


# ------------------------------------------------------------------ angles
@pytest.mark.parametrize(("angle", "wrapped"), [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (-1.5 * math.pi, 0.5 * math.pi), (2 * math.pi + 0.1, 0.1), (-7.0, -7.0 + 2 * math.pi),
])
def test_wrap_angle(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert -math.pi < wrap_angle(angle) <= math.pi


def test_direction_stays_wrapped() -> None:
    ekf = WindEKF(x0=(3.0, 4.0, 1.0))
    assert -math.pi < ekf.psi_w <= math.pi
    assert ekf.psi_w == pytest.approx(4.0 - 2 * math.pi)
    ekf.x = [2.0, -10.0, 1.0]
    assert ekf.psi_w == pytest.approx(wrap_angle(-10.0))
    rng = np.random.default_rng(4)
    for _ in range(3000):
        ekf.update(*random_inputs(rng))
        assert -math.pi < ekf.psi_w <= math.pi
    # course across the +-pi seam: same prediction as for the unwrapped course
    ekf2 = WindEKF(x0=(5.0, 3.1, 1.0))
    h1 = ekf2.update(20.0, 25.0, -3.1, hold=True)
    h2 = ekf2.update(20.0, 25.0, -3.1 + 2 * math.pi, hold=True)
    assert h1 == pytest.approx(h2, abs=1e-12)


# ------------------------------------------------------------------ hold and GPS outage
def test_hold_leaves_state_and_covariance_untouched() -> None:
    ekf = WindEKF()
    rng = np.random.default_rng(8)
    for _ in range(50):
        ekf.update(*random_inputs(rng))
    x, P = ekf.x, ekf.P
    r1 = ekf.update(30.0, 28.0, 1.0, hold=True)
    assert np.array_equal(ekf.x, x) and np.array_equal(ekf.P, P)
    assert r1 == pytest.approx(30.0 - measurement(x, 28.0, 1.0), rel=1e-13)
    assert ekf.innovation == r1
    assert ekf.v_gps2air == pytest.approx(measurement(x, 28.0, 1.0), rel=1e-13)
    H = measurement_jacobian(x, 28.0, 1.0)
    assert ekf.innovation_var == pytest.approx(H @ P @ H + ekf.r, rel=1e-12)  # no Q added
    assert ekf.last_update_skipped is False


def test_gps_invalid_skips_update() -> None:
    ekf = WindEKF()
    rng = np.random.default_rng(6)
    for _ in range(20):
        ekf.update(*random_inputs(rng))
    x, P, v_g2a, s = ekf.x, ekf.P, ekf.v_gps2air, ekf.innovation_var
    assert ekf.update(99.0, math.nan, math.nan, gps_valid=False) == 0.0
    assert ekf.innovation == 0.0 and ekf.last_update_skipped is True
    assert np.array_equal(ekf.x, x)
    np.testing.assert_allclose(ekf.P, P + ekf.Q, rtol=1e-15)  # time update (12) only
    assert ekf.v_gps2air == v_g2a and ekf.innovation_var == s
    # with hold as well: nothing at all changes
    P = ekf.P
    assert ekf.update(99.0, 0.0, 0.0, hold=True, gps_valid=False) == 0.0
    assert np.array_equal(ekf.P, P)
    ekf.update(25.0, 26.0, 0.1)
    assert ekf.last_update_skipped is False


# ------------------------------------------------------------------ plumbing
def test_pickle_and_deepcopy_continue_identically() -> None:
    rng = np.random.default_rng(10)
    ekf = WindEKF()
    for _ in range(30):
        ekf.update(*random_inputs(rng))
    clones = [pickle.loads(pickle.dumps(ekf)), copy.deepcopy(ekf)]
    inputs = [random_inputs(rng) for _ in range(30)]
    out = [ekf.update(*u) for u in inputs]
    for c in clones:
        assert [c.update(*u) for u in inputs] == out
        assert np.array_equal(c.P, ekf.P) and np.array_equal(c.x, ekf.x)


def test_properties_return_fresh_arrays_and_are_settable() -> None:
    ekf = WindEKF(x0=(1.0, 0.5, 1.0), p0=(4.0, 1.0, 1e-3))
    x = ekf.x
    x[0] = 99.0
    assert ekf.v_w == 1.0
    assert ekf.x.shape == (3,) and ekf.P.shape == (3, 3) and ekf.x.dtype == np.float64
    new_P = np.array([[2.0, 0.1, 0.0], [0.1, 1.0, 0.01], [0.0, 0.01, 1e-4]])
    ekf.P = new_P
    np.testing.assert_array_equal(ekf.P, new_P)
    np.testing.assert_array_equal(ekf.Q, np.diag([1e-4, 1e-5, 1e-8]))
    with pytest.raises(ValueError, match="P: must be symmetric"):
        ekf.P = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    with pytest.raises(ValueError, match="P: expected a finite 3x3"):
        ekf.P = np.eye(2)
    with pytest.raises(ValueError, match="x: expected three numbers"):
        ekf.x = [1.0, 2.0]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"r": 0.0}, "r: measurement variance"),
    ({"r": math.nan}, "r: measurement variance"),
    ({"q": (1e-4, -1.0, 0.0)}, "q: variances must be >= 0"),
    ({"q": (1e-4, 1e-5)}, "q: expected three numbers"),
    ({"x0": (-1.0, 0.0, 1.0)}, r"x0: wind speed x0\[0\]"),
    ({"x0": (0.0, 0.0, 0.0)}, r"x0: pitot scale x0\[2\]"),
    ({"x0": (0.0, math.inf, 1.0)}, "x0: must be finite"),
    ({"p0": (1.0, 1.0, -1.0)}, "p0: variances must be >= 0"),
    ({"p0": "abc"}, "p0: expected three numbers"),
])
def test_constructor_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        WindEKF(**kwargs)


def test_non_finite_measurement_raises_and_keeps_state() -> None:
    ekf = WindEKF()
    ekf.update(25.0, 26.0, 0.1)
    x, P = ekf.x, ekf.P
    with pytest.raises(ValueError, match="non-finite input"):
        ekf.update(math.nan, 26.0, 0.1)
    assert np.array_equal(ekf.x, x) and np.array_equal(ekf.P, P)
