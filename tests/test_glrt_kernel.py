"""The GLRT kernel's passes (likelihood as one log of a product, Newton sums, sorted window)
against term-by-term references."""

import math

import numpy as np
import pytest

from airspeed_fdi import glrt

pytestmark = pytest.mark.skipif(not glrt.kernel_available(), reason="numba kernel unavailable")


@pytest.mark.parametrize("seed", range(4))
def test_product_form_likelihood_agrees_with_the_sum_of_logs(seed):
    """The passes' (40) as one log of a product (m 2^e), through the checked and the SIMD
    loop, equals the sum of N logs to 1e-13 (relative, or of N absolute)."""
    from airspeed_fdi._glrt_kernel import _ll_value, _loglik, _loglik_and_slopes

    rng = np.random.default_rng(seed)
    for n in (3, 10, 25, 50, 400):
        z = rng.uniform(-2.0, 2.0, n)
        for p in (0.0, float(z[0]), 1.5):
            for b in (1e-150, 1e-60, 1e-9, 1e-3, 0.3, 4.0):
                exact = _loglik(z, n, p, b)
                m, e, *_ = _loglik_and_slopes(z, n, p, b)
                assert 0.5 <= m < 1.0
                assert _ll_value(m, e) == pytest.approx(exact, rel=1e-13, abs=1e-13 * n), \
                    (n, p, b)


def test_product_form_survives_a_window_at_one_value():
    from airspeed_fdi._glrt_kernel import _ll_value, _loglik, _loglik_and_slopes

    z = np.full(25, 0.75)
    b = 1e-150  # every term t / beta = 1e-150: the product alone would underflow
    m, e, *_ = _loglik_and_slopes(z, 25, 0.75, b)
    assert math.isfinite(_ll_value(m, e))
    assert _ll_value(m, e) == pytest.approx(_loglik(z, 25, 0.75, b), rel=1e-13)


def test_line_search_comparison_in_product_form_is_the_comparison_of_logs():
    """:func:`_not_worse` decides l_new >= l - slack as the logs would, away from ties."""
    from airspeed_fdi._glrt_kernel import _ll_value, _not_worse

    rng = np.random.default_rng(5)
    for _ in range(20000):
        m, m_new = rng.uniform(0.5, 1.0, 2)
        e = int(rng.integers(-1000, 1000))
        e_new = e + int(rng.integers(-3, 4))
        slack = float(10.0 ** rng.uniform(-14, -8))
        gap = _ll_value(m_new, e_new) - (_ll_value(m, e) - slack)
        if abs(gap) > 1e-9 * (1.0 + abs(_ll_value(m, e))) * 1e-3:
            assert _not_worse(m_new, e_new, m, e, slack) == (gap >= 0.0)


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
    """:func:`_loglik_and_slopes` (and its null twin) give the likelihood and the Newton
    sums of separate term-by-term passes: (40) to 1e-13, the sums to 1e-13 of the sum of
    the terms' magnitudes (u from a multiplication by 1 / beta, within an ulp of the
    quotient; reassociated over SIMD lanes where beta >= 1e-3)."""
    from airspeed_fdi._glrt_kernel import (
        _ll_value,
        _loglik,
        _loglik_and_slopes,
        _null_loglik_and_slopes,
    )

    rng = np.random.default_rng(seed)
    for n in (3, 25, 50):
        z = rng.standard_cauchy(n)
        z = z / 2.0 ** math.ceil(math.log2(np.max(np.abs(z)) * 1.0001))  # scaled: |z| < 1
        z[: n // 5] = 0.25  # ties
        for p in (0.0, 0.25, float(np.median(z))):
            for b in (1e-150, 1e-71, 1e-9, 1e-3, 0.3, 4.0):
                m, e, *sums = _loglik_and_slopes(z, n, p, b)
                u = [(float(x) - p) / b for x in z]
                w = [1.0 / (1.0 + v * v) for v in u]
                want = [0.0] * 5
                size = [0.0] * 5
                for v, q in zip(u, w, strict=True):  # the reference's order, term by term
                    terms = (v * q, q, (v * v - 1.0) * (q * q), v * v * (q * q), v * (q * q))
                    for k, term in enumerate(terms):
                        want[k] += term
                        size[k] += abs(term)
                ll = _loglik(z, n, p, b)
                assert _ll_value(m, e) == pytest.approx(ll, rel=1e-13, abs=1e-13 * n)
                for k in range(5):
                    assert abs(sums[k] - want[k]) <= 1e-13 * size[k], (n, p, b, k)
            m0, e0, s_w, s_h = _null_loglik_and_slopes(z, n, b)
            u2 = [float(x) * float(x) / (b * b) for x in z]
            w = [1.0 / (1.0 + v) for v in u2]
            assert _ll_value(m0, e0) == pytest.approx(_loglik(z, n, 0.0, b), rel=1e-13,
                                                       abs=1e-13 * n)
            acc = 0.0
            for v, q in zip(u2, w, strict=True):
                acc += v * q * q
            assert s_w == pytest.approx(sum(w), rel=1e-13)
            assert s_h == pytest.approx(acc, rel=1e-13, abs=1e-300)


def test_sorted_window_kept_by_replacement_gives_the_sorted_update_bit_for_bit():
    """:func:`sorted_replace` keeps the ring buffer's sorted copy (ties, signed zeros, huge
    and tiny values), and :func:`glrt_update_presorted` on it equals
    :func:`glrt_update_into` (which sorts) in every output, bit for bit."""
    from airspeed_fdi._glrt_kernel import (
        glrt_update_into,
        glrt_update_presorted,
        sorted_replace,
    )

    rng = np.random.default_rng(11)
    for window, refit in ((3, False), (25, False), (25, True), (60, True)):
        stream = 0.4 * rng.standard_cauchy(3000)
        stream[rng.random(3000) < 0.1] = 0.25  # ties, runs of equal values
        stream[rng.random(3000) < 0.02] = -0.0
        stream[rng.random(3000) < 0.02] = 0.0
        stream[::97] = 1e12
        stream[::89] = 1e-300
        buf = np.zeros(window)
        srt = np.zeros(window)
        z, a = np.empty(window), np.empty(window)
        warm = [(0.0, 0.0), (0.0, 0.0)]
        head = n = 0
        for r in stream:
            old = buf[head]
            buf[head] = r
            head = (head + 1) % window
            full = n == window
            n = n if full else n + 1
            assert sorted_replace(srt, n, old, r, full)
            np.testing.assert_array_equal(srt[:n], np.sort(buf[:n]))
            if n < 3:
                continue
            got = glrt_update_presorted(buf, srt, n, *warm[0], refit, z, a)
            want = glrt_update_into(buf, n, *warm[1], refit, z, a)
            assert got == want
            if got[0] >= 0:
                warm = [got[1:3], want[1:3]]
    assert not sorted_replace(np.array([1.0, 2.0, 3.0]), 3, 5.0, 0.0, True)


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
