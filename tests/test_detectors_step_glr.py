"""Tests of the matched step / ramp GLR detectors (airspeed_fdi.detectors)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from scipy import stats

from airspeed_fdi.detectors import (
    DETECTORS,
    MatchedGLRParams,
    RampGLR,
    StepGLR,
    kalman_innovation_signature,
    ramp_signature,
    step_signature,
    whiten_signature,
)
from airspeed_fdi.detectors.matched_glr import huber_information
from airspeed_fdi.whitening import ARWhitener

AR = (0.4, 0.3)


def _feed(det, xs):  # noqa: ANN001, ANN202
    return [det.update(x) for x in xs]


def test_step_signature_closed_form() -> None:
    s = step_signature(AR, 5)
    np.testing.assert_allclose(s, [1.0, 0.6, 0.3, 0.3, 0.3], atol=1e-15)


def test_step_signature_equals_whitener_response() -> None:
    w = ARWhitener(AR)
    w.update(0.0)
    w.update(0.0)  # past filled with zeros: the whitener is in its steady form
    resp = [w.update(1.0) for _ in range(6)]
    np.testing.assert_allclose(step_signature(AR, 6), resp, atol=1e-15)


def test_ramp_signature_closed_form() -> None:
    s = ramp_signature(AR, 5)
    k = np.arange(5.0)
    expected = (k + 1) - AR[0] * k - AR[1] * np.maximum(k - 1, 0)
    np.testing.assert_allclose(s, expected, atol=1e-15)
    np.testing.assert_allclose(s[:2], [1.0, 2.0 - AR[0]], atol=1e-15)


def test_kalman_innovation_signature() -> None:
    np.testing.assert_allclose(kalman_innovation_signature(0.25, 4),
                               [1.0, 0.75, 0.5625, 0.421875], atol=1e-15)
    # the same as simulating the filter on a unit step
    x_hat, nus = 0.0, []
    for _ in range(4):
        nu = 1.0 - x_hat
        nus.append(nu)
        x_hat += 0.25 * nu
    np.testing.assert_allclose(kalman_innovation_signature(0.25, 4), nus, atol=1e-15)
    with pytest.raises(ValueError, match="gain"):
        kalman_innovation_signature(1.5, 3)


def test_statistic_equals_hand_computation() -> None:
    det = StepGLR(MatchedGLRParams(window=5, sigma=0.5, ar=AR))
    xs = [0.1, -0.2, 3.0, 2.0, 1.0]
    _feed(det, xs)
    # onset at the third sample (age 2): num = 3*1 + 2*0.6 + 1*0.3, den = 1 + .36 + .09
    num, den = 4.5, 1.45
    assert det.statistic == pytest.approx(num**2 / (2 * 0.25 * den), rel=1e-14)
    assert det.onset == 2
    assert det.estimate == pytest.approx(num / den, rel=1e-14)
    # every candidate onset by brute force
    s = step_signature(AR, 5)
    e = np.array(xs)
    brute = [np.dot(e[5 - a - 1:], s[:a + 1]) ** 2 / (2 * 0.25 * np.sum(s[:a + 1] ** 2))
             for a in range(5)]
    np.testing.assert_allclose(det.llr, brute, rtol=1e-13)


def test_known_step_recovered_through_whitening() -> None:
    rng = np.random.default_rng(3)
    n, onset, b = 300, 250, 2.0
    r = rng.normal(0.0, 0.1, n)
    r[onset:] += b  # a step in the raw residual
    w = ARWhitener(AR)
    det = StepGLR(MatchedGLRParams(window=100, sigma=0.1, ar=AR))
    for x in r:
        det.update(w.update(x))
    assert det.onset == n - 1 - onset
    assert det.estimate == pytest.approx(b, abs=0.05)
    # evidence: b^2 sum s^2 / (2 sigma^2) within noise
    s = step_signature(AR, det.onset + 1)
    assert det.statistic == pytest.approx(b * b * np.sum(s * s) / (2 * 0.01), rel=0.1)


def test_known_ramp_recovered() -> None:
    rng = np.random.default_rng(4)
    n, onset, rate = 300, 200, 0.05  # per sample
    r = rng.normal(0.0, 0.1, n)
    r[onset:] += rate * np.arange(1.0, n - onset + 1.0)
    w = ARWhitener(AR)
    det = RampGLR(MatchedGLRParams(window=150, sigma=0.1, ar=AR))
    for x in r:
        det.update(w.update(x))
    assert abs(det.onset - (n - 1 - onset)) <= 2
    assert det.estimate == pytest.approx(rate, rel=0.05)


def test_ramp_evidence_grows_as_cube() -> None:
    """Noise-free ramp: l(N) = rho^2 sum s^2 / (2 sigma^2) ~ (1 - a1 - a2)^2 N^3 / 6."""
    det = RampGLR(MatchedGLRParams(window=2000, sigma=1.0, ar=AR))
    for k in range(2000):
        det.update(float(whiten_signature(np.arange(1.0, 2001.0), AR)[k]))
    ratio = det.statistic / ((1 - sum(AR)) ** 2 * 2000**3 / 6)
    assert ratio == pytest.approx(1.0, rel=0.01)


@pytest.mark.parametrize("robust", ["gauss", "huber"])
def test_h0_fixed_onset_is_chi2_half(robust: str) -> None:
    """l(a) for the oldest onset on white Gaussian noise ~ chi2(1)/2 (KS, seeded)."""
    rng = np.random.default_rng(11)
    m = 20
    vals = []
    for _ in range(1500):
        det = StepGLR(MatchedGLRParams(window=m, sigma=1.0, ar=AR, robust=robust))
        _feed(det, rng.normal(size=m))
        vals.append(det.llr[m - 1])
    vals = np.array(vals)
    assert stats.kstest(2.0 * vals, stats.chi2(1).cdf).pvalue > 0.01
    assert np.mean(vals) == pytest.approx(0.5, abs=0.06)


def test_h0_window_maximum_bounded() -> None:
    """Maximum over M onsets on white noise: above chi2(1)/2, far below a fault's evidence."""
    rng = np.random.default_rng(12)
    det = StepGLR(MatchedGLRParams(window=100, sigma=1.0, ar=(0.0, 0.0)))
    stat = np.array(_feed(det, rng.normal(size=5000))[100:])
    assert 0.5 < np.median(stat) < 4.0
    assert stat.max() < 15.0  # 4900 samples of white noise


def test_huber_information_closed_form() -> None:
    z = np.random.default_rng(5).normal(size=400_000)
    assert huber_information(1.345) == pytest.approx(np.mean(np.clip(z, -1.345, 1.345) ** 2),
                                                     abs=3e-3)
    assert huber_information(40.0) == pytest.approx(1.0, abs=1e-12)


def test_huber_bounds_one_outlier() -> None:
    gauss = StepGLR(MatchedGLRParams(window=10, sigma=1.0, robust="gauss"))
    huber = StepGLR(MatchedGLRParams(window=10, sigma=1.0, robust="huber", huber_c=1.5))
    for det in (gauss, huber):
        _feed(det, [0.0] * 5 + [100.0])
    assert gauss.statistic == pytest.approx(100.0**2 / 2, rel=1e-12)
    assert huber.statistic == pytest.approx(1.5**2 / (2 * huber_information(1.5)), rel=1e-12)


def test_cauchy_score_redescends() -> None:
    det = StepGLR(MatchedGLRParams(window=10, sigma=1.0, robust="cauchy"))
    det.update(1.0)
    assert det.statistic == pytest.approx(1.0, rel=1e-12)  # psi = 1, I = 1/2
    det.reset()
    det.update(100.0)
    assert det.statistic < 1e-3


def test_explicit_signature() -> None:
    sig = tuple(kalman_innovation_signature(0.5, 4))
    det = StepGLR(MatchedGLRParams(window=4, sigma=1.0, signature=sig))
    _feed(det, sig)  # the noise-free response to a unit step
    assert det.onset == 3
    assert det.estimate == pytest.approx(1.0, rel=1e-12)


def test_pickle_deepcopy_reset() -> None:
    rng = np.random.default_rng(1)
    det = StepGLR(MatchedGLRParams(window=30, sigma=1.0, ar=AR, robust="huber"))
    _feed(det, rng.normal(size=50))
    for clone in (pickle.loads(pickle.dumps(det)), copy.deepcopy(det)):
        more = rng.normal(size=10)
        a, b = copy.deepcopy(det), clone
        assert _feed(a, more) == _feed(b, more)
        assert (a.estimate, a.onset) == (b.estimate, b.onset)
    det.reset()
    assert (det.statistic, det.estimate, det.onset) == (0.0, 0.0, 0)
    assert det.llr.size == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "x", None])
def test_bad_sample_leaves_state(bad: object) -> None:
    det = RampGLR(MatchedGLRParams(window=10, sigma=1.0))
    _feed(det, [0.1, 0.5, 0.9])
    before = (det.statistic, det.llr.copy())
    with pytest.raises(ValueError, match="ramp_glr: sample must be a finite number"):
        det.update(bad)  # type: ignore[arg-type]
    assert det.statistic == before[0]
    np.testing.assert_array_equal(det.llr, before[1])


@pytest.mark.parametrize(("field", "value", "match"), [
    ("window", 2, "window: must be >= 3"),
    ("sigma", 0.0, "sigma: must be > 0"),
    ("sigma", -1.0, "sigma: must be > 0"),
    ("robust", "median", "robust: 'median' is not one of"),
    ("huber_c", 0.0, "huber_c: must be > 0"),
    ("ar", (0.1, math.nan), "ar: entries must be finite"),
    ("signature", (1.0, 0.5), "signature: needs window"),
])
def test_bad_parameters(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=f"MatchedGLRParams.{match}"):
        MatchedGLRParams(**{field: value})


def test_registry_names() -> None:
    assert set(DETECTORS) == {"step_glr", "ramp_glr", "variance_drop", "gust_intensity", "jump"}
    for name, cls in DETECTORS.items():
        assert cls().name == name
