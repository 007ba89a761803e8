"""The GLRT kernel's line-search likelihood (one log of a product) against the sum of logs."""

import math

import numpy as np
import pytest

from airspeed_fdi import glrt

pytestmark = pytest.mark.skipif(not glrt.kernel_available(), reason="numba kernel unavailable")


@pytest.mark.parametrize("seed", range(4))
def test_fast_loglik_agrees_with_the_sum_of_logs(seed):
    from airspeed_fdi._glrt_kernel import _loglik, _loglik_fast

    rng = np.random.default_rng(seed)
    for n in (3, 10, 25, 50, 400):
        z = rng.uniform(-2.0, 2.0, n)
        for p in (0.0, float(z[0]), 1.5):
            for b in (1e-150, 1e-60, 1e-9, 1e-3, 0.3, 4.0):
                exact = _loglik(z, n, p, b)
                assert _loglik_fast(z, n, p, b) == pytest.approx(
                    exact, rel=1e-13, abs=1e-13 * n), (n, p, b)


def test_fast_loglik_survives_a_window_at_one_value():
    from airspeed_fdi._glrt_kernel import _loglik, _loglik_fast

    z = np.full(25, 0.75)
    b = 1e-150  # every term b^2 = 1e-300: the product alone would underflow
    assert math.isfinite(_loglik_fast(z, 25, 0.75, b))
    assert _loglik_fast(z, 25, 0.75, b) == pytest.approx(_loglik(z, 25, 0.75, b), rel=1e-13)


@pytest.mark.parametrize("refit", [False, True])
def test_statistic_from_one_log_matches_the_sum_of_logs(refit):
    """(42) from the product of the ratios equals the reference's N logs at the same
    estimates to 1e-13 (absolute, in log L_G) on residual-like and outlier windows."""
    from airspeed_fdi._glrt_kernel import glrt_update

    rng = np.random.default_rng(7)
    null_scale = "refit" if refit else "h1"
    for k in range(300):
        n = int(rng.integers(3, 60))
        x = 0.5 * rng.standard_cauchy(n) + (2.0 if k % 3 == 0 else 0.0)
        if k % 7 == 0:
            x[0] = 1e9
        status, x0, beta, beta0, log_lg = glrt_update(x, n, 0.0, 0.0, refit)
        assert status >= 0
        if refit:
            scale = glrt._pow2_scale(x)
            z = x / scale
            d = z - x0 / scale
            b, b0 = beta / scale, beta0 / scale
            ref = n * math.log(b / b0) + float(np.sum(np.log((b0 * b0 + z * z) / (b * b + d * d))))
            ref = min(max(ref, 0.0), glrt.LOG_SATURATION)
        else:
            ref = glrt.cauchy_log_glr(x, x0, beta, null_scale=null_scale)
        assert log_lg == pytest.approx(ref, rel=1e-12, abs=1e-13), (k, n)


@pytest.mark.parametrize("seed", range(3))
def test_one_pass_likelihood_and_newton_sums_equal_the_separate_passes(seed):
    """:func:`_loglik_and_slopes` (and its null twin) give, bit for bit, the line-search
    likelihood and the Newton sums that separate passes over the window give."""
    from airspeed_fdi._glrt_kernel import (
        _loglik_and_slopes,
        _loglik_fast,
        _null_loglik_and_slopes,
    )

    rng = np.random.default_rng(seed)
    for n in (3, 25, 50):
        z = rng.standard_cauchy(n)
        z[: n // 5] = 0.25  # ties
        for p in (0.0, 0.25, float(np.median(z))):
            for b in (1e-150, 1e-9, 0.3, 4.0):
                ll, *sums = _loglik_and_slopes(z, n, p, b)
                u = [(float(x) - p) / b for x in z]
                w = [1.0 / (1.0 + v * v) for v in u]
                want = [0.0] * 5
                for v, q in zip(u, w, strict=True):  # the reference's order, term by term
                    want[0] += v * q
                    want[1] += q
                    want[2] += (v * v - 1.0) * (q * q)
                    want[3] += v * v * (q * q)
                    want[4] += v * (q * q)
                assert ll == _loglik_fast(z, n, p, b)
                assert sums == want, (n, p, b)
            ll0, s_w, s_h = _null_loglik_and_slopes(z, n, b)
            u2 = [float(x) * float(x) / (b * b) for x in z]
            w = [1.0 / (1.0 + v) for v in u2]
            assert ll0 == _loglik_fast(z, n, 0.0, b)
            assert s_w == sum(w)  # left to right, as the loop
            acc = 0.0
            for v, q in zip(u2, w, strict=True):
                acc += v * q * q
            assert s_h == acc


def test_rank_sort_is_the_stable_sort_ties_and_signed_zeros_included():
    from airspeed_fdi._glrt_kernel import _sort_into

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 7, 25, 60):
        for z in (rng.standard_cauchy(n), rng.integers(-2, 3, n).astype(float),
                  np.where(rng.random(n) < 0.5, 0.0, -0.0), np.full(n, 1.5)):
            a = np.full(n, np.nan)
            _sort_into(z, n, a)
            want = np.sort(z, kind="stable")
            np.testing.assert_array_equal(a, want)
            assert np.array_equal(np.signbit(a), np.signbit(want))  # -0.0 stays where it was
