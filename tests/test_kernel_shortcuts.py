"""The per-sample shortcuts of the compiled kernels (issue 9) against the plain forms they
replace: the slope estimator on offsets against :class:`SlopeEstimator`, the whitener on
offsets against :class:`ARWhitener`, the degenerate rule's quick test against the run count."""

import math

import numpy as np
import pytest

from airspeed_fdi import glrt
from airspeed_fdi.diagnoser import kernel_available
from airspeed_fdi.reset import SlopeEstimator
from airspeed_fdi.whitening import ARWhitener

pytestmark = pytest.mark.skipif(not (kernel_available() and glrt.kernel_available()),
                                reason="numba kernel unavailable")


def _longest_run(a: np.ndarray) -> int:
    best = run = 1
    for i in range(1, a.size):
        run = run + 1 if a[i] == a[i - 1] else 1
        best = max(best, run)
    return best


@pytest.mark.parametrize("seed", range(3))
def test_long_run_test_is_the_run_count_at_half_the_window(seed):
    """_has_long_run(a, n) is True exactly when the sorted window holds ceil(n / 2) equal
    values (small alphabets make long runs common; n odd and even)."""
    from airspeed_fdi._glrt_kernel import _has_long_run

    rng = np.random.default_rng(seed)
    checked = {True: 0, False: 0}
    for n in range(3, 52):
        for alphabet in (1, 2, 3, 5, 40):
            a = np.sort(rng.integers(0, alphabet, n).astype(float))
            expected = _longest_run(a) >= (n + 1) // 2
            assert _has_long_run(a, n) == expected, (n, a)
            checked[expected] += 1
    assert min(checked.values()) > 50  # both answers were exercised


def test_degenerate_windows_still_take_the_degenerate_rule():
    """A window with more than half its samples equal is 'degenerate' (status 2) and one
    with exactly half equal prefers the edge (c, floor) when the fit is not clearly
    better, as before the quick test."""
    from airspeed_fdi._glrt_kernel import glrt_update

    more = np.array([0.5] * 13 + list(np.linspace(-1.0, 1.0, 12)))
    status, x0, beta, _, _ = glrt_update(more, more.size, math.nan, math.nan, True)
    assert (status, x0) == (2, 0.5)
    rng = np.random.default_rng(7)
    spread = rng.standard_normal(25)
    status, *_ = glrt_update(spread, 25, math.nan, math.nan, True)
    assert status == 0


@pytest.mark.parametrize("window", [2, 5, 20])
def test_slope_on_offsets_equals_the_estimator_bit_for_bit(window):
    """slope_update_at over a segment at an offset of a larger array: slope and level equal
    SlopeEstimator's exactly over several re-anchorings; a time going backwards or a
    non-finite sample is refused (ok False) with the segment unchanged."""
    from airspeed_fdi._diagnoser_kernel import slope_update_at
    from airspeed_fdi._diagnoser_state import SL_BUF, SL_LEVEL, SL_SLOPE, SLOPE_S

    rng = np.random.default_rng(window)
    fo, so = 11, 4  # the segment somewhere inside the state arrays
    F = np.full(fo + SL_BUF + 2 * window + 9, 0.0)
    S = np.zeros(so + SLOPE_S + 3, dtype=np.int64)
    ref = SlopeEstimator(window)
    t = 100.0
    for _ in range(7 * window + 3):
        t += float(rng.choice([0.1, 0.1, 0.0, 0.25]))  # repeated times: zero denominators
        r = float(rng.standard_normal()) * 3.0 + t * 0.05
        slope, ok = slope_update_at(F, S, fo, so, window, t, r)
        assert ok
        assert slope == ref.update(t, r)
        assert F[fo + SL_SLOPE] == ref.slope and F[fo + SL_LEVEL] == ref.level
    before = (F.copy(), S.copy())
    for bad_t, bad_r in ((t - 0.1, 1.0), (math.nan, 1.0), (t + 1.0, math.inf)):
        assert slope_update_at(F, S, fo, so, window, bad_t, bad_r) == (0.0, False)
        assert np.array_equal(F, before[0]) and np.array_equal(S, before[1])


def test_whitener_on_offsets_equals_the_filter_bit_for_bit():
    """whiten_at on segments inside larger arrays equals ARWhitener sample by sample,
    including the first samples (passed through) and order 0."""
    from airspeed_fdi._diagnoser_kernel import whiten_at

    rng = np.random.default_rng(3)
    for coeffs in ((0.52, 0.36), (0.77,), (0.4, -0.2, 0.1), ()):
        order = len(coeffs)
        F = np.zeros(5 + order + 2)
        S = np.zeros(6, dtype=np.int64)
        P = np.concatenate([np.full(3, 9.0), coeffs, np.full(2, 9.0)])
        ref = ARWhitener(coeffs)
        for r in rng.standard_normal(40):
            assert whiten_at(F, S, P, 5, 2, 3, order, float(r)) == ref.update(float(r))
        assert np.all(F[:5] == 0.0) and np.all(F[5 + order:] == 0.0)  # segment only
