"""Part 3 of the fit/calibrate check on the simulator: the Kestrel trainer
(models/kestrel.toml: 25 kg, 1.2 m^2, 20x18 in propeller, 35 m/s; the Banshee is 73 kg,
2.0 m^2, 26x32 in, 50 m/s) flown fault free, fitted and calibrated with the library, and
compared on held-out flights (other seeds) with the configuration built from its true
parameters (same noise fit, same calibration).  Short flights here; the longer version is
benchmarks/identify_kestrel.py."""

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.identify.simcheck import (
    compare,
    equilibrium_airspeed,
    fly,
    force_slopes,
    thresholds,
)
from airspeed_fdi.plant.scenario import MODELS_DIR

SCENARIO = MODELS_DIR / "scenarios" / "fault_free_kestrel.toml"
#: the paper design tuned on the Banshee (the shipped file before v2): fit and calibrate set
#: its noise model and gamma_i
BASE = MODELS_DIR / "presets" / "paper_banshee.toml"
#: the shipped design, diagnoser v2: fit and calibrate set its noise model, its detector
#: thresholds and hold level
V2_BASE = MODELS_DIR / "diagnoser_banshee.toml"
TRAIN, TEST, DURATION_S = (11, 12, 13), (21, 22), 400.0
STEPS = (-6.0, -4.0, 4.0, 6.0)  #: pitot steps added to the held-out flights [m/s]
#: stated limits of "within what the true parameters give"
P_D_LOSS = 0.25  #: detection probability of each step size at most this much lower
DELAY_LOSS_S = 2.0  #: median delay at most this much longer
V_EQ_ERR = 1.0  #: equilibrium airspeed of the fitted force balance within this [m/s]
SLOPE_REL_ERR = 0.2  #: its slopes dF/du, dF/dn at cruise within this share (measured 15 %)


@pytest.fixture(scope="module")
def flown():
    return fly(SCENARIO, TRAIN, DURATION_S), fly(SCENARIO, TEST, DURATION_S)


def _compare(base, flown):
    return compare(SCENARIO, train_seeds=TRAIN, test_seeds=TEST, duration_s=DURATION_S,
                   rate_per_hour=0.1, steps_m_s=STEPS, onsets_s=(250.0,),
                   settle_time=60.0, base=DiagnoserConfig.from_toml(base), flights=flown)


@pytest.fixture(scope="module")
def result(flown):
    return _compare(BASE, flown)


@pytest.fixture(scope="module")
def result_v2(flown):
    return _compare(V2_BASE, flown)


def test_fitted_parameters_are_within_their_stated_uncertainty(result):
    truth, fit = result["truth"], result["fitted"]
    cfg, b = fit["config"], fit["fit"].balance
    for k in ("k_t0", "k_t1", "theta_uu0"):
        assert abs(getattr(cfg, k) - truth[k]) <= 3.0 * b.std[k], k
    # what cruise data do determine: the speed at which thrust balances drag
    rho = 1.2017  # ISA at the 200 m cruise altitude
    n_cruise = 87.9  # rev/s, the trimmed shaft speed
    v_true = equilibrium_airspeed(result["true"]["config"], n_cruise, 0.0273, rho)
    v_fit = equilibrium_airspeed(cfg, n_cruise, 0.0273, rho)
    assert v_true == pytest.approx(35.0, abs=0.1)
    assert abs(v_fit - v_true) < V_EQ_ERR
    for f, t in zip(force_slopes(cfg, n_cruise, 35.0, rho),
                    force_slopes(result["true"]["config"], n_cruise, 35.0, rho), strict=True):
        assert f == pytest.approx(t, rel=SLOPE_REL_ERR)
    assert b.r2 > 0.6


def test_detection_on_held_out_flights_is_as_with_the_true_parameters(result):
    fit, true = result["fitted"]["detection"], result["true"]["detection"]
    assert fit["false_alarms"] <= true["false_alarms"]
    assert fit["false_alarms"] == 0 and fit["hours"] > 0.18
    for a in STEPS:
        f, t = fit["steps"][a], true["steps"][a]
        assert f["p_d"] >= t["p_d"] - P_D_LOSS, a
        if f["median_delay_s"] is not None and t["median_delay_s"] is not None:
            assert f["median_delay_s"] <= t["median_delay_s"] + DELAY_LOSS_S, a
    # the 6 m/s steps are found at all (the comparison is not between two blind detectors)
    assert fit["steps"][6.0]["p_d"] >= 0.5 and fit["steps"][-6.0]["p_d"] >= 0.5


def test_calibration_reports_its_basis(result):
    cal = result["fitted"]["calibration"]
    assert cal.hours_needed == pytest.approx(-np.log(0.05) / 0.1)
    assert all(t.gamma_lo <= t.gamma <= t.gamma_hi for t in cal.thresholds)


def test_v2_base_fits_the_noise_and_calibrates_every_detector(result_v2):
    """The shipped v2 design fitted to the Kestrel: its own noise model and thresholds (not
    the Banshee file's), and on the held-out flights no false alarm and every step of
    4-6 m/s found as with the true parameters."""
    base = DiagnoserConfig.from_toml(V2_BASE)
    fit, true = result_v2["fitted"], result_v2["true"]
    cfg = fit["config"]
    assert cfg.detection == "v2"
    assert set(fit["fit"].v2_noise) == {"r1_sigma", "r2_sigma", "r3_sigma", "v2_gust_p_ref",
                                        "clog_ratio"}
    cal = fit["calibration"]
    assert cal.design == "tail" and len(cal.thresholds) == 11
    th, th_base = thresholds(cfg), thresholds(base)
    assert set(th) == set(th_base) and all(th[k] != th_base[k] for k in th)
    assert 0.5 <= th["hold_fraction"] <= 1.0
    for t in cal.thresholds:  # above every whole fault-free block; any crossing is warned
        assert t.gamma > t.max_stat and t.blocks_above == 0
        assert not t.crossings or any(t.field in w for w in cal.warnings)
    d, dt = fit["detection"], true["detection"]
    assert d["false_alarms"] == 0 and d["hours"] > 0.18
    for a in STEPS:
        assert d["steps"][a]["p_d"] >= dt["steps"][a]["p_d"] - P_D_LOSS, a
        assert d["steps"][a]["p_d"] >= 0.5, a
