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
