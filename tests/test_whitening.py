"""Prewhitening (Fig. 8): AR fit and the streaming filter."""

import numpy as np
import pytest

from airspeed_fdi.whitening import ARWhitener, fit_ar


def _ar2(n, a1, a2, seed=0):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    x = np.zeros(n)
    for k in range(2, n):
        x[k] = a1 * x[k - 1] + a2 * x[k - 2] + e[k]
    return x, e


def test_fit_recovers_ar2_coefficients():
    x, _ = _ar2(50_000, 0.5, 0.3)
    np.testing.assert_allclose(fit_ar(x, 2), [0.5, 0.3], atol=0.02)


def test_filter_inverts_the_ar_model_exactly():
    x, e = _ar2(2000, 0.5, 0.3, seed=1)
    w = ARWhitener((0.5, 0.3))
    out = np.array([w.update(v) for v in x])
    np.testing.assert_allclose(out[2:], e[2:], atol=1e-12)
    assert w.step_gain == pytest.approx(0.2)


def test_zero_coefficients_pass_through_and_offset_gain():
    w = ARWhitener((0.0, 0.0))
    assert [w.update(v) for v in (1.0, -2.0, 3.0)] == [1.0, -2.0, 3.0]
    w = ARWhitener((0.6, 0.2))
    out = [w.update(5.0) for _ in range(10)]
    assert out[-1] == pytest.approx(5.0 * (1 - 0.8))


@pytest.mark.parametrize(("args", "match"), [((np.ones(5), 2), "at least 20"),
                                             ((np.ones(100), 0), "order"),
                                             ((np.r_[np.ones(99), np.nan], 1), "finite")])
def test_fit_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        fit_ar(*args)
