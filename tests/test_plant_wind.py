"""Wind: MIL-HDBK-1797 Dryden intensities/scales, spectra of a long seeded realisation,
mean-wind profile and discrete gusts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from airspeed_fdi.plant.wind import (
    FT,
    KT,
    Turbulence,
    WindSpec,
    dryden_psd,
    dryden_scales,
    dryden_zoh,
    gust_block,
    mean_wind,
)

V = 50.0
DT = 0.02


def test_low_altitude_scales_and_intensities_are_mil_hdbk_1797():
    h = 250.0  # m, below 1000 ft
    h_ft = h / FT
    su, sv, sw, lu, lv, lw = dryden_scales("moderate", h)
    c = 0.177 + 0.000823 * h_ft
    assert sw == pytest.approx(0.1 * 30.0 * KT, rel=1e-12)  # sigma_w = 0.1 W20, W20 = 30 kt
    assert su == pytest.approx(sw / c**0.4, rel=1e-12) and sv == su
    assert lu == pytest.approx(h / c**1.2, rel=1e-12)
    assert lv == pytest.approx(lu / 2, rel=1e-12) and lw == pytest.approx(h / 2, rel=1e-12)
    light, severe = dryden_scales("light", h), dryden_scales("severe", h)
    assert light[2] == pytest.approx(sw / 2) and severe[2] == pytest.approx(1.5 * sw)


def test_medium_altitude_uses_the_exceedance_table():
    su, sv, sw, lu, lv, lw = dryden_scales("moderate", 3750 * FT)
    assert su == sv == sw == pytest.approx(10.6 * FT)  # 1e-3 row at 3750 ft
    assert lu == pytest.approx(1750 * FT) and lv == lw == pytest.approx(875 * FT)
    assert dryden_scales("none", 300.0)[:3] == (0.0, 0.0, 0.0)
    # linear in altitude between the low-altitude model (1000 ft) and the table (2000 ft)
    mid = dryden_scales("moderate", 1500 * FT)[0]
    assert mid == pytest.approx(0.5 * (dryden_scales("moderate", 1000 * FT)[0]
                                       + dryden_scales("moderate", 2000 * FT)[0]))


@pytest.fixture(scope="module")
def realisation() -> tuple[Turbulence, list[np.ndarray]]:
    turb = Turbulence("moderate", 1.0, 300.0, V, DT, np.random.default_rng(42))
    blocks = [turb.block(2**16) for _ in range(6)]  # 131 min at 50 Hz
    return turb, [np.concatenate([b[i] for b in blocks]) for i in range(3)]


def test_dryden_intensities_of_a_long_realisation(realisation):
    turb, series = realisation
    for x, sigma in zip(series, turb.sigmas, strict=True):
        assert abs(x.mean()) < 0.15 * sigma
        assert x.std() == pytest.approx(sigma, rel=0.12)


@pytest.mark.parametrize("k, comp", [(0, "u"), (1, "v"), (2, "w")])
def test_dryden_spectra_match_the_analytic_psd(realisation, k, comp):
    turb, series = realisation
    f, pxx = welch(series[k], fs=1.0 / DT, nperseg=2**14)
    omega = 2 * math.pi * f
    analytic = 2 * math.pi * dryden_psd(omega, turb.sigmas[k], turb.lengths[k], V, comp)
    edges = np.geomspace(0.01, 2.0, 8)  # Hz bands
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        band = (f >= lo) & (f < hi)
        ratio = pxx[band].mean() / analytic[band].mean()
        assert 0.7 < ratio < 1.4, (comp, lo, hi, ratio)


def test_analytic_psd_integrates_to_the_variance():
    w = np.linspace(0, 2000, 2_000_001)
    for comp in "uvw":
        val = np.trapezoid(dryden_psd(w, 1.3, 200.0, V, comp), w)
        assert val == pytest.approx(1.3**2, rel=2e-3)


def test_patch_envelope_keeps_the_intensity_and_fattens_the_tails():
    a = Turbulence("moderate", 1.0, 300.0, V, DT, np.random.default_rng(5))
    b = Turbulence("moderate", 1.0, 300.0, V, DT, np.random.default_rng(5),
                   intermittency=0.7, patch_length_m=1000.0)
    xa = np.concatenate([a.block(2**16)[0] for _ in range(8)])
    xb = np.concatenate([b.block(2**16)[0] for _ in range(8)])
    assert xb.std() == pytest.approx(xa.std(), rel=0.25)

    def kurt(x: np.ndarray) -> float:
        return float(np.mean((x - x.mean()) ** 4) / x.var() ** 2)

    assert kurt(xa) < 3.5 < 4.5 < kurt(xb)


def test_mean_wind_profile_and_direction_convention():
    spec = WindSpec(speed=6.0, direction=math.pi / 2, reference_altitude=300.0,
                    profile_exponent=1 / 7)
    wn, we, dwn, dwe = mean_wind(spec, 300.0)
    assert wn == pytest.approx(0.0, abs=1e-12) and we == pytest.approx(6.0)  # towards east
    _, we2, _, dwe2 = mean_wind(spec, 600.0)
    assert we2 == pytest.approx(6.0 * 2 ** (1 / 7))
    assert dwe2 == pytest.approx((1 / 7) * we2 / 600.0)


def test_discrete_gust_is_one_minus_cosine():
    gusts = np.array([[10.0, 4.0, 3.0, -4.0, 1.0]])
    t = np.array([9.0, 10.0, 11.0, 12.0, 14.0, 15.0])
    gn, ge, gd = gust_block(gusts, t)
    np.testing.assert_allclose(gn, [0, 0, 1.5, 3.0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ge, [0, 0, -2.0, -4.0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(gd, [0, 0, 0.5, 1.0, 0, 0], atol=1e-12)


@pytest.mark.parametrize("level", ["light", "moderate", "severe"])
def test_dryden_zoh_equals_the_python_control_discretisation(level):
    """dryden_filters' coefficients (scipy alone) are python-control's bit for bit: the
    turbulence, hence every flight, is unchanged by not importing control."""
    from airspeed_fdi.plant.wind import discretise, dryden_scales, dryden_transfer_functions

    for h, v, dt, scale in [(50.0, 18.0, 0.01, 1.0), (150.0, 25.0, 0.02, 0.5),
                            (300.0, 33.0, 1 / 60, 1.7), (1500.0, 50.0, 0.005, 1.0),
                            (2500.0, 25.0, 0.01, 0.3)]:
        s = dryden_scales(level, h)
        sigmas, lengths = tuple(scale * x for x in s[:3]), s[3:]
        ref = discretise(dryden_transfer_functions(sigmas, lengths, v), dt)
        got = dryden_zoh(sigmas, lengths, v, dt)
        assert len(got) == len(ref) == 3
        for (b, a), (b_ref, a_ref) in zip(got, ref, strict=True):
            assert b.shape == b_ref.shape and a.shape == a_ref.shape
            assert np.array_equal(b, b_ref) and np.array_equal(a, a_ref), (h, v, dt, scale)


def test_turbulence_does_not_import_python_control():
    """A Turbulence (and so a flight or the AirframeSim FMU's initialisation) does not import
    python-control (0.5 s with the matplotlib it imports)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from airspeed_fdi.plant.wind import Turbulence\n"
            "Turbulence('moderate', 1.0, 150.0, 25.0, 0.01, np.random.default_rng(3))\n"
            "print('control' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
