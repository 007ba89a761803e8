"""ISA atmosphere: table values, layer continuity, float/array paths, range errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.atmosphere import (
    H_P_MAX_M,
    H_P_MIN_M,
    R_AIR_J_KG_K,
    isa_density,
    isa_pressure,
    isa_temperature,
)

# ISA table (ICAO Doc 7488, by geopotential = pressure altitude): h_p m, T K, p Pa, rho kg/m^3
ISA_TABLE = [
    (0.0, 288.15, 101325.0, 1.2250),
    (1000.0, 281.65, 89874.6, 1.1116),
    (5000.0, 255.65, 54019.9, 0.7364),
    (11000.0, 216.65, 22632.1, 0.3639),
    (15000.0, 216.65, 12044.6, 0.1937),
    (20000.0, 216.65, 5474.9, 0.08803),
]


@pytest.mark.parametrize(("h", "t", "p", "rho"), ISA_TABLE)
def test_table_values(h: float, t: float, p: float, rho: float) -> None:
    assert isa_temperature(h) == pytest.approx(t, rel=1e-6)
    assert isa_pressure(h) == pytest.approx(p, rel=1e-4)
    assert isa_density(h) == pytest.approx(rho, rel=1e-3)


def test_sea_level_closed_form() -> None:
    assert isa_density(0.0) == pytest.approx(101325.0 / (R_AIR_J_KG_K * 288.15), rel=1e-12)
    assert isa_density(0) == pytest.approx(1.225, rel=1e-6)


def test_array_matches_scalar_and_keeps_shape() -> None:
    h = np.linspace(H_P_MIN_M, H_P_MAX_M, 37).reshape(37, 1)
    rho = isa_density(h)
    assert isinstance(rho, np.ndarray) and rho.shape == (37, 1)
    expected = np.array([[isa_density(float(v))] for v in h.ravel()])
    np.testing.assert_allclose(rho, expected, rtol=1e-13)
    np.testing.assert_allclose(isa_pressure(h), [[isa_pressure(float(v))] for v in h.ravel()],
                               rtol=1e-13)
    np.testing.assert_allclose(isa_temperature(h),
                               [[isa_temperature(float(v))] for v in h.ravel()], rtol=1e-15)


def test_scalar_returns_float() -> None:
    assert type(isa_density(1234.5)) is float
    assert type(isa_density(15000.0)) is float
    assert type(isa_pressure(np.float64(100.0))) is float


def test_continuous_at_tropopause_and_monotone() -> None:
    eps = 1e-6
    for f in (isa_temperature, isa_pressure, isa_density):
        assert f(11000.0 - eps) == pytest.approx(f(11000.0 + eps), rel=1e-8)
    rho = isa_density(np.linspace(H_P_MIN_M, H_P_MAX_M, 1001))
    assert np.all(np.diff(rho) < 0.0)


def test_ideal_gas_law_holds() -> None:
    h = np.array([-2000.0, 3000.0, 12000.0, 19000.0])
    np.testing.assert_allclose(isa_density(h) * R_AIR_J_KG_K * isa_temperature(h),
                               isa_pressure(h), rtol=1e-13)


def test_hydrostatic_balance() -> None:
    # dp/dh = -rho g0, checked by central differences in both layers
    for h in (2000.0, 16000.0):
        dpdh = (isa_pressure(h + 0.5) - isa_pressure(h - 0.5)) / 1.0
        assert dpdh == pytest.approx(-isa_density(h) * 9.80665, rel=1e-6)


@pytest.mark.parametrize("bad", [H_P_MAX_M + 1.0, H_P_MIN_M - 1.0, math.nan, math.inf])
def test_out_of_range_raises(bad: float) -> None:
    for f in (isa_temperature, isa_pressure, isa_density):
        with pytest.raises(ValueError, match="h_p"):
            f(bad)
    with pytest.raises(ValueError, match="h_p"):
        isa_density(np.array([0.0, bad]))


def test_pressure_altitude_inverts_isa_pressure_float_and_array():
    from airspeed_fdi.atmosphere import isa_pressure, isa_pressure_altitude

    h = np.array([-400.0, 0.0, 300.0, 5000.0, 10999.0])
    np.testing.assert_allclose(isa_pressure_altitude(isa_pressure(h)), h, atol=1e-6)
    assert isa_pressure_altitude(float(isa_pressure(1234.5))) == pytest.approx(1234.5, abs=1e-6)
    assert math.isnan(isa_pressure_altitude(0.0))
    assert np.isnan(isa_pressure_altitude(np.array([-1.0, np.inf]))).all()
