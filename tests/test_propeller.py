"""Propeller thrust (1)-(4) and the pitch scaling (2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from airspeed_fdi.propeller import (
    BANSHEE_DIAMETER_M,
    BANSHEE_K_T0,
    BANSHEE_K_T1,
    BANSHEE_PITCH_M,
    BANSHEE_PITCH_RATIO,
    N_MIN_REV_S,
    PropellerModel,
    pitch_scaled_k_t,
)

PROP = PropellerModel()


def test_banshee_constants() -> None:
    assert BANSHEE_DIAMETER_M == pytest.approx(0.6604, abs=1e-12)
    assert BANSHEE_PITCH_M == pytest.approx(32 * 0.0254, abs=1e-12)
    assert BANSHEE_PITCH_RATIO == pytest.approx(1.23, abs=5e-3)
    # the linear law stays inside the band quoted for a two-bladed P/D ~ 1.2 propeller
    assert PROP.k_t(1.0) == pytest.approx(0.085, abs=1e-12)
    assert 0.08 <= PROP.k_t(1.0) <= 0.09
    assert -BANSHEE_K_T0 / BANSHEE_K_T1 == pytest.approx(1.3, abs=1e-12)  # zero thrust
    assert BANSHEE_K_T1 < 0.0 < BANSHEE_K_T0
    assert (PROP.diameter, PROP.k_t0, PROP.k_t1) == (BANSHEE_DIAMETER_M, BANSHEE_K_T0,
                                                     BANSHEE_K_T1)


def test_advance_ratio_closed_form_and_guard() -> None:
    assert PROP.advance_ratio(100.0, 66.04) == pytest.approx(66.04 / (100.0 * 0.6604),
                                                             rel=1e-15)
    assert PROP.advance_ratio(0.0, 10.0) == pytest.approx(10.0 / (N_MIN_REV_S * 0.6604))
    assert math.isfinite(PROP.advance_ratio(0.0, 10.0))
    j = PROP.advance_ratio(np.array([0.0, 50.0, 100.0]), np.array([10.0, 33.02, 66.04]))
    np.testing.assert_allclose(j[1:], [1.0, 1.0], rtol=1e-14)
    assert np.all(np.isfinite(j))


def test_k_t_linear() -> None:
    m = PropellerModel(diameter=0.5, k_t0=0.3, k_t1=-0.25)
    assert m.k_t(0.0) == 0.3
    assert m.k_t(0.8) == pytest.approx(0.3 - 0.2, rel=1e-15)
    np.testing.assert_allclose(m.k_t([0.0, 1.2]), [0.3, 0.0], atol=1e-15)


def test_dimensional_coefficients() -> None:
    m = PropellerModel(diameter=0.5, k_t0=0.3, k_t1=-0.25)
    assert m.t_nn(1.2) == pytest.approx(0.3 * 1.2 * 0.5 ** 4, rel=1e-15)
    assert m.t_nu(1.2) == pytest.approx(-0.25 * 1.2 * 0.5 ** 3, rel=1e-15)
    # relations of Section III: T_nn / T_nu = k_T0 d / k_T1; both proportional to rho
    assert m.t_nn(1.0) / m.t_nu(1.0) == pytest.approx(0.3 * 0.5 / -0.25, rel=1e-14)
    assert m.t_nn(0.6) == pytest.approx(0.5 * m.t_nn(1.2), rel=1e-15)
    np.testing.assert_allclose(m.t_nu(np.array([1.0, 2.0])), [m.t_nu(1.0), m.t_nu(2.0)])


def test_thrust_equals_dimensional_k_t() -> None:
    # (3) with T_nn, T_nu equals (1) with (4) at every operating point, floats and arrays
    rng = np.random.default_rng(7)
    n = rng.uniform(5.0, 150.0, 200)
    v = rng.uniform(0.0, 90.0, 200)
    rho = rng.uniform(0.3, 1.3, 200)
    d = PROP.diameter
    expected = PROP.k_t(PROP.advance_ratio(n, v)) * rho * n ** 2 * d ** 4  # (1)
    np.testing.assert_allclose(PROP.thrust(n, v, rho), expected, rtol=1e-12)
    for i in range(5):
        t = PROP.thrust(float(n[i]), float(v[i]), float(rho[i]))
        assert type(t) is float
        assert t == pytest.approx(float(expected[i]), rel=1e-12)
    assert PROP.thrust(0.0, 30.0, 1.225) == 0.0


def test_banshee_thrust_level_flight_order_of_magnitude() -> None:
    # J = 1, sea level: k_T = 0.085 -> about 200 N at n = 100 1/s
    t = PROP.thrust(100.0, 100.0 * BANSHEE_DIAMETER_M, 1.225)
    assert t == pytest.approx(0.085 * 1.225 * 100.0 ** 2 * BANSHEE_DIAMETER_M ** 4, rel=1e-12)
    assert 190.0 < t < 205.0


def test_pitch_scaling_shifts_curve() -> None:
    ref = PropellerModel(diameter=0.5, k_t0=0.3, k_t1=-0.25)
    # same pitch: identical
    assert pitch_scaled_k_t(ref.k_t, 0.9, 1.1, 1.1) == ref.k_t(0.9)
    # (2): k_T(J) = k_ref(J - dP'); coarser pitch -> more thrust at the same J
    k = pitch_scaled_k_t(ref.k_t, 0.9, 1.3, 1.1)
    assert k == pytest.approx(ref.k_t(0.9 - 0.2), rel=1e-14)
    assert k > ref.k_t(0.9)
    # zero-thrust advance ratio moves by exactly dP'
    j0 = 0.3 / 0.25
    assert pitch_scaled_k_t(ref.k_t, j0 + 0.2, 1.3, 1.1) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(pitch_scaled_k_t(ref.k_t, [0.5, 1.0], 1.0, 1.1),
                               ref.k_t(np.array([0.6, 1.1])), rtol=1e-14)
    # works with any callable reference curve
    assert pitch_scaled_k_t(lambda j: 1.0 - j * j, 1.0, 1.5, 1.0) == pytest.approx(0.75)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"diameter": 0.0}, "diameter"),
    ({"diameter": -1.0}, "diameter"),
    ({"diameter": math.nan}, "diameter"),
    ({"k_t0": math.inf}, "k_t0"),
    ({"k_t1": "x"}, "k_t1"),
])
def test_validation(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PropellerModel(**kwargs)


def test_pitch_scaling_validation() -> None:
    with pytest.raises(ValueError, match="pitch_ratio_ref"):
        pitch_scaled_k_t(PROP.k_t, 1.0, 1.2, 0.0)
    with pytest.raises(ValueError, match="pitch_ratio"):
        pitch_scaled_k_t(PROP.k_t, 1.0, math.nan, 1.2)


def test_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        PROP.diameter = 1.0  # type: ignore[misc]
