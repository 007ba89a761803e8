"""Section-4 evaluation: ROC from summaries, intervals, the per-level figures, the tail fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.campaign.levels import analyse_levels, detection, goal_table, group_label
from airspeed_fdi.campaign.roc import dominates, pd_at_fa, roc_curve, roc_point
from airspeed_fdi.campaign.runner import final_codes, statistic_block_maxima, window_end
from airspeed_fdi.campaign.spec import DEFAULT_WINDOWS, EvaluateSpec, load_spec
from airspeed_fdi.campaign.stats import dilate, episode_peaks, poisson_upper, wilson_ci
from airspeed_fdi.campaign.tailfit import block_probability, fit_tail, gumbel_quantile
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.faults import FAULT_GPS_WIND, FAULT_PITOT, FAULT_PROPULSION

# ------------------------------------------------------------------ ROC on known summaries


def test_roc_curve_counts_episodes_and_window_maxima():
    ep = np.array([1.0, 2.0, 3.0, 4.0])  # four fault-free episodes in 2 h
    h1w = np.array([0.5, 2.5, 3.5, np.nan])  # NaN: no sample in the window
    c = roc_curve(ep, 2.0, h1w)
    table = dict(zip(c["threshold"], zip(c["false_alarm_per_hour"], c["p_detect"],
                                         strict=True), strict=True))
    # at c: FA = #(ep >= c) / 2 h, P_D = #(h1w >= c) / 4 flights
    assert table[1.0] == (2.0, 0.5)
    assert table[2.5] == (1.0, 0.5)
    assert table[3.5] == (0.5, 0.25)
    assert table[4.0] == (0.5, 0.0)
    assert 0.5 in table  # the 0.5 window maximum is a corner too (above EPISODE_LEVEL)
    assert roc_point(ep, 2.0, h1w, 2.5) == (1.0, 0.5)
    assert roc_point(ep, 2.0, h1w) == (2.0, 0.5)  # the shipped point, scale 1


def test_pd_at_fa_is_the_upper_envelope():
    c = roc_curve(np.array([1.0, 2.0, 3.0, 4.0]), 2.0, np.array([0.5, 2.5, 3.5, np.nan]))
    # FA <= 0.5/h needs c > 3: best P_D 0.25 (c = 3.5); <= 1/h: c > 2, P_D 0.5 (c = 2.5);
    # nothing reaches 0.1/h except above every episode: P_D 0
    assert pd_at_fa(c, (0.1, 0.5, 1.0, 2.0)) == [0.0, 0.25, 0.5, 0.75]  # 2/h: c = 0.5
    better = roc_curve(np.array([5.0]), 2.0, np.array([6.0, 6.0, 6.0, 6.0]))
    assert dominates(better, c, (0.1, 0.5, 1.0))
    assert not dominates(c, better, (0.1, 0.5, 1.0))


def test_roc_keeps_the_zero_false_alarm_end_with_many_blocks():
    """20 000 fault-free blocks (thinned to quantiles) below 0.8 and fault flights between
    1.0 and 1.4: the curve must reach the thresholds above every fault-free block, where
    no false alarm is left and every fault is still found (thinning by quantiles of all
    values together had jumped from the largest fault-free block to the largest fault
    value and reported P_D 0.05 at <= 0.01 false alarms per hour)."""
    rng = np.random.default_rng(7)
    ep = rng.uniform(0.3, 0.8, 20_000)
    h1w = np.linspace(1.0, 1.4, 20)
    c = roc_curve(ep, 350.0, h1w)
    assert len(c["threshold"]) <= 400 + 200 + 20
    assert max(c["threshold"]) == pytest.approx(1.4)
    assert pd_at_fa(c, (0.01,)) == [1.0]
    assert roc_point(ep, 350.0, h1w, 1.0) == (0.0, 1.0)


def test_roc_counts_no_detection_when_the_score_was_up_before_onset():
    ep, h1w = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, 2.5, 3.5, np.nan])
    pre = np.array([0.0, 3.0, 0.0, 0.0])  # flight 2: above 2.5 just before the onset
    c = roc_curve(ep, 2.0, h1w, pre)
    table = dict(zip(c["threshold"], c["p_detect"], strict=True))
    assert table[2.5] == 0.25  # flight 2 not counted: its alarm is already up
    assert table[1.0] == 0.25
    assert table[3.5] == 0.25
    assert roc_point(ep, 2.0, h1w, 2.5, pre) == (1.0, 0.25)
    assert roc_point(ep, 2.0, h1w, 3.1, pre) == (0.5, 0.25)


def test_block_maxima_count_runs_of_blocks_reaching_the_threshold():
    from airspeed_fdi.campaign.roc import crossing_floors

    b = np.array([0.5, 2.0, 2.0, 0.5, 3.0])  # one flight's 60-s block maxima, 1 h
    f = crossing_floors(b)
    assert f.tolist() == [-np.inf, 0.5, 2.0, 2.0, 0.5]
    c = roc_curve(b, 1.0, np.array([]), floors=f)
    fa = dict(zip(c["threshold"], c["false_alarm_per_hour"], strict=True))
    assert fa[2.0] == 2.0  # the run of blocks 1-2 and block 4
    assert fa[3.0] == 1.0
    assert fa[0.5] == 1.0  # every block reaches 0.5: one run
    assert roc_point(b, 1.0, np.array([]), 1.5, floors=f)[0] == 2.0


def test_score_blocks_cover_every_fault_free_sample():
    from airspeed_fdi.campaign.runner import score_blocks

    x = np.arange(25.0)
    ff = np.ones(25, bool)
    ff[:3] = False
    patch = np.zeros(25, bool)
    patch[24] = True
    m, p = score_blocks(x, ff, patch, block=10)
    assert m.tolist() == [12.0, 22.0, 24.0]  # the short last block kept
    assert p.tolist() == [False, False, True]


def test_roc_without_fault_free_hours_is_empty():
    assert roc_curve(np.array([1.0]), 0.0, np.array([2.0]))["threshold"] == []


# ------------------------------------------------------------------ intervals


def test_wilson_interval_matches_the_closed_form():
    p, lo, hi = wilson_ci(5, 10)
    assert p == 0.5
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_ci(0, 20)[1] == 0.0
    assert wilson_ci(20, 20)[2] == 1.0


def test_poisson_upper_bound():
    assert poisson_upper(0, 300.0) == pytest.approx(2.9957 / 300.0, rel=1e-4)  # rule of 3
    assert poisson_upper(3, 1.0) == pytest.approx(7.7537, rel=1e-4)
    assert math.isnan(poisson_upper(1, 0.0))


# ------------------------------------------------------------------ per-flight summaries


def test_episode_peaks_flag_the_peak_sample():
    x = np.array([0, 1, 3, 1, 0, 0, 2, 5, 0], float)
    flag = np.array([0, 0, 0, 0, 0, 0, 0, 1, 0], bool)
    peaks, flags = episode_peaks(x, None, flag)
    assert peaks.tolist() == [3.0, 5.0]
    assert flags.tolist() == [False, True]


def test_dilate_widens_by_n_samples():
    f = np.zeros(10, bool)
    f[5] = True
    assert np.flatnonzero(dilate(f, 2)).tolist() == [3, 4, 5, 6, 7]


def test_final_code_is_taken_after_the_isolation_delay_or_at_the_alarm_end():
    alarm = np.array([0, 1, 1, 1, 1, 0, 1, 1, 0], bool)
    code = np.array([0, 9, 9, 1, 1, 0, 3, 3, 0])
    edges = np.flatnonzero(alarm & ~np.r_[False, alarm[:-1]])
    assert final_codes(code, alarm, edges, 2).tolist() == [1, 3]  # second ends at index 7


def test_block_maxima_skip_nan_and_flag_patches():
    ff = np.ones(25, bool)
    s = {"a": np.r_[np.nan, np.arange(24.0)]}
    patch = np.zeros(25, bool)
    patch[20] = True
    m, p = statistic_block_maxima(s, ff, patch, block=10)
    assert m.tolist() == [[9.0, 19.0]]  # the NaN sample dropped, 4 left over
    assert p.tolist() == [False, True]


def test_detection_window_per_kind():
    class F:
        onset_s = 100.0

    step = FlightTask(kind="step", seed=1, duration_s=200.0, magnitude=5.0, window_s=10.0)
    ramp = FlightTask(kind="ramp", seed=1, duration_s=200.0, magnitude=7.0, rate=0.35,
                      window_s=60.0)
    clog = FlightTask(kind="clog", seed=1, duration_s=200.0)
    assert window_end(step, F()) == 110.0
    assert window_end(ramp, F()) == pytest.approx(100.0 + 20.0 + 60.0)
    assert window_end(clog, F()) == math.inf


# ------------------------------------------------------------------ per-level analysis


def _flight(kind: str, level: str, alarm_t: list[float], code: list[int], *,
            magnitude: float | None = None, rate: float | None = None, onset: float = 100.0,
            restore: list[float] = (), in_patch: bool = False, loc: float = math.nan,
            ff_hours: float = 0.01, ff_in: float = 0.0, ep: list[float] = (),
            ep_in: list[bool] = (), h1w: float = math.nan, alarm_in: list[bool] = ()):
    window = DEFAULT_WINDOWS.get(kind)
    task = FlightTask(kind=kind, seed=len(alarm_t), duration_s=1000.0, turbulence=level,
                      magnitude=magnitude, rate=rate, window_s=window)
    r = {"onset_s": onset if kind != "h0" else math.nan, "fault_end_s": math.nan,
         "loss_of_control_s": loc, "ff_hours": ff_hours, "ff_hours_in": ff_in,
         "window_in_patch": in_patch, "patch_truth": True,
         "window_end_s": (task.complete_s(onset) + window if window else math.inf)
         if kind != "h0" else math.nan}
    for m in ("ours", "px4"):
        r[f"{m}.alarm_t"] = np.array(alarm_t, float)
        r[f"{m}.alarm_code"] = np.array(code, int)
        r[f"{m}.alarm_code_final"] = np.array(code, int)
        r[f"{m}.alarm_in"] = np.array(alarm_in or [False] * len(alarm_t), bool)
        r[f"{m}.restore_t"] = np.array(restore, float)
        r[f"{m}.ep_comb"] = np.array(ep, float)
        r[f"{m}.ep_comb_in"] = np.array(ep_in or [False] * len(ep), bool)
        r[f"{m}.h1w_comb"] = h1w
    return task, r


def _campaign():
    P, G, T = FAULT_PITOT, FAULT_GPS_WIND, FAULT_PROPULSION
    return [
        # fault-free: 2 alarms in 1 h, one inside a patch (0.25 h inside)
        _flight("h0", "light", [300.0, 900.0], [P, P], ff_hours=1.0, ff_in=0.25,
                alarm_in=[True, False], ep=[2.0, 0.5], ep_in=[True, False]),
        # steps: detected at +2 s (pitot), +15 s (outside the 10-s window), in a patch: missed
        _flight("step", "light", [102.0], [P], magnitude=5.0, h1w=3.0),
        _flight("step", "light", [115.0], [P], magnitude=5.0, h1w=0.5),
        _flight("step", "light", [], [], magnitude=5.0, in_patch=True, h1w=0.2),
        # a false return to normal while the step persists
        _flight("step", "light", [101.0], [G], magnitude=10.0, restore=[150.0], h1w=9.0),
        _flight("gps_bias", "light", [110.0], [G], magnitude=5.0, h1w=4.0),
        _flight("thrust_loss", "light", [150.0], [T], magnitude=0.3, rate=0.005, h1w=2.0),
        # clog: detected 150 s before loss of control, and 60 s before it
        _flight("clog", "light", [200.0], [P], loc=350.0, h1w=5.0),
        _flight("clog", "light", [200.0], [P], loc=260.0, h1w=5.0),
        # control lost at 60 s, before the clog's onset at 100 s: the fault never began
        _flight("clog", "light", [], [], loc=60.0, h1w=0.1),
    ]


def test_levels_operating_point_figures():
    items = _campaign()
    res = analyse_levels(items, ["ours", "px4"], ["px4"])["light"]
    fa = res["false_alarms"]["ours"]
    assert (fa["all"]["count"], fa["inside"]["count"], fa["outside"]["count"]) == (2, 1, 1)
    assert fa["inside"]["hours"] == pytest.approx(0.25)
    # 9 fault flights' 0.01 h before their onsets (the one lost before its onset too)
    assert fa["outside"]["per_hour"] == pytest.approx(1 / (1.0 + 9 * 0.01 - 0.25))
    step5 = res["groups"]["step 5"]["methods"]["ours"]
    assert (step5["detected"]["k"], step5["detected"]["n"]) == (1, 3)
    assert (step5["outside"]["k"], step5["outside"]["n"]) == (1, 2)
    assert (step5["inside"]["k"], step5["inside"]["n"]) == (0, 1)
    assert step5["delay_s"]["median"] == pytest.approx(2.0)
    assert res["groups"]["step 10"]["methods"]["ours"]["false_returns"] == 1
    clog = res["groups"]["clog"]["methods"]["ours"]["clog"]
    assert clog["time_left_s"] == pytest.approx([150.0, 60.0])
    assert clog["detected_with_margin"]["k"] == 1
    # the flight lost before its onset is no clog flight: 2 of 2, not 2 of 3
    assert res["groups"]["clog"]["flights"] == 2
    assert res["groups"]["clog"]["lost_before_onset"] == 1
    assert res["groups"]["clog"]["methods"]["ours"]["detected"]["n"] == 2
    # thrust loss complete at 100 + 0.3 / 0.005 = 160 s, window 60 s: the +50 s alarm counts
    assert res["groups"]["thrust_loss 0.3"]["methods"]["ours"]["detected"]["k"] == 1


def test_levels_confusion_matrix_rows_are_true_classes():
    res = analyse_levels(_campaign(), ["ours", "px4"], ["px4"])["light"]
    m = res["confusion"]["ours"]
    assert m["pitot"] == {"pitot": 3, "gps": 1, "propulsion": 0, "undetermined": 0,
                          "missed": 2}
    assert m["gps"]["gps"] == 1 and m["propulsion"]["propulsion"] == 1
    iso = res["isolation"]["ours"]
    assert (iso["correct"], iso["detected"]) == (5, 6)


def test_levels_roc_uses_the_level_fault_free_hours():
    res = analyse_levels(_campaign(), ["ours", "px4"], ["px4"])["light"]
    curve = res["groups"]["step 5"]["methods"]["ours"]["roc"]["all"]
    hours = 1.0 + 9 * 0.01
    assert curve["hours"] == pytest.approx(hours)
    assert curve["shipped"] == pytest.approx([1 / hours, 1 / 3])  # ep 2.0 >= 1; h1w 3.0
    outside = res["groups"]["step 5"]["methods"]["ours"]["roc"]["outside"]
    assert outside["flights"] == 2  # the in-patch flight left out


def test_goal_table_names_reached_and_missing():
    levels = analyse_levels(_campaign(), ["ours", "px4"], ["px4"])
    rows = {r["goal"]: r for r in goal_table(levels, "ours", ["px4"])["light"]}
    fa = rows["false alarms <= 0.01/h (95 % upper bound, >= 300 h)"]
    assert fa["reached"] is False
    assert rows["false returns to normal while the fault persists"]["measured"] == "1"
    assert rows["GPS velocity bias isolated as GPS (5)"]["reached"] is True
    assert rows["10 m/s step, median delay"]["reached"] is True  # 1 s < 1.5 s
    assert rows["pitot ramp detected >= 95 % (0.35 m/s^2)"]["reached"] is None  # not flown


def test_detection_ignores_alarms_before_onset_and_after_loss_of_control():
    task, r = _flight("clog", "light", [50.0, 400.0], [1, 1], loc=300.0)
    assert detection(task, r, "ours") == (None, 0)
    assert group_label(FlightTask(kind="ramp", seed=0, duration_s=100.0, magnitude=4.0,
                                  rate=0.35)) == "ramp 4 @0.35"


# ------------------------------------------------------------------ spec


def test_spec_levels_windows_and_schemes(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[evaluate]\nfault_turbulence = ["light", "moderate"]\n'
                 '[evaluate.windows]\nstep = 5.0\n[evaluate.schemes]\nv2 = "x.toml"\n')
    spec = load_spec("evaluate", f, {})
    assert spec.fault_turbulence == ("light", "moderate")
    assert spec.windows == {**DEFAULT_WINDOWS, "step": 5.0}
    assert spec.schemes == {"v2": "x.toml"}
    assert load_spec("evaluate", None, {"fault_turbulence": "light"}).fault_turbulence == \
        ("light",)
    f.write_text('[evaluate.windows]\nwobble = 5.0\n')
    with pytest.raises(ValueError, match="windows.wobble"):
        load_spec("evaluate", f, {})
    with pytest.raises(ValueError, match="fault_turbulence 'stormy'"):
        load_spec("evaluate", None, {"fault_turbulence": "stormy"})


def test_evaluation_tasks_fly_every_fault_at_every_level():
    from airspeed_fdi.campaign.evaluate import evaluation_tasks

    spec = EvaluateSpec(turbulence=("light",), h0_flights_per_level=1,
                        fault_turbulence=("light", "moderate"), step_sizes=(3.0,),
                        ramp_sizes=(4.0,), ramp_slopes=(0.35,), seeds_per_size=2,
                        other_faults=("gps_bias", "thrust_loss"), gps_bias_sizes=(5.0,),
                        thrust_loss_sizes=(0.3,), flights_per_fault=1)
    tasks = evaluation_tasks(spec, {})
    assert len(tasks) == 1 + 2 * (2 + 2 + 1 + 1)
    assert len({t.seed for t in tasks}) == len(tasks)
    thrust = [t for t in tasks if t.kind == "thrust_loss"]
    assert {t.turbulence for t in thrust} == {"light", "moderate"}
    assert thrust[0].magnitude == 0.3 and thrust[0].rate == 0.005
    assert {t.window_s for t in tasks if t.kind == "step"} == {10.0}


def test_onsets_spread_over_the_pattern_by_seed():
    """onset_spread_s: each fault flight's onset (and length) shifted by spread x u(seed),
    the same on every call; fault-free flights untouched."""
    from airspeed_fdi.campaign.evaluate import evaluation_tasks, onset_fraction

    spec = EvaluateSpec(turbulence=("light",), h0_flights_per_level=2,
                        fault_turbulence=("light",), step_sizes=(3.0,), ramp_sizes=(),
                        seeds_per_size=40, other_faults=(), onset_s=300.0,
                        detect_window_s=60.0, onset_spread_s=60.0)
    tasks = evaluation_tasks(spec, {})
    steps = [t for t in tasks if t.kind == "step"]
    shifts = np.array([t.onset_s - 300.0 for t in steps])
    assert np.all((shifts >= 0.0) & (shifts <= 60.0))
    assert shifts.std() > 10.0  # spread, not one phase (uniform: std 17 s)
    for t in steps:
        assert t.onset_s == pytest.approx(300.0 + round(60.0 * onset_fraction(t.seed), 1))
        assert t.duration_s == pytest.approx(t.onset_s + 60.0)
    assert [t.onset_s for t in evaluation_tasks(spec, {}) if t.kind == "step"] == \
        [t.onset_s for t in steps]
    assert all(t.onset_s is None for t in tasks if t.kind == "h0")
    with pytest.raises(ValueError, match="onset_spread_s"):
        load_spec("evaluate", None, {"onset_spread_s": -1.0})


# ------------------------------------------------------------------ tail fit


def test_tail_fit_recovers_a_gumbel_quantile():
    rng = np.random.default_rng(7)
    mu, beta, p = 10.0, 2.0, 1e-4
    flights = [rng.gumbel(mu, beta, 500) for _ in range(20)]
    fit = fit_tail(flights, p, model="gumbel", bootstrap=40)
    truth = gumbel_quantile(mu, beta, p)
    assert fit.threshold == pytest.approx(truth, rel=0.05)
    assert fit.ci95[0] < truth < fit.ci95[1]


def test_tail_fit_recovers_a_gpd_quantile_and_auto_picks_it():
    from scipy.stats import genpareto

    rng = np.random.default_rng(11)
    xi, p = 0.3, 1e-4  # heavy tail: a Gumbel does not fit it
    flights = [genpareto.rvs(xi, scale=1.0, size=500, random_state=rng) for _ in range(20)]
    fit = fit_tail(flights, p, model="auto", quantile=0.9, bootstrap=25)
    truth = float(genpareto.isf(p, xi, scale=1.0))
    assert fit.model == "gpd"
    assert fit.threshold == pytest.approx(truth, rel=0.25)
    assert fit.ci95[0] < truth < fit.ci95[1]
    assert fit.ks["gpd"]["D"] < fit.ks["gumbel"]["D"]


def test_tail_fit_confidence_takes_the_bootstrap_quantile_as_threshold():
    """With ``confidence`` the threshold is that quantile of the whole-flight bootstrap
    thresholds (an upper confidence bound: above the point estimate, inside the interval),
    and the point estimate is kept beside it; without it, the point estimate."""
    rng = np.random.default_rng(7)
    mu, beta, p = 10.0, 2.0, 1e-4
    flights = [rng.gumbel(mu, beta, 500) for _ in range(20)]
    plain = fit_tail(flights, p, model="gumbel", bootstrap=40)
    upper = fit_tail(flights, p, model="gumbel", bootstrap=40, confidence=0.95)
    assert plain.threshold == plain.point == upper.point
    assert plain.confidence is None and upper.confidence == 0.95
    assert upper.point < upper.threshold < upper.ci95[1]
    median = fit_tail(flights, p, model="gumbel", bootstrap=40, confidence=0.5)
    assert median.threshold < upper.threshold
    assert upper.to_dict()["point"] == upper.point
    with pytest.raises(ValueError, match="g2: threshold confidence 0.95 needs a bootstrap"):
        fit_tail([flights[0]], p, model="gumbel", bootstrap=40, confidence=0.95, name="g2")


def test_threshold_confidence_is_checked_in_the_campaign_file(tmp_path):
    path = tmp_path / "c.toml"
    for value, bootstrap, message in (("1.5", 200, "threshold_confidence must be in"),
                                      ("true", 200, "threshold_confidence must be in"),
                                      ("0.95", 5, "needs bootstrap >= 20")):
        path.write_text(f"[calibrate]\nthreshold_confidence = {value}\n"
                        f"bootstrap = {bootstrap}\n")
        with pytest.raises(ValueError, match=message):
            load_spec("calibrate", path, {})
    path.write_text("[calibrate]\nthreshold_confidence = 0.95\n")
    assert load_spec("calibrate", path, {}).threshold_confidence == 0.95


def test_tail_fit_errors_name_the_statistic():
    with pytest.raises(ValueError, match="r2.step_huber: no finite"):
        fit_tail([np.array([np.nan])], 1e-3, name="r2.step_huber")
    with pytest.raises(ValueError, match="tail model 'weibull'"):
        fit_tail([np.arange(50.0)], 1e-3, model="weibull")
    assert block_probability(0.01 / 9, 60.0) == pytest.approx(0.01 / 9 / 60)


# ------------------------------------------------------------------ end to end (plant)
TINY = """
[calibrate]
turbulence = ["light", "moderate"]
wind_speeds = [6.0]
flights_per_condition = 2
duration_s = 400.0
design = "tail"
bootstrap = 20

[evaluate]
turbulence = ["light", "moderate"]
fault_turbulence = ["light", "moderate"]
h0_flights_per_level = 1
h0_duration_s = 400.0
onset_s = 200.0
detect_window_s = 30.0
step_sizes = [10.0]
ramp_sizes = []
ramp_slopes = []
seeds_per_size = 1
other_faults = ["gps_bias"]
gps_bias_sizes = [5.0]
flights_per_fault = 1
other_fault_duration_s = 300.0

[evaluate.schemes]
banshee = "models/diagnoser_banshee.toml"
paper = "models/presets/paper.toml"
"""


@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("v2eval")
    (d / "tiny.toml").write_text(TINY)
    return d / "tiny.toml"


def test_evaluate_campaign_reports_levels_and_roc_figures(tiny_campaign, tmp_path):
    import json

    from airspeed_fdi.cli import main

    rc = main(["evaluate", "--out", str(tmp_path), "--campaign", str(tiny_campaign),
               "--workers", "0", "--no-progress"])
    assert rc == 0
    ev = json.loads((tmp_path / "results.json").read_text())
    assert set(ev["levels"]) == {"light", "moderate"}
    for level in ("light", "moderate"):
        res = ev["levels"][level]
        assert res["patch_truth"]
        assert set(res["groups"]) == {"step 10", "gps_bias 5"}
        assert set(res["groups"]["step 10"]["methods"]) == {"banshee", "paper", "px4",
                                                             "ardupilot"}
        assert (tmp_path / f"roc_{level}.png").stat().st_size > 5000
    assert ev["goal_scheme"] == "banshee"
    text = (tmp_path / "report.md").read_text()
    assert "## Goal table of issue 13: banshee (the shipped scheme)" in text
    assert "![ROC moderate](roc_moderate.png)" in text


def test_calibrate_tail_writes_a_config_the_diagnoser_reads(tiny_campaign, tmp_path):
    import json

    from airspeed_fdi.cli import main
    from airspeed_fdi.config import DiagnoserConfig

    rc = main(["calibrate", "--out", str(tmp_path), "--campaign", str(tiny_campaign),
               "--config", "models/diagnoser_banshee.toml", "--workers", "0",
               "--no-progress"])
    assert rc == 0
    cal = json.loads((tmp_path / "calibration.json").read_text())
    cfg = DiagnoserConfig.from_toml(tmp_path / "thresholds.toml")
    names = cal["names"]
    assert cal["detectors_n"] == len(names)
    assert set(cal["hours_by_turbulence"]) == {"light", "moderate"}
    assert cal["seeds"][1] < 1_000_000  # calibration seeds, never evaluation ones
    if getattr(cfg, "detection", "paper") == "v2":
        for name in names:
            key = "threshold_" + name.replace(".", "_")
            assert getattr(cfg, key) == pytest.approx(cal["statistics"][name]["threshold"])
        assert cfg.hold_fraction == pytest.approx(cal["hold"]["hold_fraction"], abs=1e-4)
        assert cfg.hold_fraction >= 0.5
    else:  # the paper's detection: gamma_i = exp of the ln g threshold
        assert math.log(cfg.gamma2) == pytest.approx(cal["statistics"]["g2"]["threshold"])
    assert (tmp_path / "tail_fit.png").stat().st_size > 5000


def test_hold_level_leaves_the_asked_fraction_of_blocks_above_it():
    """The v2 hold level: per channel the largest of its detectors' block maxima over their
    thresholds, its 99 % quantile, the largest over channels, never below 0.5."""
    from airspeed_fdi.campaign.calibrate import hold_design

    rng = np.random.default_rng(3)
    names = ["r1.a", "r1.b", "clog.c"]
    thresholds = [10.0, 2.0, 1.0]
    # r1.a near zero, r1.b at 0.7-0.9 of its threshold in every block (an onset-maximised
    # GLR), clog.c small: the hold must sit above r1.b's bulk
    flights = [{"maxima": np.vstack([rng.uniform(0.0, 1.0, 500),
                                     rng.uniform(1.4, 1.8, 500),
                                     rng.uniform(0.0, 0.3, 500)])} for _ in range(4)]
    h = hold_design(names, flights, thresholds, 0.01)
    r1 = np.concatenate([np.maximum(f["maxima"][0] / 10.0, f["maxima"][1] / 2.0)
                         for f in flights])
    assert h["channels"]["r1"]["quantile"] == pytest.approx(np.quantile(r1, 0.99))
    assert h["hold_fraction"] == h["channels"]["r1"]["quantile"]
    assert 0.85 < h["hold_fraction"] < 0.9
    assert np.mean(r1 >= h["hold_fraction"]) <= 0.01 + 1e-12
    quiet = [{"maxima": 0.1 * f["maxima"]} for f in flights]
    assert hold_design(names, quiet, thresholds, 0.01)["hold_fraction"] == 0.5


def test_missing_scheme_file_is_a_clear_error(tmp_path, capsys):
    from airspeed_fdi.cli import main

    f = tmp_path / "c.toml"
    f.write_text('[evaluate]\n[evaluate.schemes]\nv2 = "models/no_such.toml"\n')
    assert main(["evaluate", "--out", str(tmp_path / "o"), "--campaign", str(f),
                 "--workers", "0", "--no-progress"]) == 2
    assert "schemes: models/no_such.toml: no such diagnoser TOML" in capsys.readouterr().err


def test_calibration_runs_v2_with_every_channel_off():
    from airspeed_fdi.campaign.calibrate import NEVER, calibration_config
    from airspeed_fdi.config import DiagnoserConfig

    cfg = calibration_config(DiagnoserConfig.from_toml("models/diagnoser_banshee.toml"))
    assert (cfg.gamma1, cfg.gamma2, cfg.gamma3) == (NEVER, NEVER, NEVER)
    if hasattr(cfg, "gamma_clog"):
        assert cfg.gamma_clog == NEVER
