"""Tests of the return-to-normal quantities (47)-(48)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from airspeed_fdi.reset import SlopeEstimator, ls_slope, r4


def test_slope_of_exact_line() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.35, 0.5])
    assert ls_slope(t, 3.0 - 2.5 * t) == pytest.approx(-2.5, rel=1e-13)
    # (47) closed form on three points: t = 0, 1, 2, r = 0, 1, 5 -> slope 2.5
    assert ls_slope([0.0, 1.0, 2.0], [0.0, 1.0, 5.0]) == pytest.approx(2.5, rel=1e-14)


def test_slope_large_time_offset() -> None:
    # flight time 1e6 s: the raw-sum form of (47) would lose all digits
    t = 1e6 + 0.1 * np.arange(10)
    assert ls_slope(t, 0.7 * (t - 1e6) + 4.0) == pytest.approx(0.7, rel=1e-9)


def test_slope_matches_polyfit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = int(rng.integers(2, 30))
        t = np.sort(rng.uniform(0, 10, n))
        r = rng.normal(size=n)
        assert ls_slope(t, r) == pytest.approx(np.polyfit(t, r, 1)[0], rel=1e-9, abs=1e-12)


def test_streaming_equals_batch() -> None:
    rng = np.random.default_rng(4)
    t = 2000.0 + np.cumsum(rng.uniform(0.08, 0.12, 500))
    r = np.cumsum(rng.normal(size=500)) + 50.0
    est = SlopeEstimator(10)
    for i in range(500):
        s = est.update(t[i], r[i])
        if i == 0:
            assert s == 0.0
        else:
            lo = max(0, i - 9)
            assert s == pytest.approx(ls_slope(t[lo:i + 1], r[lo:i + 1]), rel=1e-9, abs=1e-12)
    assert est.n == 10


def test_streaming_state_copies_and_reset() -> None:
    est = SlopeEstimator(5)
    for k in range(7):
        est.update(0.1 * k, k * k)
    clone = pickle.loads(pickle.dumps(est))
    deep = copy.deepcopy(est)
    assert clone.update(0.7, 49.0) == deep.update(0.7, 49.0) == est.update(0.7, 49.0)
    est.reset()
    assert est.n == 0 and est.update(5.0, 1.0) == 0.0


def test_streaming_equal_times_give_zero() -> None:
    est = SlopeEstimator(4)
    assert est.update(1.0, 1.0) == 0.0
    assert est.update(1.0, 3.0) == 0.0
    assert est.update(2.0, 3.0) == pytest.approx(ls_slope([1, 1, 2], [1, 3, 3]), rel=1e-12)


def test_r4_closed_form() -> None:
    assert r4(1.0, 0.5, 2.0, 1.0) == pytest.approx(0.5, rel=1e-15)
    assert r4(-2.0, 0.0, 2.0, 1.0) == 1.0
    assert r4(0.0, -3.0, 2.0, 1.5) == pytest.approx(4.0, rel=1e-15)


def test_fast_zero_crossing_gives_large_r4() -> None:
    # Fig. 17: a faulty residual sweeping through zero at 4 m/s^2 versus noise about zero
    dt = 0.1
    t = dt * np.arange(10)
    crossing = 4.0 * (t - t[-1])  # reaches 0 at the last sample
    rng = np.random.default_rng(5)
    normal = rng.normal(scale=0.2, size=10)
    r_axis, rdot_axis = 2.0, 1.0
    r4_cross = r4(crossing[-1], ls_slope(t, crossing), r_axis, rdot_axis)
    r4_normal = r4(normal[-1], ls_slope(t, normal), r_axis, rdot_axis)
    assert abs(crossing[-1]) < r_axis  # the residual alone looks normal ...
    assert r4_cross == pytest.approx(16.0, rel=1e-9)  # ... the slope does not
    assert r4_normal < 1.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: ls_slope([1.0], [1.0]), "t: need at least 2"),
        (lambda: ls_slope([1.0, 2.0], [1.0]), "t, r: lengths differ"),
        (lambda: ls_slope([1.0, 1.0], [1.0, 2.0]), "t: all times equal"),
        (lambda: ls_slope([1.0, np.inf], [1.0, 2.0]), "t, r: values must be finite"),
        (lambda: SlopeEstimator(1), "window: must be an integer >= 2"),
        (lambda: SlopeEstimator(2.5), "window: must be an integer >= 2"),
        (lambda: SlopeEstimator(3).update(0.0, float("nan")), "t, r: must be finite"),
        (lambda: r4(1.0, 1.0, 0.0, 1.0), "r_axis: must be finite and > 0"),
        (lambda: r4(1.0, 1.0, 1.0, -1.0), "rdot_axis: must be finite and > 0"),
    ],
)
def test_invalid_input(call, match: str) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=match):
        call()


def test_time_backwards_rejected() -> None:
    est = SlopeEstimator(3)
    est.update(1.0, 0.0)
    with pytest.raises(ValueError, match="t: time went backwards"):
        est.update(0.5, 0.0)
    assert est.n == 1
