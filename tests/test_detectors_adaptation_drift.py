"""AdaptationDrift (airspeed_fdi.detectors.adaptation_drift): closed forms, H0, signature;
its optional wiring into diagnoser v2 (``v2_drift_*``, docs/v2-design.md section 9)."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.backend import make_flight
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.detectors import AdaptationDrift, AdaptationDriftParams
from airspeed_fdi.faults import FAULT_PITOT, FAULT_PROPULSION
from airspeed_fdi.v2_channels import V2Channels, v2_detector_names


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


# ---------------------------------------------------------------- wiring (v2_drift_*)
PRESET = Path(__file__).resolve().parents[1] / "models" / "diagnoser_banshee.toml"
#: the provisional calibration of docs/v2-design.md section 9 (examples/v2_slow_study.py)
DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}


def _preset(**changes: Any) -> DiagnoserConfig:
    return DiagnoserConfig.from_toml(PRESET).replace(**changes)


def test_default_keeps_the_v2_detectors_and_fields_are_last():
    cfg = _preset()
    assert cfg.v2_drift_horizon_s == 0.0
    assert v2_detector_names(cfg) == v2_detector_names()
    assert len(v2_detector_names(cfg)) == 11
    assert V2Channels(cfg).drift is None
    names = [f.name for f in dataclasses.fields(DiagnoserConfig)]
    assert names[-5:] == list(DRIFT)  # appended: the FMU value references do not move


def test_drift_on_adds_its_name_statistic_and_threshold_after_the_clog():
    cfg = _preset(**DRIFT)
    names = v2_detector_names(cfg)
    assert names[:-1] == v2_detector_names() and names[-1] == "r2.theta_drift"
    ch = V2Channels(cfg)
    assert ch.thresholds[-1] == 24.4 and ch.thresholds[-2] == cfg.threshold_clog_variance_drop
    assert ch.drift.params == AdaptationDriftParams(average=100, horizon=600, reference=600,
                                                    sigma=0.874e-3)
    off = V2Channels(_preset())
    rng = np.random.default_rng(3)
    for v, g in zip(50.0 + rng.normal(0, 1, 400), 45.0 + rng.normal(0, 1, 400), strict=True):
        for c in (ch, off):
            c.feed_gust(v)
            c.feed_clog(v, g)
        ch.feed_adaptation(-0.022)
    assert len(ch.statistics()) == 12 and len(off.statistics()) == 11
    assert ch.clog_statistic() == off.clog_statistic()  # the clog keeps its own threshold
    assert ch.drift_reference() is None  # no drift: nothing to put back


@pytest.mark.parametrize(("kw", "match"), [
    ({"v2_drift_average_s": 90.0}, "DiagnoserConfig.v2_drift_average_s: must be <= "
                                   "v2_drift_horizon_s"),
    ({"v2_drift_horizon_s": 0.04}, "DiagnoserConfig.v2_drift_horizon_s: must be at least "
                                   "one sample"),
    ({"v2_drift_sigma": 0.0}, "v2_drift_sigma"),
])
def test_bad_drift_settings_name_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        _preset(**{**DRIFT, **kw})


@pytest.fixture(scope="module")
def thrust_loss_flight():
    """A closed-loop 30 % thrust loss reached in 60 s from 300 s (light, a design seed)."""
    task = FlightTask(kind="thrust_loss", seed=7572, duration_s=450.0, turbulence="light",
                      magnitude=0.3, rate=0.005, onset_s=300.0, settle_s=150.0)
    return make_flight(task)


def test_drift_finds_and_isolates_a_thrust_loss(thrust_loss_flight):
    tel = thrust_loss_flight.telemetry
    on = Diagnoser(_preset(**DRIFT))
    out, stats = on.run_with_statistics(tel, 0.1)
    assert not on._kernel_blocked  # the kernel runs the drift (tests/test_v2_kernel_drift.py)
    ref = Diagnoser(_preset(), engine="reference").run(tel, 0.1)
    alarm = np.asarray(out["alarm"], bool)
    assert not np.asarray(ref["alarm"]).any()  # today's v2 misses it (issue 13)
    k = int(np.argmax(alarm))
    assert alarm[k] and 300.0 < out["time"][k] < 420.0  # within 60 s of its completion
    hold = int(np.argmax(np.asarray(out["adaptation_hold"], bool)))
    for name in ("r1", "r2", "r3", "g1", "g3", "theta_uu", "wind_speed"):  # g2 has the drift
        assert np.array_equal(np.asarray(out[name])[:hold], np.asarray(ref[name])[:hold])
    assert stats["r2.theta_drift"][k] >= 24.4 * (1 - 1e-12)  # floated: it raised the alarm
    assert out["fault_code"][k + 100] == FAULT_PROPULSION  # after isolation_time (10 s)


def test_at_a_drift_alarm_the_observer_goes_back_and_a_ramp_is_isolated_as_pitot():
    """A closed-loop 4 m/s pitot ramp (0.35 m/s^2 from 300 s, light): the wind EKF and the
    observer absorb it; at the drift's alarm Theta_uu is put back to the drift's reference
    mean (the samples 120-60 s before) and u_hat to the rolled-back EKF's airspeed, so the
    mean residual vector lies on the pitot ray."""
    task = FlightTask(kind="ramp", seed=7524, duration_s=372.0, turbulence="light",
                      magnitude=4.0, rate=0.35, onset_s=300.0, settle_s=150.0)
    tel = make_flight(task).telemetry
    out = Diagnoser(_preset(**DRIFT)).run(tel, 0.1)
    assert not np.asarray(Diagnoser(_preset()).run(tel, 0.1)["alarm"]).any()
    alarm = np.asarray(out["alarm"], bool)
    k = int(np.argmax(alarm))
    assert alarm[k] and 300.0 < out["time"][k] < 371.4  # within 60 s of reaching 4 m/s
    theta = np.asarray(out["theta_uu"])
    assert theta[k] == pytest.approx(theta[k - 1199:k - 599].mean(), rel=1e-12)
    assert theta[k] < theta[k - 1] - 5e-3  # the absorbed part (~+1e-2) is taken back
    assert out["fault_code"][k + 100] == FAULT_PITOT  # after isolation_time (10 s)
