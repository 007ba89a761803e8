"""fit_config / calibrate_config (airspeed_fdi.identify): recovery on the diagnoser's own
model, the generic config fields, the bad-input messages, and the ``fit`` and
``calibrate --logs`` commands end to end."""

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi import DiagnoserConfig, calibrate_config, fit_config
from airspeed_fdi.cli import main
from airspeed_fdi.identify import (
    CalibrationWarning,
    FitWarning,
    TelemetryError,
    calibrate_config_report,
    fit_config_report,
)
from airspeed_fdi.identify.logs import parse_segment
from airspeed_fdi.identify.passes import ar_fields, gamma_fields
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight
from airspeed_fdi.v2_channels import threshold_field, v2_detector_names

MODELS = Path(__file__).resolve().parents[1] / "models"

#: the "other aircraft" the synthetic flights are generated with (the diagnoser's own model)
TRUE = DiagnoserConfig(mass=40.0, wing_area=1.5, prop_diameter=0.5, k_t0=0.30, k_t1=-0.25,
                       theta_uu0=-0.03, settle_time=30.0)
SHEET = {"mass": 40.0, "wing_area": 1.5, "prop_diameter": 0.5, "settle_time": 30.0}


def _flight(seed, duration=300.0):
    tr = synthetic_flight(duration=duration, seed=seed, config=TRUE, airspeed=40.0)
    return {k: tr[k] for k in TELEMETRY_NAMES}


@pytest.fixture(scope="module")
def flights():
    return [_flight(1), _flight(2)]


@pytest.fixture(scope="module")
def fitted(flights):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return fit_config_report(flights, **SHEET)


def test_fit_recovers_thrust_and_drag_of_the_model(flights, fitted):
    cfg, rep = fitted
    J = 40.0 / (np.median(flights[0]["n_prop"]) * 0.5)
    k_true = TRUE.k_t0 + TRUE.k_t1 * J
    # thrust at the cruise J and the drag parameter: the force balance (18) is exact here
    assert cfg.k_t0 + cfg.k_t1 * J == pytest.approx(k_true, rel=0.03)
    assert cfg.theta_uu0 == pytest.approx(TRUE.theta_uu0, rel=0.1)
    assert rep.balance.r2 > 0.9 and rep.balance.force_rms_n < 5.0
    assert (cfg.mass, cfg.wing_area, cfg.prop_diameter, cfg.settle_time) == (40.0, 1.5, 0.5,
                                                                             30.0)
    # the noise model: ekf_r from the EKF innovation (0.5 m/s pitot noise + outliers)
    assert 0.2 < cfg.ekf_r < 0.6
    assert set(rep.ar) == {"r1", "r2", "r3"}
    assert (cfg.r1_ar1, cfg.r1_ar2) == tuple(rep.ar["r1"])
    # bounds from the ranges flown
    assert cfg.n_max == pytest.approx(1.25 * max(np.max(f["n_prop"]) for f in flights))
    assert "fit on 2 flight(s)" in rep.text()
    json.dumps(rep.to_dict(), default=float)


def test_fit_config_returns_the_report_config_and_warns(flights):
    with pytest.warns(FitWarning, match="poorly determined|not identified"):
        cfg = fit_config(flights, **SHEET)
    assert isinstance(cfg, DiagnoserConfig)


def test_missing_datasheet_values_and_cruise_only_data_are_named(flights):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        _, rep = fit_config_report(flights[:1], settle_time=30.0)
    text = "\n".join(rep.warnings)
    assert "mass not given: kept 70" in text and "wing_area not given" in text
    assert "prop_diameter not given" in text


def test_known_thrust_parameters_are_kept(flights):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        cfg, rep = fit_config_report(flights, k_t0=0.3, k_t1=-0.25, **SHEET)
    assert (cfg.k_t0, cfg.k_t1) == (0.3, -0.25)
    assert cfg.theta_uu0 == pytest.approx(-0.03, rel=0.05)
    assert "k_t0 = 0.3 known" in rep.text()


def test_prop_pitch_sets_the_prior_by_pitch_scaling():
    from airspeed_fdi.identify.force_balance import prior_propeller
    from airspeed_fdi.propeller import BANSHEE_DIAMETER_M, BANSHEE_PITCH_M

    k0, k1, _ = prior_propeller(0.368, -0.283, BANSHEE_DIAMETER_M, BANSHEE_PITCH_M)
    assert (k0, k1) == pytest.approx((0.368, -0.283))  # same pitch ratio: no shift (2)
    k0, k1, text = prior_propeller(0.368, -0.283, 0.5, 0.45)
    assert k1 == -0.283 and k0 == pytest.approx(0.368 + 0.283 * (0.9 - 32 / 26))
    assert "pitch scaling (2)" in text


def test_no_rpm_uses_the_throttle_map_and_says_what_it_assumed(flights):
    norpm = [{k: v for k, v in f.items() if k != "n_prop"} for f in flights]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        cfg, rep = fit_config_report(norpm, **SHEET)
    assert any("cannot be identified from throttle" in w for w in rep.warnings)
    assert set(rep.nprop_maps) == {"telemetries[0]", "telemetries[1]"}
    assert (cfg.k_t0, cfg.k_t1) == (DiagnoserConfig().k_t0, DiagnoserConfig().k_t1)


def test_generic_fields_follow_the_config_names():
    cfg = DiagnoserConfig()
    assert ar_fields(cfg) == {"r1": ["r1_ar1", "r1_ar2"], "r2": ["r2_ar1", "r2_ar2"],
                              "r3": ["r3_ar1", "r3_ar2"]}
    assert gamma_fields(cfg) == {"gamma1": "g1", "gamma2": "g2", "gamma3": "g3"}


@pytest.mark.parametrize("change, match", [
    (lambda t: t.pop("v_gps"), r"telemetries\[0\]: signal 'v_gps' is missing"),
    (lambda t: t.update(theta=np.degrees(t["theta"]) * 40),
     r"signal 'theta' has median \|value\| .* looks like degrees \(expected pitch"),
    (lambda t: t.update(n_prop=t["n_prop"] * 60.0), r"'n_prop' .* looks like rpm"),
    (lambda t: t.update(v_pitot=t["v_pitot"] * 3.6), r"'v_pitot' .* looks like km/h"),
    (lambda t: t.update(time=np.where(t["time"] > 100, t["time"] + 30, t["time"])),
     r"'time' has 1 gap\(s\), the first of 30.1 s at t = 100.0 s"),
    (lambda t: t["h_p"].__setitem__(slice(0, 2000), np.nan),
     r"signal 'h_p' is valid on 33 % of the samples"),
    (lambda t: (t.pop("n_prop"), t.pop("throttle")), r"neither 'n_prop' .* nor 'throttle'"),
])
def test_bad_flights_are_named_in_one_line(change, match):
    tel = _flight(3)
    change(tel)
    with pytest.raises(TelemetryError, match=match):
        fit_config([tel], **SHEET)


def test_unknown_known_key_is_named(flights):
    with pytest.raises(ValueError, match="known: 'mas' is not a DiagnoserConfig field"):
        fit_config(flights, mas=3.0)
    with pytest.raises(ValueError, match="DiagnoserConfig.mass"):
        fit_config(flights, mass=-1.0)


@pytest.fixture(scope="module")
def calibrated(fitted):
    cfg, _ = fitted
    flights = [_flight(s, 400.0) for s in (4, 5)]
    return calibrate_config_report(cfg, flights, 0.1)


def test_calibrate_sets_every_threshold_and_reports_its_basis(calibrated, fitted):
    cfg, rep = calibrated
    base, _ = fitted
    assert cfg.replace(gamma1=1, gamma2=1, gamma3=1) == base.replace(gamma1=1, gamma2=1,
                                                                     gamma3=1)
    assert [t.field for t in rep.thresholds] == ["gamma1", "gamma2", "gamma3"]
    for t in rep.thresholds:
        assert getattr(cfg, t.field) == t.gamma >= 1.0
        assert t.gamma_lo <= t.gamma <= t.gamma_hi
        assert t.blocks == 2 * 6 and t.flights == 2  # (400 - 30 - 2.5) s -> 6 blocks each
        assert t.gamma > t.max_stat and t.crossings == 0
    assert rep.hours_needed == pytest.approx(-math.log(0.05) / 0.1)  # 30 h for 0.1/h
    assert rep.hours == pytest.approx(2 * (400 - 32.5) / 3600, rel=0.01)
    assert "takes 30 fault-free hours" in rep.text()


def test_calibrate_config_is_deterministic_and_matches_the_design(calibrated, fitted):
    from airspeed_fdi.identify.passes import run_free, settled
    from airspeed_fdi.identify.telemetry import prepare
    from airspeed_fdi.thresholds import design_threshold_blocks

    cfg, rep = calibrated
    flights = [_flight(s, 400.0) for s in (4, 5)]
    again = calibrate_config(fitted[0], flights, 0.1)
    assert again == cfg
    fl = prepare(flights, fitted[0])
    outs = run_free(fitted[0], fl)
    g2 = [o["g2"][settled(fitted[0], f, o)] for f, o in zip(fl, outs, strict=True)]
    assert cfg.gamma2 == pytest.approx(design_threshold_blocks(g2, 0.1, 0.1).gamma)


def test_calibrate_errors_name_the_input(fitted):
    cfg, _ = fitted
    with pytest.raises(ValueError, match="false_alarms_per_hour: expected a rate"):
        calibrate_config(cfg, [_flight(4)], 0.0)
    with pytest.raises(ValueError, match="gamma1: no flight has two 60-s blocks"):
        calibrate_config(cfg.replace(settle_time=250.0), [_flight(4)], 0.1)


def test_segments_parse():
    seg = parse_segment("a/b.csv@10:200")
    assert (str(seg.path), seg.start, seg.stop) == ("a/b.csv", 10.0, 200.0)
    assert parse_segment("x.tlog@:50").start is None
    assert parse_segment("x@y.csv", 5.0).start == 5.0  # '@' in a name that is no window
    with pytest.raises(ValueError, match="STOP must be after START"):
        parse_segment("a.csv@20:10")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    paths = []
    for s in (6, 7):
        tel = _flight(s, 400.0)
        paths.append(write_table_csv(d / f"f{s}.csv", tel))
    norpm = {k: v for k, v in _flight(8, 400.0).items() if k != "n_prop"}
    paths.append(write_table_csv(d / "norpm.csv", norpm))
    return paths


def test_fit_then_calibrate_commands(logs, tmp_path, capsys):
    toml = tmp_path / "aircraft.toml"
    code = main(["fit", str(logs[0]), f"{logs[1]}@0:390", "--out", str(toml), "--known",
                 "mass=40", "wing_area=1.5", "prop_diameter=0.5", "settle_time=30"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "force balance (18)" in out and "pitot noise ekf_r" in out
    cfg = DiagnoserConfig.from_toml(toml)
    assert cfg.mass == 40.0 and cfg.settle_time == 30.0
    assert (tmp_path / "aircraft_fit.json").is_file() and (tmp_path / "aircraft_fit.png").is_file()
    out_dir = tmp_path / "cal"
    code = main(["calibrate", "--logs", str(logs[0]), str(logs[2]), "--config", str(toml),
                 "--false-alarm-rate", "0.1", "--out", str(out_dir)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "no propeller speed in the log: n_prop derived from throttle" in out
    cal = DiagnoserConfig.from_toml(out_dir / "thresholds.toml")
    assert cal.replace(gamma1=1, gamma2=1, gamma3=1) == cfg.replace(gamma1=1, gamma2=1,
                                                                    gamma3=1)
    report = json.loads((out_dir / "calibration.json").read_text())
    assert report["hours_needed"] == pytest.approx(-math.log(0.05) / 0.1)
    assert cal.gamma1 == pytest.approx(report["gammas"]["gamma1"])
    for name in ("calibration.md", "thresholds.png"):
        assert (out_dir / name).is_file()


@pytest.mark.parametrize("argv, match", [
    (["fit", "{missing}", "--out", "{tmp}/a.toml"], "cannot read"),
    (["fit", "{log}", "--out", "{tmp}/a.toml", "--known", "mas=3"], "'mas' is not a "
     "DiagnoserConfig field"),
    (["fit", "{log}", "--out", "{tmp}/a.toml", "--known", "mass"], "expected KEY=VALUE"),
    (["fit", "{log}@300:200", "--out", "{tmp}/a.toml"], "STOP must be after START"),
    (["fit", "{nogps}", "--out", "{tmp}/a.toml"], "signal 'v_gps' not found in the log"),
    (["calibrate", "--logs", "{log}", "--false-alarm-rate", "0.1", "--out", "{tmp}/c"],
     "--logs: needs --config"),
    (["calibrate", "--logs", "{log}", "--config", "{tmp}/none.toml", "--false-alarm-rate",
      "0.1", "--out", "{tmp}/c"], "cannot read diagnoser configuration"),
])
def test_user_errors_are_one_line_exit_2(argv, match, logs, tmp_path, capsys):
    tel = _flight(9, 100.0)
    tel.pop("v_gps")
    nogps = write_table_csv(tmp_path / "nogps.csv", tel)
    fill = {"missing": str(tmp_path / "none.csv"), "tmp": str(tmp_path), "log": str(logs[0]),
            "nogps": str(nogps)}
    code = main([a.format(**fill) for a in argv])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert match in err


@pytest.mark.parametrize("writer", ["write_ulog", "write_dataflash", "write_tlog"])
def test_fit_reads_every_binary_log_format(writer, tmp_path, capsys):
    from airspeed_fdi.logs import writers

    ext = {"write_ulog": "ulg", "write_dataflash": "bin", "write_tlog": "tlog"}[writer]
    path = getattr(writers, writer)(tmp_path / f"f.{ext}", _flight(10, 300.0))
    code = main(["fit", str(path), "--out", str(tmp_path / "a.toml"), "--no-plot", "--known",
                 "mass=40", "wing_area=1.5", "prop_diameter=0.5", "settle_time=30"])
    out = capsys.readouterr().out
    assert code == 0, out
    cfg = DiagnoserConfig.from_toml(tmp_path / "a.toml")
    assert cfg.theta_uu0 == pytest.approx(TRUE.theta_uu0, abs=0.01)


# ----------------------------------------------------------------- diagnoser v2

V2_BASE = DiagnoserConfig.from_toml(MODELS / "diagnoser_banshee.toml")
V2_THRESHOLDS = [threshold_field(*n.split(".")) for n in v2_detector_names()]


def test_whiten_is_the_streaming_whitener():
    from airspeed_fdi.identify.v2noise import whiten
    from airspeed_fdi.whitening import ARWhitener

    x = np.random.default_rng(0).normal(size=500)
    w = ARWhitener((0.6, 0.25))
    np.testing.assert_allclose(whiten(x, (0.6, 0.25)), [w.update(v) for v in x], atol=1e-12)


def test_v2_noise_recovers_known_sigma_gust_and_clog_ratio():
    """AR(2) residuals with innovations of known std, random-walk airspeeds of known step
    std: sigma_i, the AR, p_ref = the pitot's step std, clog_ratio = the ratio of the two
    step stds (block means of a random walk: both scale alike)."""
    from airspeed_fdi.identify.v2noise import fit_v2_noise

    rng = np.random.default_rng(42)
    a, sig = {"r1": (0.5, 0.3), "r2": (0.6, 0.2), "r3": (0.9, 0.0)}, \
        {"r1": 0.3, "r2": 0.25, "r3": 0.07}
    segments = []
    for _ in range(4):
        n = 20000
        seg = {}
        for r, (a1, a2) in a.items():
            e = rng.normal(0.0, sig[r], n)
            x = np.zeros(n)
            for k in range(2, n):
                x[k] = a1 * x[k - 1] + a2 * x[k - 2] + e[k]
            seg[r] = x
        seg["v_pitot"] = 30.0 + np.cumsum(rng.normal(0.0, 0.4, n))
        seg["v_gps"] = 30.0 + np.cumsum(rng.normal(0.0, 0.25, n))
        segments.append(seg)
    fit = fit_v2_noise(segments, 0.1, 1.0)
    for r in a:
        assert fit.values[f"{r}_sigma"] == pytest.approx(sig[r], rel=0.02), r
        assert fit.values[f"{r}_ar1"] == pytest.approx(a[r][0], abs=0.02), r
        assert fit.values[f"{r}_ar2"] == pytest.approx(a[r][1], abs=0.02), r
    assert fit.values["v2_gust_p_ref"] == pytest.approx(0.4, rel=0.02)
    assert fit.values["clog_ratio"] == pytest.approx(0.4 / 0.25, rel=0.05)
    b = fit.basis["r1_sigma"]
    assert b["samples"] == 80000 and b["hours"] == pytest.approx(80000 * 0.1 / 3600)
    assert fit.basis["clog_ratio"]["samples"] == 4 * 1999
    # AR given: used for the whitening, not returned as fitted
    given = fit_v2_noise(segments, 0.1, 1.0, ar={r: v for r, v in a.items()})
    assert "r1_ar1" not in given.values
    assert given.values["r2_sigma"] == pytest.approx(sig["r2"], rel=0.02)
    with pytest.raises(ValueError, match=r"r1_sigma: needs 100 finite settled fault-free "
                                         r"samples of r1, got 50"):
        fit_v2_noise([{k: v[:50] for k, v in segments[0].items()}], 0.1, 1.0)
    frozen = {**segments[0], "v_gps": np.full(20000, 30.0)}
    with pytest.raises(ValueError, match="clog_ratio: the 1-s means of v_gps do not change"):
        fit_v2_noise([frozen], 0.1, 1.0)


@pytest.fixture(scope="module")
def fitted_v2(flights):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return fit_config_report(flights, V2_BASE, **SHEET)


def test_fit_with_a_v2_base_sets_the_v2_noise_from_the_flights(fitted_v2, flights):
    cfg, rep = fitted_v2
    assert cfg.detection == "v2"
    assert set(rep.v2_noise) == {"r1_sigma", "r2_sigma", "r3_sigma", "v2_gust_p_ref",
                                 "clog_ratio"}
    for k, b in rep.v2_noise.items():
        assert getattr(cfg, k) == b["value"] != getattr(V2_BASE, k), k
        # samples (clog_ratio: differences of 1-s means) of the settled 2 x 268 s
        assert b["samples"] > (500 if k == "clog_ratio" else 5000) and \
            b["hours"] == pytest.approx(2 * 267.5 / 3600, rel=0.01), k
    # the residuals of the synthetic flights: 0.5 m/s pitot noise, so whitened R1, R2 are
    # near 0.5 m/s (not the Banshee preset's 0.30, 0.27)
    assert 0.4 < cfg.r1_sigma < 0.7 and 0.4 < cfg.r2_sigma < 0.7
    # the residuals are those of the estimators, whichever detection: the same ekf_r and AR
    # as a paper fit from the same base, which has no v2 noise fit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        paper, prep = fit_config_report(flights, V2_BASE.replace(detection="paper"), **SHEET)
    assert (cfg.ekf_r, cfg.r1_ar1, cfg.r2_ar2, cfg.r3_ar1) == (paper.ekf_r, paper.r1_ar1,
                                                              paper.r2_ar2, paper.r3_ar1)
    assert prep.v2_noise == {} and paper.r1_sigma == V2_BASE.r1_sigma
    # thresholds are calibrate's, not fit's
    assert all(getattr(cfg, f) == getattr(V2_BASE, f) for f in V2_THRESHOLDS)
    text = rep.text()
    assert "diagnoser v2 noise (fit_v2_noise):" in text
    assert "r1_sigma = " in text and "1.4826 MAD of the AR(2)-whitened r1" in text
    assert json.loads(json.dumps(rep.to_dict(), default=float))["v2_noise"]["clog_ratio"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        known, krep = fit_config_report(flights, V2_BASE, r1_sigma=0.5, **SHEET)
    assert known.r1_sigma == 0.5 and "r1_sigma" not in krep.v2_noise


def flights_of(*seeds, duration=300.0):
    return [_flight(s, duration) for s in seeds]


@pytest.fixture(scope="module")
def v2_calibration_flights():
    return flights_of(4, 5, duration=400.0)


def test_v2_calibration_crossings_match_the_design(fitted_v2, v2_calibration_flights):
    """At a rate whose per-block probability lies inside the calibration data (p = 0.1 per
    10-s block and detector), the tail fit's thresholds are crossed by about p of the
    calibration blocks; the thresholds are the tail fits of the block maxima of
    detector_statistics, reproduced here from them."""
    from airspeed_fdi import detector_statistics
    from airspeed_fdi.campaign.calibrate import calibration_config
    from airspeed_fdi.campaign.runner import statistic_block_maxima
    from airspeed_fdi.campaign.tailfit import fit_tail

    base, _ = fitted_v2
    rate = 11 * 36.0  # 36/h per detector: p = 0.1 per 10-s block
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        cfg, rep = calibrate_config_report(base, v2_calibration_flights, rate, block_s=10.0,
                                           threshold_confidence=None)
    assert rep.design == "tail" and rep.tail["p_block"] == pytest.approx(0.1)
    assert [t.field for t in rep.thresholds] == V2_THRESHOLDS
    fitted = [t for t in rep.thresholds if not t.model.endswith("+floor")]
    assert len(fitted) >= 9
    blocks = sum(t.blocks for t in fitted)
    above = sum(t.blocks_above for t in fitted)
    assert blocks == len(fitted) * 2 * 37  # (400 - 30) s -> 37 blocks of 10 s per flight
    assert 0.06 < above / blocks < 0.14  # binomial sd 0.012 around 0.1
    for t in fitted:
        assert getattr(cfg, t.field) == t.gamma == t.point > 0
        assert 0 <= t.blocks_above <= 0.25 * t.blocks
    # a level its own blocks refute (the clog statistic's Gumbel misfit: crossed by far
    # more than 10 % of them) is raised to 1.25 x the largest statistic, and said so
    for t in rep.thresholds:
        if t not in fitted:
            assert t.gamma >= 1.25 * t.max_stat  # the largest whole block (floor: any)
            assert t.gamma > t.point and t.blocks_above == 0
            assert any(f"{t.field} (fitted" in w and "refuted" in w for w in rep.warnings)
    stats = [detector_statistics(calibration_config(base), tel, 0.1)
             for tel in v2_calibration_flights]
    t_ = v2_calibration_flights[0]["time"]
    maxima = [statistic_block_maxima(st, t_ >= 30.0, None, 100)[0] for st in stats]
    for i, t in enumerate(rep.thresholds):
        fit = fit_tail([m[i] for m in maxima], 0.1, "gumbel", 0.9, 200, seed=i)
        assert t.point == pytest.approx(fit.threshold, rel=1e-12), t.field
    assert cfg.hold_fraction == 1.0  # thresholds inside the data: no hold below them
    assert any("hold_fraction: the 99 % quantile" in w for w in rep.warnings)
    untouched = dict.fromkeys(V2_THRESHOLDS + ["hold_fraction"], 1.0)
    assert cfg.replace(**untouched) == base.replace(**untouched)


def test_v2_calibration_for_a_low_rate_reports_its_basis(fitted_v2, v2_calibration_flights):
    base, _ = fitted_v2
    with pytest.warns(CalibrationWarning, match="only 74 10-s block maxima per detector"):
        cfg, rep = calibrate_config_report(base, v2_calibration_flights, 0.1, block_s=10.0)
    assert rep.tail["threshold_confidence"] == 0.95
    assert 0.5 <= cfg.hold_fraction < 1.0
    assert rep.tail["per_detector_per_hour"] == pytest.approx(0.1 / 11)
    for t in rep.thresholds:
        assert t.gamma > t.max_stat and t.crossings == 0 and t.blocks_above == 0
        assert t.gamma_lo <= t.point <= t.gamma <= t.gamma_hi
    assert rep.hours_needed == pytest.approx(-math.log(0.05) / 0.1)
    assert rep.hours == pytest.approx(2 * 370 / 3600, rel=0.01)
    text = rep.text()
    assert "v2 thresholds for 0.1 false alarms/h (0.00909/h for each of 11 detectors" in text
    assert "threshold_r2_jump = " in text and "hold_fraction = " in text
    assert "takes 30 fault-free hours" in text
    d = json.loads(json.dumps(rep.to_dict(), default=float))
    assert d["design"] == "tail" and d["gammas"]["threshold_r1_step_huber"] == \
        cfg.threshold_r1_step_huber and d["hold_fraction"] == cfg.hold_fraction
    assert calibrate_config(base, v2_calibration_flights, 0.1, block_s=10.0) == cfg


def test_v2_calibration_hostile_inputs_are_named(fitted_v2, v2_calibration_flights):
    base, _ = fitted_v2
    with pytest.raises(ValueError, match=r"settle_time: no flight has two 60-s blocks of "
                                         r"settled fault-free statistics after settle_time "
                                         r"30 s \(the longest has 100 s\)"):
        calibrate_config(base, [_flight(4, 130.0)], 0.1)
    with pytest.raises(ValueError, match="threshold_confidence: applies to detection = "
                                         "'v2'"):
        calibrate_config(fitted_v2[0].replace(detection="paper"), v2_calibration_flights,
                         0.1, threshold_confidence=0.9)
    with pytest.raises(ValueError, match=r"threshold_confidence: expected a probability"):
        calibrate_config(base, v2_calibration_flights, 0.1, threshold_confidence=1.5)
    with pytest.warns(CalibrationWarning, match=r"threshold_confidence 0.95: needs a "
                                                r"bootstrap over >= 2 flights"):
        one, rep = calibrate_config_report(base, v2_calibration_flights[:1], 0.1,
                                           block_s=10.0)
    assert all(t.gamma == t.point and math.isnan(t.gamma_lo) for t in rep.thresholds)
    assert "no bootstrap interval" in rep.text()
    with pytest.warns(CalibrationWarning, match=r"telemetries\[1\]: 90 s of settled "
                                                r"statistics .* left out"):
        calibrate_config(base, [v2_calibration_flights[0], _flight(6, 120.0)], 0.1,
                         block_s=60.0)
    # NaN stretches: short ones leave their samples out, long ones are refused by name
    holed = dict(v2_calibration_flights[1])
    holed["v_pitot"] = holed["v_pitot"].copy()
    holed["v_pitot"][1500:1800] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        _, rep = calibrate_config_report(base, [v2_calibration_flights[0], holed], 0.1,
                                         block_s=10.0)
    assert rep.flights[1]["settled_s"] == pytest.approx(rep.flights[0]["settled_s"] - 30.0,
                                                        abs=1.0)
    holed["v_pitot"][200:3000] = np.nan
    with pytest.raises(TelemetryError, match=r"telemetries\[1\]: signal 'v_pitot' is valid "
                                             r"on 30 % of the samples"):
        calibrate_config(base, [v2_calibration_flights[0], holed], 0.1)


def test_v2_commands_fit_calibrate_replay(logs, tmp_path, capsys):
    """The user's path with the shipped v2 design as base: thresholds.toml loads, carries
    the calibrated values, replays without a fault-free alarm and finds a 6 m/s step."""
    toml = tmp_path / "aircraft.toml"
    code = main(["fit", str(logs[0]), str(logs[1]), "--out", str(toml), "--no-plot",
                 "--base", str(MODELS / "diagnoser_banshee.toml"), "--known", "mass=40",
                 "wing_area=1.5", "prop_diameter=0.5", "settle_time=30"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "diagnoser v2 noise (fit_v2_noise):" in out
    cfg = DiagnoserConfig.from_toml(toml)
    assert cfg.detection == "v2" and cfg.r1_sigma != V2_BASE.r1_sigma
    cal_dir = tmp_path / "cal"
    argv = ["calibrate", "--logs", str(logs[0]), str(logs[1]), "--config", str(toml),
            "--false-alarm-rate", "0.1", "--block", "10", "--out", str(cal_dir)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "v2 thresholds for 0.1 false alarms/h" in out and "hold_fraction" in out
    cal = DiagnoserConfig.from_toml(cal_dir / "thresholds.toml")
    report = json.loads((cal_dir / "calibration.json").read_text())
    for f in V2_THRESHOLDS:
        assert getattr(cal, f) == pytest.approx(report["gammas"][f], rel=1e-12)
        assert getattr(cal, f) != getattr(cfg, f)
    assert cal.hold_fraction == report["hold_fraction"]
    md = (cal_dir / "calibration.md").read_text()
    assert "| threshold_r1_step_huber |" in md and "| hold_fraction |" in md
    assert (cal_dir / "thresholds.png").stat().st_size > 1000
    code = main(["replay", str(logs[2]), "--config", str(cal_dir / "thresholds.toml"),
                 "--out", str(tmp_path / "replay"), "--no-plot", "--inject", "step:6@250"])
    out = capsys.readouterr().out
    assert code == 0, out
    summary = json.loads(next((tmp_path / "replay").glob("*_summary.json")).read_text())
    assert summary["false_alarms_before_onset"] == 0
    assert summary["fault"]["detected"] and summary["fault"]["isolated_as"] == "pitot"


@pytest.mark.parametrize("extra, base, match", [
    (["--condition", "mean"], "v2", "--condition: applies to the paper's scheme"),
    (["--alarm-rule", "two_of_three"], "v2", "--alarm-rule: applies to the paper's scheme"),
    (["--design", "blocks"], "v2", "--design blocks: .* always calibrated by the tail design"),
    (["--confidence", "0.9"], "paper", "--confidence: applies to a diagnoser v2 "
                                       "configuration"),
    (["--confidence", "2"], "v2", "argument --confidence: expected a probability in"),
])
def test_calibrate_logs_refuses_options_of_the_other_design(extra, base, match, logs, tmp_path,
                                                            capsys):
    path = tmp_path / "c.toml"
    cfg = V2_BASE if base == "v2" else DiagnoserConfig()
    cfg.replace(settle_time=30.0).to_toml(path)
    code = main(["calibrate", "--logs", str(logs[0]), "--config", str(path),
                 "--false-alarm-rate", "0.1", "--out", str(tmp_path / "c"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert re.search(match, err), err
