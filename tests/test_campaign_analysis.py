"""Calibrate/evaluate analysis on constructed results: closed forms and counting rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.campaign.evaluate import false_alarms, paper_comparison, smallest_detected
from airspeed_fdi.campaign.runner import combined_score
from airspeed_fdi.campaign.spec import CalibrateSpec, load_spec
from airspeed_fdi.campaign.stats import (
    binomial_ci,
    episode_maxima,
    poisson_rate_ci,
    smallest_magnitude,
)
from airspeed_fdi.campaign.tasks import FlightTask


def _hit(onset: float, alarm: float | None) -> dict:
    return {"onset_s": onset, "m.alarm_t": np.array([] if alarm is None else [alarm]),
            "m.cross": np.array([np.nan, np.nan, np.nan])}


def test_smallest_detected_requires_every_larger_size():
    groups = {
        2.0: [_hit(10, 11)] * 20,  # detected, but 3 m/s is not: does not count
        3.0: [_hit(10, 11)] * 18 + [_hit(10, None)] * 2,
        4.0: [_hit(10, 11)] * 19 + [_hit(10, None)],
        5.0: [_hit(10, 12)] * 20,
    }
    res = smallest_detected(groups, "m", "combined")
    assert res["smallest"] == 4.0
    assert [r["detected"] for r in res["by_size"]] == [20, 18, 19, 20]


def test_smallest_detected_of_both_signs_is_a_magnitude_every_sign_reaches():
    """Under- and over-reading ramps (-6, -4, 4, 6 m/s): the walk goes by magnitude, so a
    -4 m/s size is not 'smaller' than 4; both signs must qualify from the magnitude on."""
    hit, miss = [_hit(10, 11)], [_hit(10, None)]
    groups = {-6.0: hit * 20, -4.0: hit * 3 + miss * 17, 4.0: hit * 20, 6.0: hit * 20}
    assert smallest_detected(groups, "m", "combined")["smallest"] == 6.0
    groups[-4.0] = hit * 20
    assert smallest_detected(groups, "m", "combined")["smallest"] == 4.0
    groups[-6.0] = hit * 15 + miss * 5  # one sign short at the largest magnitude
    assert smallest_detected(groups, "m", "combined")["smallest"] is None
    only_negative = {-6.0: hit * 20, -4.0: hit * 2 + miss * 18}
    assert smallest_detected(only_negative, "m", "combined")["smallest"] == 6.0


def test_smallest_magnitude_with_one_sign_is_the_old_walk():
    p = {2.0: 1.0, 3.0: 0.9, 4.0: 0.95, 5.0: 1.0}
    assert smallest_magnitude(p, 0.95) == 4.0
    assert smallest_magnitude({}, 0.95) is None
    assert smallest_magnitude({5.0: 0.5}, 0.95) is None


def test_alarm_before_onset_is_not_a_detection():
    res = smallest_detected({5.0: [_hit(100, 50)]}, "m", "combined")
    assert res["smallest"] is None


def test_false_alarms_count_only_fault_free_time_after_settling():
    task = FlightTask(kind="step", seed=0, duration_s=400, settle_s=60, magnitude=5,
                      onset_s=300, backend="synthetic", turbulence="light")
    r = {"onset_s": 300.0, "ff_hours": 240 / 3600, "m.alarm_t": np.array([30.0, 100.0, 320.0])}
    fa = false_alarms([(task, r)], "m")
    assert fa["light"]["count"] == 1
    assert fa["light"]["per_hour"] == pytest.approx(3600 / 240)


def test_poisson_interval_zero_events_is_the_rule_of_three():
    rate, lo, hi = poisson_rate_ci(0, 1000.0)
    assert rate == 0.0 and lo == 0.0
    assert hi == pytest.approx(-math.log(0.025) / 1000.0, rel=1e-9)


def test_binomial_interval_contains_the_estimate():
    p, lo, hi = binomial_ci(19, 20)
    assert lo < p < hi and p == 0.95


def test_episode_maxima_count_separate_excursions():
    x = np.array([0, 0.5, 2.0, 0.5, 0, 0, 3.0, 0.01, 0.2])
    assert episode_maxima(x, level=0.05).tolist() == [2.0, 3.0, 0.2]
    assert episode_maxima(x, mask=np.arange(9) < 5, level=0.05).tolist() == [2.0]


def test_combined_score_follows_the_alarm_rule():
    n = np.array([[2.0, 0, 0, 0], [0, 0, 1.5, 0], [0, 0, 0, 0.5]])
    # paper: both R1 and R2 within the window; two_of_three: second largest of three
    # (window 3: R1's 2.0 at sample 0 has left the window at sample 3)
    assert combined_score(n, "paper", 3).tolist() == [0.0, 0.0, 1.5, 0.0]
    assert combined_score(n, "two_of_three", 3).tolist() == [0.0, 0.0, 1.5, 0.5]
    assert combined_score(n, "paper", 1).tolist() == [0.0, 0.0, 0.0, 0.0]


def test_paper_comparison_ratio():
    table = {"R1": {"step": {"smallest": 6.5}, "ramp@0.5": {"smallest": 9.0}},
             "R2": {"step": {"smallest": None}, "ramp@0.35": {"smallest": 5.0}}}
    c = paper_comparison(table)
    assert c["R1"]["step_ratio"] == 1.0 and c["R1"]["ramp_ratio"] == pytest.approx(1.2)
    assert c["R2"]["step_ratio"] is None and c["R2"]["ramp_ratio"] == 1.0


def test_calibration_thresholds_follow_44_on_weibull_samples():
    from airspeed_fdi.campaign.calibrate import SCHEME, analyse_calibration
    from airspeed_fdi.thresholds import per_hour_to_per_sample

    rng = np.random.default_rng(7)
    spec = CalibrateSpec(false_alarm_per_hour=0.003, condition="worst")
    results = []
    for i, b in enumerate((10.0, 19.0, 15.0)):
        task = FlightTask(kind="h0", seed=i, duration_s=3600, backend="synthetic")
        g = b * rng.weibull(0.6, size=(3, 20000))
        results.append({"task": task.to_json(), f"{SCHEME}.g_dec": g, "ff_hours": 1.0})
    out = analyse_calibration(results, spec)
    st = out["statistics"]["g1"]
    assert st["pooled_k"] == pytest.approx(0.6, rel=0.03)
    assert st["b_worst"] == pytest.approx(19.0, rel=0.05)
    p = per_hour_to_per_sample(0.003, 0.1)
    expected = st["b_worst"] * (-math.log(p)) ** (1 / st["pooled_k"])
    assert st["gamma"] == pytest.approx(expected, rel=1e-9)
    assert st["gamma_mean"] < st["gamma_worst"]


def test_campaign_file_unknown_key_names_file_and_key(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[evaluate]\nseeds_per_sise = 3\n")
    with pytest.raises(ValueError, match=r"c\.toml \[evaluate\]: unknown key\(s\) "
                                          r"seeds_per_sise"):
        load_spec("evaluate", path, {})
    spec = load_spec("evaluate", None, {"step_sizes": "1,2.5", "turbulence": "light"})
    assert spec.step_sizes == (1.0, 2.5) and spec.turbulence == ("light",)


def test_a_value_that_is_not_a_number_names_its_key_and_origin(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[evaluate]\nseeds_per_size = "many"\n')
    with pytest.raises(ValueError, match=r"c\.toml \[evaluate\]: seeds_per_size: .*'many'"):
        load_spec("evaluate", path, {})
    with pytest.raises(ValueError, match=r"^command line: ramp_sizes: .*'abc'"):
        load_spec("evaluate", None, {"ramp_sizes": "4,abc"})
    path.write_text("[evaluate]\nseeds_per_size = 3\n")  # the file is fine, the flag is not
    with pytest.raises(ValueError, match=r"^command line: ramp_sizes: .*'x'"):
        load_spec("evaluate", path, {"ramp_sizes": "x"})
