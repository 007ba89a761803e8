"""Tests of the Weibull/Gumbel threshold design (43)-(44)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from airspeed_fdi.thresholds import (
    design_threshold,
    detection_probability,
    gumbel_fit,
    per_hour_to_per_sample,
    per_sample_to_per_hour,
    pool_scaled,
    weibull_false_alarm,
    weibull_fit,
    weibull_fit_ci,
    weibull_threshold,
)


@pytest.fixture(scope="module")
def weibull_sample() -> np.ndarray:
    return stats.weibull_min.rvs(0.6, scale=19.0, size=20000, random_state=20240601)


def test_paper_gamma1() -> None:
    # Section VIII-B: b_w = 19, k_w = 0.6, T_s = 0.1 s, 0.003 % per hour -> gamma_1 ~ 3000
    p = per_hour_to_per_sample(3e-5, 0.1)
    gamma = weibull_threshold(19.0, 0.6, p)
    assert gamma == pytest.approx(3000.0, rel=0.02)


def test_threshold_closed_form_and_inverse() -> None:
    gamma = weibull_threshold(2.0, 1.5, 1e-4)
    assert gamma == pytest.approx(2.0 * math.log(1e4) ** (1 / 1.5), rel=1e-14)
    assert weibull_false_alarm(2.0, 1.5, gamma) == pytest.approx(1e-4, rel=1e-12)
    # k = 1: exponential distribution, gamma = b ln(1/p)
    assert weibull_threshold(3.0, 1.0, 0.05) == pytest.approx(3.0 * math.log(20.0), rel=1e-14)


def test_per_hour_round_trip_and_model() -> None:
    dt = 0.1
    for p_hour in (1e-9, 3e-5, 0.01, 0.5, 0.999):
        p = per_hour_to_per_sample(p_hour, dt)
        assert per_sample_to_per_hour(p, dt) == pytest.approx(p_hour, rel=1e-10)
    # independent samples: 36000 samples per hour at 0.1 s
    p = 1e-6
    assert per_sample_to_per_hour(p, dt) == pytest.approx(1 - (1 - p) ** 36000, rel=1e-9)


def test_weibull_fit_recovers_truth(weibull_sample: np.ndarray) -> None:
    b, k = weibull_fit(weibull_sample)
    assert b == pytest.approx(19.0, rel=0.05)
    assert k == pytest.approx(0.6, rel=0.02)


def test_weibull_fit_matches_scipy(weibull_sample: np.ndarray) -> None:
    b, k = weibull_fit(weibull_sample)
    k_s, _, b_s = stats.weibull_min.fit(weibull_sample, floc=0)
    assert b == pytest.approx(b_s, rel=1e-4)
    assert k == pytest.approx(k_s, rel=1e-4)


def test_weibull_fit_is_a_maximum(weibull_sample: np.ndarray) -> None:
    b, k = weibull_fit(weibull_sample)

    def ll(bb: float, kk: float) -> float:
        return float(np.sum(stats.weibull_min.logpdf(weibull_sample, kk, scale=bb)))

    best = ll(b, k)
    for db, dk in ((1e-3, 0), (-1e-3, 0), (0, 1e-3), (0, -1e-3)):
        assert ll(b * (1 + db), k * (1 + dk)) < best


def test_weibull_fit_scale_equivariant(weibull_sample: np.ndarray) -> None:
    b, k = weibull_fit(weibull_sample)
    b2, k2 = weibull_fit(1e6 * weibull_sample)
    assert b2 == pytest.approx(1e6 * b, rel=1e-10)
    assert k2 == pytest.approx(k, rel=1e-10)


def test_weibull_ci_covers_truth_and_shrinks(weibull_sample: np.ndarray) -> None:
    ci = weibull_fit_ci(weibull_sample, level=0.99)
    assert ci.b_lo < 19.0 < ci.b_hi
    assert ci.k_lo < 0.6 < ci.k_hi
    assert ci.b_lo < ci.b_w < ci.b_hi and ci.k_lo < ci.k_w < ci.k_hi
    small = weibull_fit_ci(weibull_sample[:2000], level=0.99)
    # Wald widths scale like 1/sqrt(n): factor sqrt(10) ~ 3.16
    ratio = (small.k_hi - small.k_lo) / (ci.k_hi - ci.k_lo)
    assert 2.5 < ratio < 4.0
    narrow = weibull_fit_ci(weibull_sample, level=0.5)
    assert narrow.k_hi - narrow.k_lo < ci.k_hi - ci.k_lo


def test_weibull_ci_matches_expected_information(weibull_sample: np.ndarray) -> None:
    # expected Fisher information of k: n (pi^2/6 + (1 - euler_gamma)^2) / k^2 for the
    # marginal with b known; with b estimated var(k) = 6 k^2 / (pi^2 n)
    ci = weibull_fit_ci(weibull_sample, level=0.95)
    n = weibull_sample.size
    se_k = math.sqrt(6.0) * ci.k_w / (math.pi * math.sqrt(n))
    half = 0.5 * math.log(ci.k_hi / ci.k_lo) * ci.k_w
    assert half == pytest.approx(1.959964 * se_k, rel=0.05)


def test_pool_scaled_and_design(weibull_sample: np.ndarray) -> None:
    rng = np.random.default_rng(7)
    flights = [b * stats.weibull_min.rvs(0.6, size=5000, random_state=rng)
               for b in (10.0, 19.0, 40.0)]
    pooled, bs, ks = pool_scaled(flights)
    assert pooled.size == 15000
    assert np.allclose(bs, [10.0, 19.0, 40.0], rtol=0.08)
    assert np.allclose(ks, 0.6, rtol=0.05)
    b_p, k_p = weibull_fit(pooled)
    assert b_p == pytest.approx(1.0, rel=0.02)
    worst = design_threshold(flights, 3e-5, 0.1, "worst")
    mean = design_threshold(flights, 3e-5, 0.1, "mean")
    assert worst.gamma > mean.gamma
    assert worst.b_w == pytest.approx(bs.max() * b_p, rel=1e-12)
    assert worst.gamma == pytest.approx(
        weibull_threshold(worst.b_w, k_p, per_hour_to_per_sample(3e-5, 0.1)), rel=1e-12)


def test_gumbel_fit_matches_scipy() -> None:
    x = stats.gumbel_r.rvs(loc=3.0, scale=2.0, size=5000, random_state=11)
    mu, beta = gumbel_fit(x)
    mu_s, beta_s = stats.gumbel_r.fit(x)
    assert mu == pytest.approx(mu_s, rel=1e-6)
    assert beta == pytest.approx(beta_s, rel=1e-6)
    assert mu == pytest.approx(3.0, abs=0.1) and beta == pytest.approx(2.0, rel=0.05)
    # location-scale equivariance
    mu2, beta2 = gumbel_fit(1e3 + 10.0 * x)
    assert mu2 == pytest.approx(1e3 + 10.0 * mu, rel=1e-9)
    assert beta2 == pytest.approx(10.0 * beta, rel=1e-9)


def test_detection_probability() -> None:
    x = stats.gumbel_r.rvs(loc=3.0, scale=2.0, size=5000, random_state=12)
    mu, beta = gumbel_fit(x)
    pd_g = detection_probability(x, 5.0, "gumbel")
    assert pd_g == pytest.approx(1 - math.exp(-math.exp(-(5.0 - mu) / beta)), rel=1e-12)
    pd_e = detection_probability(x, 5.0, "empirical")
    assert pd_e == float(np.mean(x > 5.0))
    assert abs(pd_g - pd_e) < 0.02
    assert detection_probability([1.0, 2.0, 3.0, 4.0], 3.0, "empirical") == 0.25
    y = np.exp(x)
    assert detection_probability(y, math.exp(5.0), "gumbel", log_scale=True) == \
        pytest.approx(pd_g, rel=1e-9)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: weibull_fit([]), "samples: empty"),
        (lambda: weibull_fit([1.0, -2.0, 3.0]), "samples: values must be > 0"),
        (lambda: weibull_fit([1.0, 0.0, 3.0]), "samples: values must be > 0"),
        (lambda: weibull_fit([2.0, 2.0]), "samples: need at least two distinct"),
        (lambda: weibull_fit([1.0, np.nan]), "samples: values must be finite"),
        (lambda: weibull_threshold(19, 0.6, 0.0), "p_fa: must be in"),
        (lambda: weibull_threshold(19, 0.6, 1.0), "p_fa: must be in"),
        (lambda: weibull_threshold(-1, 0.6, 0.1), "b_w: must be finite and > 0"),
        (lambda: weibull_threshold(19, 0.0, 0.1), "k_w: must be finite and > 0"),
        (lambda: per_hour_to_per_sample(1.5, 0.1), "p_hour: must be in"),
        (lambda: per_hour_to_per_sample(0.1, 0.0), "dt: must be finite and > 0"),
        (lambda: per_sample_to_per_hour(-0.1, 0.1), "p_sample: must be in"),
        (lambda: weibull_fit_ci([1.0, 2.0, 3.0], level=1.0), "level: must be in"),
        (lambda: pool_scaled([]), "samples_per_flight: no flights"),
        (lambda: pool_scaled([[1.0, 2.0], [1.0, -1.0]]), r"samples_per_flight\[1\]"),
        (lambda: design_threshold([[1.0, 2.0]], 1e-3, 0.1, "best"), "condition: 'best'"),
        (lambda: gumbel_fit([]), "samples: empty"),
        (lambda: detection_probability([1.0], 1.0, "normal"), "method: 'normal'"),
        (lambda: detection_probability([], 1.0), "h1_stats: empty"),
        (lambda: detection_probability([-1.0, 2.0], 1.0, log_scale=True), "h1_stats: values"),
    ],
)
def test_invalid_input(call, match: str) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=match):
        call()


# ---------------------------------------------------------------- block maxima (dependence)
from airspeed_fdi.thresholds import block_log_maxima, design_threshold_blocks  # noqa: E402


def test_block_log_maxima_closed_form():
    x = np.exp(np.arange(1.0, 13.0))  # ln x = 1..12
    np.testing.assert_allclose(block_log_maxima(x, 4), [4.001, 8.001, 12.001])
    with pytest.raises(ValueError, match="block"):
        block_log_maxima(x, 0)
    with pytest.raises(ValueError, match="two blocks"):
        block_log_maxima(x, 7)


def test_block_design_is_far_closer_to_the_per_hour_rate_on_dependent_statistics():
    """Strongly dependent statistics (AR(1) with pole 0.98, like overlapping GLRT windows on
    coloured residuals): the per-sample design (44) is exceeded in every held-out hour, the
    block-maxima design in a few times the requested 10 % (the Weibull tail of the block
    maxima is only approximate).  Seeded, 400 h, bounds with wide margins."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(3)
    dt, hours = 0.1, 400
    n = int(hours * 3600 / dt)
    z = lfilter([0.2], [1.0, -0.98], rng.standard_normal(n))
    g = np.exp(np.abs(z) ** 1.5)
    calib = [g[: n // 4], g[n // 4: n // 2]]
    held_max = g[n // 2:].reshape(-1, int(3600 / dt)).max(axis=1)
    per_sample = np.mean(held_max >= design_threshold(calib, 0.1, dt).gamma)
    blocks = np.mean(held_max >= design_threshold_blocks(calib, 0.1, dt, block_s=60.0).gamma)
    assert per_sample > 0.9
    assert 0.05 < blocks < 0.6
