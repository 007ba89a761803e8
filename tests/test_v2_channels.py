"""Diagnoser v2 piece by piece: the derived gains and signatures, every isolation ray and its
sign, the confidence, the hold and the alarm of the four channels, each term of the return to
normal, the floating factor, the statistics API, configuration errors and a bad sample."""

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi import DiagnoserConfig, detector_statistics, v2_detector_names
from airspeed_fdi.decision import (
    CLOG,
    DIRECTIONS,
    FAULT_GPS_WIND,
    FAULT_NONE,
    FAULT_PITOT,
    FAULT_PROPULSION,
    FAULT_UNDETERMINED,
    RayDecisionLogic,
    alarm_due,
    combined_score,
    isolate_rays,
    signature_rays,
)
from airspeed_fdi.detectors import StepGLR
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.synthetic import synthetic_flight
from airspeed_fdi.v2_channels import (
    V2_DETECTORS,
    V2Channels,
    estimator_gains,
    threshold_field,
    v2_design,
)
from airspeed_fdi.whitening import ARWhitener

ROOT = Path(__file__).resolve().parents[1]
BANSHEE = ROOT / "models" / "diagnoser_banshee.toml"
DT = 0.1
V2 = DiagnoserConfig(detection="v2", gamma1=1.0, gamma2=1.0, gamma3=1.0, alarm_rule="any",
                     ekf_q_wind_speed=0.01, settle_time=60.0)
K1, K2 = estimator_gains(V2)
RAYS = signature_rays(K1, K2)


# ------------------------------------------------------------------ derived gains, signatures
def test_ekf_gain_is_the_steady_riccati_gain():
    """K1 solves the scalar Riccati recursion of a random walk (q per sample) observed with
    variance r: iterate P- = P+ + q, K = P- / (P- + r), P+ = (1 - K) P- to its fixed point."""
    q, r = V2.ekf_q_wind_speed, V2.ekf_r
    p = 25.0
    for _ in range(5000):
        k = p / (p + r)
        p = (1.0 - k) * p + q
    assert K1 == pytest.approx(k, rel=1e-12)
    assert K2 == V2.observer_gain * V2.v2_sample_time == pytest.approx(0.05)


@pytest.mark.parametrize("b", [3.0, -5.0])
def test_step_kf_detector_matches_the_innovation_of_a_filter_with_that_gain(b):
    """The step as a steady Kalman filter with gain K lets it through, nu_k = b (1 - K)^k,
    whitened by the channel's AR(2): the innovation-signature GLR recovers b and the onset
    exactly (no noise), and its statistic is the closed form (sum psi s)^2 / (2 I sum s^2)
    wherever no sample is clipped."""
    cfg = V2.replace(r2_sigma=50.0)  # no Huber clipping at this scale
    ch = V2Channels(cfg)
    det = ch.detectors[1][2]  # r2.step_kf
    white = ARWhitener((cfg.r2_ar1, cfg.r2_ar2))
    x_hat, nu = 0.0, []
    for k in range(60):
        y = b if k >= 20 else 0.0
        nu.append(y - x_hat)
        x_hat += K2 * nu[-1]
    e = [white.update(v) for v in nu]
    for v in e:
        det.update(v)
    assert det.onset == 39
    assert det.estimate == pytest.approx(b, rel=1e-12)
    s = np.asarray(det.params.signature[:40])
    z = np.asarray(e[20:]) / cfg.r2_sigma
    from airspeed_fdi.detectors.matched_glr import huber_information

    want = float(np.sum(z * s)) ** 2 / (2.0 * huber_information(1.345) * float(np.sum(s * s)))
    assert det.statistic == pytest.approx(want, rel=1e-12)


def test_design_windows_and_signatures_come_from_the_fields():
    d = v2_design(V2)
    assert (d.step_window, d.ramp_window) == (100, 300)
    assert d.clog.window == 120 and d.clog.min_samples == 10 and d.clog.block == 10
    assert d.gust.tau == pytest.approx(50.0)
    assert d.thresholds == tuple(getattr(V2, threshold_field(*n.split(".")))
                                 for n in v2_detector_names(V2))
    ch = V2Channels(V2)
    assert [type(x).__name__ for x in ch.detectors[0]] == ["StepGLR", "RampGLR", "StepGLR"]
    kf = np.asarray(ch.detectors[0][2].params.signature)
    from airspeed_fdi.detectors import kalman_innovation_signature, whiten_signature

    np.testing.assert_array_equal(kf, whiten_signature(kalman_innovation_signature(K1, 100),
                                                       (V2.r1_ar1, V2.r1_ar2)))


def test_names_are_the_contract_keys():
    assert v2_detector_names(V2) == (
        "r1.step_huber", "r1.ramp_huber", "r1.step_kf", "r2.step_huber", "r2.ramp_huber",
        "r2.step_kf", "r2.jump", "r3.step_huber", "r3.ramp_huber", "r3.gps_jump",
        "clog.variance_drop")


# ------------------------------------------------------------------ rays and confidence
@pytest.mark.parametrize(("vector", "code"), [
    ((5.0, 5.0, 0.0), FAULT_PITOT),
    ((-5.0, -5.0, 0.0), FAULT_PITOT),
    ((-5.0, 0.0, 5.0), FAULT_GPS_WIND),
    ((5.0, 0.0, -5.0), FAULT_GPS_WIND),
    ((0.0, -3.0, -3.0), FAULT_PROPULSION),
    ((0.0, 3.0, 3.0), FAULT_PROPULSION),
    ((1.0 / K1, 1.0 / K2, 1.0 / K2 - 1.0 / K1), FAULT_PITOT),  # the absorbed pitot ramp
    ((-0.5 / K1, -0.5 / K2, -0.5 / K2 + 0.5 / K1), FAULT_PITOT),
])
def test_each_ray_isolates_its_fault_with_either_sign(vector, code):
    got, confidence = isolate_rays(vector, RAYS)
    assert got == code
    assert 0.0 < confidence <= 1.0


@pytest.mark.parametrize("vector", [
    (5.0, -5.0, 0.0),  # R1, R2 opposite: not a pitot error
    (5.0, 0.0, 5.0),  # R1, R3 alike: not a GPS error
    (0.0, 3.0, -3.0),  # R2, R3 opposite: not a thrust error
])
def test_the_sign_of_each_table_ii_ray_matters(vector):
    """A flipped sign in DIRECTIONS would isolate these as that fault."""
    code, _ = isolate_rays(vector, RAYS)
    assert code == FAULT_UNDETERMINED


def test_rays_are_the_table_ii_directions_and_the_absorbed_ray():
    codes = [c for c, _ in RAYS]
    assert codes == [FAULT_PITOT, FAULT_PITOT, FAULT_GPS_WIND, FAULT_PROPULSION]
    for (_, ray), want in zip([RAYS[0], RAYS[2], RAYS[3]],
                                 (DIRECTIONS[FAULT_PITOT], DIRECTIONS[FAULT_GPS_WIND],
                                  DIRECTIONS[FAULT_PROPULSION]), strict=True):
        np.testing.assert_allclose(ray, np.asarray(want) / np.linalg.norm(want))
    absorbed = np.array([1 / K1, 1 / K2, 1 / K2 - 1 / K1])
    np.testing.assert_allclose(RAYS[1][1], absorbed / np.linalg.norm(absorbed))
    for _, ray in RAYS:  # R2 = R1 + R3 for every additive fault
        assert ray[1] == pytest.approx(ray[0] + ray[2])
    with pytest.raises(ValueError, match="gains"):
        signature_rays(0.0, 0.05)


def test_confidence_is_the_margin_over_the_best_rival_fault():
    v = (-5.0, 0.0, 5.0)  # exactly the GPS ray
    code, conf = isolate_rays(v, RAYS)
    cos = {c: max(abs(np.dot(v, d)) / np.linalg.norm(v) for cc, d in RAYS if cc == c)
           for c in (FAULT_PITOT, FAULT_PROPULSION)}
    assert code == FAULT_GPS_WIND
    assert conf == pytest.approx(1.0 - max(cos.values()), abs=1e-12)
    # the two pitot rays do not compete: on the plain pitot ray the rival is not pitot
    code, conf = isolate_rays((1.0, 1.0, 0.0), RAYS)
    rival = max(abs(np.dot((1, 1, 0), d)) / math.sqrt(2) for c, d in RAYS if c != FAULT_PITOT)
    assert code == FAULT_PITOT and conf == pytest.approx(1.0 - rival, abs=1e-12)
    assert isolate_rays((0.0, 0.0, 0.0), RAYS) == (FAULT_UNDETERMINED, 0.0)
    code, conf = isolate_rays((1.0, -0.3, 0.4), RAYS)  # between rays, below 0.9
    assert code == FAULT_UNDETERMINED and conf >= 0.0


# ------------------------------------------------------------------ decision of four channels
def ray_logic(confirm=1.0, isolation_time=0.0):
    return RayDecisionLogic((1.0, 1.0, 1.0, 1.0), 0.5, "any", r_axis=2.0, rdot_axis=1.0,
                            confirm_time=confirm, rays=RAYS, isolation_time=isolation_time)


QUIET = (0.1, 0.1, 0.1, 0.1)


def test_hold_at_hold_fraction_of_each_estimators_channel():
    lg = ray_logic()
    d = lg.update((0.5, 0.1, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT)
    assert d.hold_ekf and not d.hold_observer and not d.alarm
    d = lg.update((0.1, 0.6, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT)
    assert d.hold_observer and not d.hold_ekf
    d = lg.update((0.1, 0.1, 0.9, 0.9), 0.0, 0.0, 0.0, 0.0, DT)
    assert not (d.hold_ekf or d.hold_observer or d.alarm)
    assert lg.fired == set()
    d = lg.update(QUIET, 0.0, 0.0, 0.0, 0.0, DT)
    assert not (d.hold_ekf or d.hold_observer)


@pytest.mark.parametrize(("channel", "sizes", "code"), [
    (0, (-5.0, 0.0, 5.0), FAULT_GPS_WIND),
    (1, (0.0, -3.0, -3.0), FAULT_PROPULSION),
    (2, (0.0, -3.0, -3.0), FAULT_PROPULSION),
    (1, (5.0, 5.0, 0.2), FAULT_PITOT),
    (3, (0.3, -0.2, 0.4), FAULT_PITOT),  # the clog channel alone: pitot
])
def test_any_channel_raises_the_alarm_and_the_rays_isolate(channel, sizes, code):
    lg = ray_logic()
    g = [0.1] * 4
    g[channel] = 1.0
    d = lg.update(tuple(g), 0.0, 0.0, 0.0, 0.0, DT, sizes)
    assert d.alarm and d.fault_code == code and d.hold_ekf and d.hold_observer
    assert d.confidence == (1.0 if channel == 3 else
                            isolate_rays(sizes, RAYS, r1_normal=lg.r_axis)[1])


def test_clog_counts_under_every_rule():
    for rule in ("paper", "two_of_three", "any"):
        assert alarm_due({CLOG}, rule)
        n = np.array([[0.1], [0.1], [0.1], [1.5]])
        assert combined_score(n, rule)[0] == 1.5
    assert not alarm_due({3}, "paper") and alarm_due({3}, "any")


def test_isolation_is_re_evaluated_during_isolation_time_then_frozen():
    lg = ray_logic(isolation_time=0.15)
    d = lg.update((2.0, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (0.3, 5.0, 5.0))
    assert d.fault_code == FAULT_PROPULSION
    d = lg.update((2.0, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (6.0, 6.0, 0.1))
    assert d.fault_code == FAULT_PITOT  # the sizes grew along the pitot ray
    for _ in range(3):
        d = lg.update((2.0, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (-5.0, 0.0, 5.0))
    assert d.fault_code == FAULT_PITOT  # frozen after isolation_time


@pytest.mark.parametrize("channel", [0, 1, 2, 3])
def test_return_to_normal_needs_every_channel_below_its_threshold(channel):
    """Dropping any one of the four channels from the H0 condition fails here."""
    lg = ray_logic(confirm=1.0)
    lg.update((2.0, 2.0, 2.0, 2.0), 0.0, 0.0, 0.0, 0.0, DT, (5.0, 5.0, 0.0))
    g = [0.1] * 4
    g[channel] = 1.0  # this channel still at its threshold, R4 small
    for _ in range(100):
        d = lg.update(tuple(g), 0.0, 0.0, 0.0, 0.0, DT)
    assert d.alarm and not d.normal_restored
    for _ in range(12):
        d = lg.update(QUIET, 0.0, 0.0, 0.0, 0.0, DT)
    assert not d.alarm and d.normal_restored and d.fault_code == FAULT_NONE
    assert d.confidence == 0.0


def test_return_to_normal_needs_r4():
    lg = ray_logic(confirm=1.0)
    lg.update((2.0, 0.1, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (5.0, 5.0, 0.0))
    for _ in range(100):
        d = lg.update(QUIET, 2.5, 0.0, 0.0, 0.0, DT)  # R1 level beyond the R^t axis
    assert d.alarm
    for _ in range(11):
        d = lg.update(QUIET, 0.0, 0.0, 0.0, 0.0, DT)
    assert not d.alarm


# ------------------------------------------------------------------ floating thresholds
def test_the_floating_factor_divides_every_statistic():
    ch = V2Channels(V2)
    rng = np.random.default_rng(3)
    quiet = rng.normal(0.0, V2.v2_gust_p_ref / math.sqrt(2.0), 2000)  # differences: p_ref
    for v in 50.0 + quiet:
        ch.feed_gust(v)
    assert 0.999 <= ch.factor < 1.5
    for v in 50.0 + 3.0 * quiet:  # three times the std: power x9
        ch.feed_gust(v)
    assert 6.0 < ch.factor < 12.0
    for j in range(3):
        for e in rng.normal(0.0, 0.3, 400):
            ch.feed_residual(j, e + 2.0, e + 2.0, 25.0 + e)
    f = ch.factor
    stats = ch.statistics()
    raw = [d.statistic for dets in ch.detectors for d in dets] + [ch.clog.statistic]
    np.testing.assert_array_equal(stats, [s / f for s in raw])
    g, size, onset = ch.channel(1, 3)
    per = [raw[3 + k] / f / ch.thresholds[3 + k] for k in range(4)]  # r2's 4 detectors
    assert g == max(per)
    k = int(np.argmax(per))
    best = ch.detectors[1][k]
    assert size == (best.estimate * (best.onset + 1) if k == 1 else best.estimate)
    assert onset == best.onset


def test_one_fault_jump_barely_floats_the_threshold():
    """A 10 m/s pitot step raises the gust power by at most (c^2 - 1) / tau of its level."""
    ch = V2Channels(V2)
    rng = np.random.default_rng(4)
    for v in 50.0 + rng.normal(0.0, V2.v2_gust_p_ref / math.sqrt(2.0), 400):
        ch.feed_gust(v)
    before = ch.gust.power
    ch.feed_gust(60.0)
    tau = V2.v2_gust_tau_s / V2.v2_sample_time
    assert before < ch.gust.power <= before * (1.0 + (V2.v2_gust_clip ** 2 - 1.0) / tau)


# ------------------------------------------------------------------ the pipeline
@pytest.fixture(scope="module")
def flight():
    return synthetic_flight(200.0, DT, seed=8, fault="step", onset=120.0, magnitude=8.0)


def test_detector_statistics_are_those_of_the_record(flight):
    out, st = Diagnoser(V2).run_with_statistics(flight, DT)
    assert tuple(st) == v2_detector_names(V2)
    t = out["time"]
    assert np.all(np.isnan(st["r1.step_huber"][t <= V2.settle_time]))
    live = t > V2.settle_time
    assert np.all(np.isfinite(st["r2.ramp_huber"][live]))
    thr = dict(zip(v2_detector_names(V2), v2_design(V2).thresholds, strict=True))
    for i, ch in ((1, "r1"), (2, "r2"), (3, "r3")):
        names = [n for n in st if n.startswith(ch + ".")]
        g = np.max([st[n] / thr[n] for n in names], axis=0)
        np.testing.assert_array_equal(out[f"g{i}"][live], g[live])
    np.testing.assert_array_equal(out["g_clog"][live],
                                  st["clog.variance_drop"][live] / thr["clog.variance_drop"])
    again = detector_statistics(V2, flight, DT)
    for name in st:
        np.testing.assert_array_equal(again[name], st[name])
    with pytest.raises(ValueError, match="detection"):
        detector_statistics(DiagnoserConfig(), flight, DT)


def test_paper_configuration_defines_the_v2_outputs(flight):
    out = Diagnoser(DiagnoserConfig(settle_time=60.0)).run(flight, DT)
    assert np.all(out["turbulence_factor"] == 1.0)
    for name in ("isolation_confidence", "g_clog", "fault_size_r1", "fault_size_r2",
                 "fault_size_r3"):
        assert np.all(out[name] == 0.0), name
    assert not out["d_clog"].any()


def test_v2_run_equals_step_loop_and_pickles_mid_flight(flight):
    out = Diagnoser(V2).run(flight, DT)
    d = Diagnoser(V2)
    rows = []
    for k in range(flight["time"].size):
        rows.append(d.step(**{n: flight[n][k] for n in INPUT_NAMES}, dt=DT))
        if k == 1300:
            d = pickle.loads(pickle.dumps(d))
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(out[name], [r[name] for r in rows], err_msg=name)
    assert out["alarm"].any() and out["fault_size_r2"][-1] != 0.0


@pytest.mark.parametrize(("field", "bad"), [("v_pitot", math.nan), ("v_gps", -1.0),
                                            ("n_prop", math.inf)])
def test_a_bad_sample_changes_no_v2_state(flight, field, bad):
    d = Diagnoser(V2)
    d.run({k: v[:1300] for k, v in flight.items()}, DT)
    before = pickle.dumps(d.v2), pickle.dumps(d.logic)
    sample = {n: flight[n][1300] for n in INPUT_NAMES}
    sample[field] = bad
    rec = d.step(**sample, dt=DT)
    assert rec["input_ok"] is False
    assert (pickle.dumps(d.v2), pickle.dumps(d.logic)) == before


# ------------------------------------------------------------------ configuration
@pytest.mark.parametrize(("changes", "match"), [
    ({"r1_sigma": -0.3}, r"DiagnoserConfig\.r1_sigma: must be > 0"),
    ({"r3_sigma": 0.0}, r"DiagnoserConfig\.r3_sigma"),
    ({"v2_step_window_s": 0.2}, r"DiagnoserConfig\.v2_step_window_s: the window must hold "
                                r"at least 3 samples"),
    ({"v2_ramp_window_s": 0.1}, r"DiagnoserConfig\.v2_ramp_window_s"),
    ({"clog_min_window_s": 2.0}, r"DiagnoserConfig\.clog_min_window_s"),
    ({"clog_max_window_s": 5.0}, r"DiagnoserConfig\.clog_max_window_s"),
    ({"clog_block_s": 0.01}, r"DiagnoserConfig\.clog_block_s"),
    ({"threshold_r2_ramp_huber": -1.0}, r"DiagnoserConfig\.threshold_r2_ramp_huber"),
    ({"detection": "v3"}, r"DiagnoserConfig\.detection: 'v3' is not one of paper, v2"),
    ({"alarm_rule": "one"}, r"DiagnoserConfig\.alarm_rule"),
    ({"ekf_q_wind_speed": 0.0}, r"DiagnoserConfig\.ekf_q_wind_speed"),
])
def test_bad_v2_configuration_names_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        V2.replace(**changes)


@pytest.mark.parametrize(("table", "match"), [
    ('[diagnoser.channels.r1.detectors.step_cusum]\nthreshold = 5.0\n',
     r"diagnoser\.channels\.r1\.detectors\.step_cusum: unknown v2 detector"),
    ('[diagnoser.channels.r3.detectors.step_kf]\nthreshold = 5.0\n',
     r"channels\.r3\.detectors\.step_kf: unknown v2 detector"),
    ('[diagnoser.channels.clog.detectors.variance_drop]\nthreshold = 5.0\nwindow = 3\n',
     r"channels\.clog\.detectors\.variance_drop: expected a table with only threshold"),
    ('[diagnoser.channels.clog]\nblock = 3\n', r"channels\.clog\.block: unknown key"),
    ('[diagnoser.channels.r2]\nsigma = -1.0\n', r"DiagnoserConfig\.r2_sigma"),
    ('[diagnoser.channels.r2.detectors.ramp_huber]\nthreshold = -1.0\n',
     r"DiagnoserConfig\.threshold_r2_ramp_huber"),
])
def test_bad_channel_tables_name_the_field(tmp_path, table, match):
    path = tmp_path / "d.toml"
    path.write_text('[diagnoser]\ndetection = "v2"\n' + table)
    with pytest.raises(ValueError, match=match):
        DiagnoserConfig.from_toml(path)


def test_channel_tables_are_the_flat_threshold_fields(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text('[diagnoser]\ndetection = "v2"\nthreshold_r1_ramp_huber = 12.0\n'
                    '[diagnoser.channels.r2]\nsigma = 0.4\n'
                    '[diagnoser.channels.r2.detectors.step_kf]\nthreshold = 21.5\n'
                    '[diagnoser.channels.clog]\nratio = 1.1\n'
                    '[diagnoser.channels.clog.detectors.variance_drop]\nthreshold = 60.0\n')
    c = DiagnoserConfig.from_toml(path)
    assert c == DiagnoserConfig(detection="v2", threshold_r1_ramp_huber=12.0, r2_sigma=0.4,
                                threshold_r2_step_kf=21.5, clog_ratio=1.1,
                                threshold_clog_variance_drop=60.0)
    assert DiagnoserConfig.from_dict(c.to_dict()) == c


def test_the_shipped_file_is_v2_and_the_presets_the_paper_scheme():
    c = DiagnoserConfig.from_toml(BANSHEE)
    assert c.detection == "v2" and c.alarm_rule == "any"
    paper_banshee = DiagnoserConfig.from_toml(ROOT / "models" / "presets" / "paper_banshee.toml")
    assert paper_banshee.detection == "paper" and paper_banshee.alarm_rule == "two_of_three"
    assert (c.gamma1, c.gamma2, c.gamma3, c.gamma_clog) == (1.0, 1.0, 1.0, 1.0)
    assert DiagnoserConfig.paper().detection == "paper"
    assert DiagnoserConfig.from_toml(ROOT / "models" / "presets" / "paper.toml").detection \
        == "paper"


def test_step_glr_objects_of_the_bank_pickle_with_their_state():
    ch = V2Channels(V2)
    for e in np.linspace(-1, 1, 50):
        ch.feed_residual(0, e, e, 25.0)
    again = pickle.loads(pickle.dumps(ch))
    for a, b in zip(ch.detectors[0], again.detectors[0], strict=True):
        assert isinstance(a, type(b)) and a.statistic == b.statistic
    assert isinstance(ch.detectors[0][0], StepGLR)


def test_alarm_rolls_the_wind_ekf_back_before_the_earliest_fired_onset():
    lg = ray_logic()
    d = lg.update((0.1, 0.2, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (0.0, 0.0, 0.0), (90, 3, 7))
    assert not d.alarm and d.rollback == 0
    d = lg.update((1.2, 1.5, 0.4, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (4.0, 4.0, 0.0), (12, 37, 250))
    assert d.alarm and d.rollback == 38  # R3 did not fire: its onset does not count
    d = lg.update((1.2, 1.5, 0.4, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (4.0, 4.0, 0.0), (13, 38, 251))
    assert d.rollback == 0  # only at the onset


def test_reevaluation_drops_the_absorbed_ray():
    """At the onset the absorbed-pitot ray counts; after it (the EKF rolled back and held)
    only Table II's rays do, so a thrust-like vector is not taken for an absorbed pitot."""
    absorbed = tuple(10.0 * v for v in RAYS[1][1])
    lg = RayDecisionLogic((1.0, 1.0, 1.0, 1.0), 0.5, "any", 2.0, 1.0, 1.0, RAYS,
                          isolation_time=1.0, onset_only=(1,))
    d = lg.update((0.1, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, absorbed)
    assert d.fault_code == FAULT_PITOT
    # thrust-like, with the mean R1 at 0 (a propulsion fault leaves R1 alone; R3 = R2 - R1)
    thrust_like = (-absorbed[0], -40.0, -40.0 + absorbed[0])
    d = lg.update((0.1, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, thrust_like)
    assert d.fault_code == FAULT_PROPULSION
    mean = tuple((a + b) / 2.0 for a, b in zip(absorbed, thrust_like, strict=True))
    assert mean[0] == 0.0 and d.confidence == isolate_rays(mean, lg.held_rays)[1]


def test_r1_off_its_normal_region_rules_out_the_propulsion_ray():
    """A closed-loop clog's mean residual vector (measured on a design flight: R1 -5.4,
    R2 -18.2, R3 -12.8 m/s) is nearer the thrust ray than the pitot ray, but its R1 is far
    outside the normal region (48) (2 m/s), which a propulsion fault cannot do: pitot, with
    no dead zone.  With R1 inside the region the propulsion ray counts as before."""
    clog = (-5.36, -18.19, -12.83)
    held = tuple(r for k, r in enumerate(RAYS) if k != 1)  # after the onset: Table II's
    assert isolate_rays(clog, held)[0] != FAULT_PITOT
    code, conf = isolate_rays(clog, held, r1_normal=2.0)
    assert code == FAULT_PITOT and conf > 0.0
    assert isolate_rays((0.5, -6.0, -6.5), held, r1_normal=2.0)[0] == FAULT_PROPULSION
    assert isolate_rays((-5.0, 0.1, 5.1), held, r1_normal=2.0)[0] == FAULT_GPS_WIND
    lg = RayDecisionLogic((1.0, 1.0, 1.0, 1.0), 0.5, "any", 2.0, 1.0, 1.0, RAYS,
                          isolation_time=1.0, onset_only=(1,))
    for _ in range(3):  # the onset, then the held rays on the same mean
        d = lg.update((0.1, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, clog)
        assert d.fault_code == FAULT_PITOT


def test_isolation_is_by_the_mean_residual_vector_since_the_onset():
    """No single sample lies on a ray (gusts), their mean since the alarm onset lies on
    the pitot ray: the fault code is pitot once the mean is, and a new alarm starts a new
    mean (the previous fault's residuals do not count)."""
    lg = RayDecisionLogic((1.0, 1.0, 1.0, 1.0), 0.5, "any", 2.0, 1.0, 1.0, RAYS,
                          isolation_time=10.0, onset_only=(1,))
    samples = [(6.0, 2.0, 0.5), (2.0, 6.0, -0.5), (5.0, 3.0, 0.3), (3.0, 5.0, -0.3)]
    codes = []
    for k, e in enumerate(samples):
        d = lg.update((0.1, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, e)
        codes.append(d.fault_code)
        assert lg.fault_count == k + 1
    assert isolate_rays(samples[0], RAYS)[0] == FAULT_UNDETERMINED  # one gusty sample
    assert codes[-1] == FAULT_PITOT
    assert d.confidence == isolate_rays((4.0, 4.0, 0.0), lg.held_rays)[1]
    lg.reset()
    d = lg.update((0.1, 2.0, 0.1, 0.1), 0.0, 0.0, 0.0, 0.0, DT, (-5.0, 0.0, 5.0))
    assert d.fault_code == FAULT_GPS_WIND and lg.fault_count == 1


def test_diagnoser_applies_the_roll_back_to_the_ekf(flight):
    """At the alarm sample the record's wind is the EKF's state from before the earliest
    onset of the fired channels (its history, newest first, holds this sample at 0).
    The persistent jump is off here: it fires 2 samples after the step, while the EKF's
    innovation gate still rejects the faulty samples (nothing to roll back yet)."""
    cfg = V2.replace(threshold_r2_jump=1e30)
    out = Diagnoser(cfg, engine="reference").run(flight, DT)
    k = int(np.argmax(out["alarm"]))
    d = Diagnoser(cfg, engine="reference")
    d.run({n: v[:k] for n, v in flight.items()}, DT)
    rec = d.step(**{n: flight[n][k] for n in INPUT_NAMES}, dt=DT)
    assert rec["alarm"] and rec["wind_speed"] == out["wind_speed"][k]
    v2, fired = d.v2, d.logic.fired
    offsets = (0, len(V2_DETECTORS["r1"]), len(V2_DETECTORS["r1"]) + len(V2_DETECTORS["r2"]))
    back = max(v2.channel(j, o)[2] + 1 for j, o in enumerate(offsets) if j + 1 in fired)
    assert back >= 2
    assert rec["wind_speed"] == v2.history[min(back, v2.history_count - 1), 0]
    assert rec["wind_speed"] != v2.history[0, 0]  # the EKF's own state was replaced


@pytest.mark.parametrize("engine", ["auto", "reference"])
def test_set_thresholds_retunes_the_running_diagnoser(flight, engine):
    """The FMU's tunable parameters: a doubled threshold halves the channel statistic from
    the next sample on, the state kept; anything but a threshold is refused."""
    half = {n: v[:1250] for n, v in flight.items()}
    a, b = Diagnoser(V2, engine=engine), Diagnoser(V2, engine=engine)
    a.run(half, DT)
    b.run(half, DT)
    sample = {n: flight[n][1250] for n in INPUT_NAMES}
    doubled = {f: 2.0 * getattr(V2, f) for f in ("threshold_r2_step_huber",
                                                 "threshold_r2_ramp_huber",
                                                 "threshold_r2_step_kf")}
    b.set_thresholds(V2.replace(gamma_clog=3.0, **doubled))
    ra, rb = a.step(**sample, dt=DT), b.step(**sample, dt=DT)
    assert rb["g2"] == pytest.approx(ra["g2"] / 2.0, rel=1e-12)
    assert rb["g1"] == ra["g1"] and rb["r2"] == ra["r2"]
    assert b.logic.gammas[3] == 3.0 and b.logic.hold_levels[3] == 1.5
    with pytest.raises(ValueError, match="r2_sigma: only thresholds can change"):
        b.set_thresholds(b.config.replace(r2_sigma=1.0))


# ------------------------------------------------------------------ the turn gate
def test_course_is_unwrapped_across_north_and_its_span_taken_over_the_window():
    ch = V2Channels(V2.replace(v2_turn_gate_rad=0.3))
    for psi in (math.pi - 0.05, -math.pi + 0.05, -math.pi + 0.15):  # across +-pi
        ch.feed_course(psi)
    np.testing.assert_allclose(ch.courses[:3], [math.pi + 0.15, math.pi + 0.05,
                                                math.pi - 0.05], rtol=0, atol=1e-12)
    assert ch.course_span(2) == pytest.approx(0.1, abs=1e-12)
    assert ch.course_span(10) == pytest.approx(0.2, abs=1e-12)  # only 3 samples so far
    assert not ch._gated(10) and not ch._gated(0)  # window 0: not a gated detector
    ch.feed_course(-math.pi + 0.40)  # the span reaches 0.45 rad > 0.3
    assert ch._gated(10) and not ch._gated(1)


def test_a_gated_detector_reads_zero_and_gives_no_size():
    ch = V2Channels(V2.replace(v2_turn_gate_rad=0.3))
    for e in np.linspace(0.0, 3.0, 50):  # a step-like rise on R1: statistics > 0
        ch.feed_course(0.0)
        ch.feed_residual(0, float(e), float(e), 25.0)
    g_open, size_open, _ = ch.channel(0, 0)
    stats_open = ch.statistics()
    ch.feed_course(1.0)  # a 1-rad turn now lies in every window
    ch.feed_residual(0, 3.0, 3.0, 25.0)
    stats = ch.statistics()
    names = v2_detector_names(V2)
    for k, name in enumerate(names):
        if name in ("r1.step_huber", "r1.ramp_huber", "r3.step_huber", "r3.ramp_huber"):
            assert stats[k] == 0.0, name
        elif name == "r1.step_kf":
            assert stats[k] > 0.0 and stats_open[k] > 0.0
    g, size, onset = ch.channel(0, 0)
    assert g == ch.detectors[0][2].statistic / ch.factor / ch.thresholds[2]  # step_kf only
    assert g_open > 0.0 and size_open != 0.0
