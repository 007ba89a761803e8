"""Physics of the plant: trim, turn rate, propeller curve, numba == Python reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.plant import dynamics as dyn
from airspeed_fdi.plant import isa, load_aircraft
from airspeed_fdi.plant.flight import pack_params
from airspeed_fdi.plant.propulsion import bilinear_fit, efficiency, thrust_coefficient
from airspeed_fdi.plant.trim import level_inputs, trim_level

MODEL = load_aircraft("banshee")
P = pack_params(MODEL)
FUEL = MODEL.airframe.fuel_mass


def _state(v: float, h: float, n: float, thr: float, phi: float = 0.0) -> tuple:
    y = [0.0] * dyn.N_STATE
    y[dyn.X_H], y[dyn.X_V], y[dyn.X_NPROP], y[dyn.X_THR] = h, v, n, thr
    y[dyn.X_PHI], y[dyn.X_FUEL] = phi, FUEL
    return tuple(y)


def test_trim_is_an_equilibrium_at_cruise():
    tp = trim_level(P, 50.0, 300.0, FUEL)
    u = list(level_inputs(isa.density(300.0)))
    u[dyn.U_THR_C] = tp.throttle
    d = dyn.derivative(_state(50.0, 300.0, tp.n_prop, tp.throttle), tuple(u), P,
                       0, 0, 0, 0, 0, 0)
    assert abs(d[dyn.X_V]) < 1e-9  # m/s2
    # the lift balance solves with sin(alpha) ~ alpha: T (alpha - sin alpha) ~ 0.006 N left
    assert abs(d[dyn.X_GAM]) < 1e-5  # rad/s
    assert abs(d[dyn.X_NPROP]) < 1e-9  # rev/s2
    assert abs(d[dyn.X_THR]) < 1e-12
    assert 0.9 <= tp.advance_ratio <= 1.1  # the paper: J in 0.9..1.1 in nominal flight
    assert 0.3 < tp.throttle < 0.8
    assert tp.thrust * math.cos(tp.alpha) == pytest.approx(tp.drag, rel=1e-9)


@pytest.mark.parametrize("v", [40.0, 50.0, 60.0])
def test_advance_ratio_near_one_over_the_cruise_band(v):
    assert 0.85 < trim_level(P, v, 300.0, FUEL).advance_ratio < 1.15


@pytest.mark.parametrize("phi_deg", [15.0, 30.0])
def test_coordinated_turn_rate_is_g_tan_phi_over_v(phi_deg):
    phi = math.radians(phi_deg)
    v = 50.0
    tp = trim_level(P, v, 300.0, FUEL)
    u = list(level_inputs(isa.density(300.0)))
    u[dyn.U_PHI_C], u[dyn.U_THR_C] = phi, tp.throttle
    d = dyn.derivative(_state(v, 300.0, tp.n_prop, tp.throttle, phi), tuple(u), P,
                       0, 0, 0, 0, 0, 0)
    assert d[dyn.X_PSI] == pytest.approx(P[dyn.P_G] * math.tan(phi) / v, rel=1e-4)
    assert abs(d[dyn.X_GAM]) < 1e-5  # level turn
    assert d[dyn.X_PHI] == 0.0  # bank held (roll rate zero, aileron neutral)


def test_propeller_curve_is_nonlinear_and_its_tangent_is_near_the_diagnosers_bilinear():
    from airspeed_fdi.propeller import BANSHEE_K_T0, BANSHEE_K_T1

    pr = MODEL.propulsion
    k0, k1 = bilinear_fit(pr, 1.0)
    assert k0 + k1 == pytest.approx(thrust_coefficient(1.0, pr), rel=1e-12)
    # tangent within 15 % of the diagnoser's (4) at J = 0.9..1.1, not identical
    for j in (0.9, 1.0, 1.1):
        assert thrust_coefficient(j, pr) == pytest.approx(BANSHEE_K_T0 + BANSHEE_K_T1 * j,
                                                          rel=0.15)
    curvature = thrust_coefficient(0.8, pr) - (k0 + k1 * 0.8)
    assert curvature < -0.005  # concave: below its tangent away from J = 1
    assert thrust_coefficient(1.28, pr) == pytest.approx(0.0, abs=2e-3)  # zero thrust
    assert 0.7 < efficiency(1.0, pr) < 0.85


def test_numba_backend_matches_the_python_reference():
    pytest.importorskip("numba")
    from airspeed_fdi.plant.backend import functions

    adv_py, _ = functions("python")
    adv_nb, _ = functions("numba")
    tp = trim_level(P, 50.0, 300.0, FUEL)
    u = list(level_inputs(isa.density(300.0)))
    u[dyn.U_PHI_C], u[dyn.U_THR_C], u[dyn.U_GAM_C] = 0.4, 0.8, 0.05
    rng = np.random.default_rng(1)
    dist = [rng.normal(0, 1.0, 50) for _ in range(6)]
    y0 = _state(50.0, 300.0, tp.n_prop, tp.throttle)
    a = adv_py(y0, tuple(u), P, *[d.tolist() for d in dist], 0, 50, 0.02)
    b = adv_nb(y0, tuple(u), P, *dist, 0, 50, 0.02)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


def test_rk4_converges_at_fourth_order():
    tp = trim_level(P, 50.0, 300.0, FUEL)
    u = list(level_inputs(isa.density(300.0)))
    # small commands: no saturation or limiter kinks, so the solution is smooth
    u[dyn.U_PHI_C], u[dyn.U_THR_C], u[dyn.U_GAM_C] = 0.05, tp.throttle + 0.05, 0.01
    y0 = _state(50.0, 300.0, tp.n_prop, tp.throttle)
    z = [0.0] * 400

    def run(n: int) -> np.ndarray:
        return np.array(dyn.advance(y0, tuple(u), P, z, z, z, z, z, z, 0, n, 2.0 / n))

    ref, coarse, fine = run(400), run(50), run(100)
    e1 = abs(coarse[dyn.X_V] - ref[dyn.X_V])
    e2 = abs(fine[dyn.X_V] - ref[dyn.X_V])
    assert e1 / e2 > 10.0  # 2^4 = 16 for fourth order
