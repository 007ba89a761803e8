"""AdaptationDrift (airspeed_fdi.detectors.adaptation_drift): closed forms, H0, signature."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from scipy import stats

from airspeed_fdi.detectors import AdaptationDrift, AdaptationDriftParams


def _run(det: AdaptationDrift, xs) -> np.ndarray:
    return np.array([det.update(x) for x in xs])


def test_hand_computed_statistic_estimate_and_onset():
    det = AdaptationDrift(AdaptationDriftParams(average=2, horizon=3, reference=2, sigma=0.5))
    out = _run(det, [1.0, 2.0, 3.0, 4.0])
    assert np.all(out == 0.0)  # the 5-sample span is not complete
    s = det.update(6.0)  # x = 1 2 3 4 6: current mean(4, 6) = 5, reference mean(1, 2) = 1.5
    assert det.estimate == pytest.approx(3.5, abs=1e-15)
    assert s == pytest.approx(0.5 * (3.5 / 0.5) ** 2, rel=1e-15)
    assert det.onset == 3
    s = det.update(6.0)  # 2 3 4 6 6: 6 - 2.5
    assert s == pytest.approx(0.5 * (3.5 / 0.5) ** 2, rel=1e-15)
    det.update(2.0)  # 3 4 6 6 2: mean(6, 2) - mean(3, 4) = 0.5
    assert det.estimate == pytest.approx(0.5, abs=1e-15)


def test_h0_white_gaussian_is_chi2_half_with_the_stated_sigma():
    s, a, r, h = 0.3, 10, 40, 20
    sigma = s * math.sqrt(1.0 / a + 1.0 / r)
    det = AdaptationDrift(AdaptationDriftParams(average=a, horizon=h, reference=r,
                                                sigma=sigma))
    x = np.random.default_rng(20261215).normal(2.0, s, 60 * 2000)
    out = _run(det, x)
    independent = out[h + r - 1::h + r]  # non-overlapping spans: independent values
    assert independent.size >= 1900
    assert np.mean(independent) == pytest.approx(0.5, abs=0.05)
    assert stats.kstest(2.0 * independent, stats.chi2(1).cdf).pvalue > 1e-3


def test_adaptation_signature_first_order_response_of_the_parameter():
    """A persistent force error moves an adapted parameter as delta (1 - exp(-t/tau));
    once the reference lies before the onset, d is the closed-form mean of that response."""
    a, h, r, tau, delta, sigma = 10, 60, 60, 30.0, -0.015, 1e-3
    det = AdaptationDrift(AdaptationDriftParams(average=a, horizon=h, reference=r,
                                                sigma=sigma))
    x0, onset, n = -0.022, 200, 400
    k = np.arange(n)
    x = x0 + np.where(k >= onset, delta * (1.0 - np.exp(-(k - onset + 1) / tau)), 0.0)
    out = _run(det, x)
    end = onset + h - 1  # the newest sample whose reference still ends before the onset
    t = np.arange(end - a + 1, end + 1) - onset + 1
    expected = delta * np.mean(1.0 - np.exp(-t / tau))
    det2 = AdaptationDrift(det.params)
    _run(det2, x[:end + 1])
    assert det2.estimate == pytest.approx(expected, rel=1e-9)
    assert det2.statistic == pytest.approx(0.5 * (expected / sigma) ** 2, rel=1e-9)
    assert np.all(out[:onset] == pytest.approx(0.0, abs=1e-20))  # constant: no drift
    assert np.argmax(out) >= end  # the statistic peaks once the reference is clean


def test_bad_sample_raises_and_leaves_the_state():
    det = AdaptationDrift(AdaptationDriftParams(average=2, horizon=2, reference=2, sigma=1.0))
    _run(det, [0.0, 1.0, 2.0, 3.0])
    before = (det.window.copy(), det.count, det.statistic)
    for bad in (float("nan"), float("inf"), "x", None):
        with pytest.raises(ValueError, match="AdaptationDrift: sample must be a finite"):
            det.update(bad)
    assert np.array_equal(det.window, before[0])
    assert (det.count, det.statistic) == before[1:]


@pytest.mark.parametrize(("kw", "match"), [
    ({"average": 0}, "AdaptationDriftParams.average"),
    ({"average": 700, "horizon": 600}, "AdaptationDriftParams.average: must be <= horizon"),
    ({"reference": 0}, "AdaptationDriftParams.reference"),
    ({"sigma": 0.0}, "AdaptationDriftParams.sigma"),
    ({"sigma": float("nan")}, "AdaptationDriftParams.sigma"),
])
def test_bad_parameters_name_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        AdaptationDriftParams(**kw)


def test_pickle_and_deepcopy_continue_identically():
    det = AdaptationDrift(AdaptationDriftParams(average=3, horizon=5, reference=4, sigma=0.1))
    x = np.random.default_rng(7).normal(0.0, 0.1, 40)
    _run(det, x[:20])
    twins = (pickle.loads(pickle.dumps(det)), copy.deepcopy(det))
    ref = _run(det, x[20:])
    for twin in twins:
        assert np.array_equal(_run(twin, x[20:]), ref)


def test_reset_forgets_the_history():
    det = AdaptationDrift(AdaptationDriftParams(average=1, horizon=1, reference=1, sigma=1.0))
    _run(det, [0.0, 5.0])
    assert det.statistic == pytest.approx(12.5)
    det.reset()
    assert det.update(5.0) == 0.0 and det.count == 1
