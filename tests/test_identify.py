"""fit_config / calibrate_config (airspeed_fdi.identify): recovery on the diagnoser's own
model, the generic config fields, the bad-input messages, and the ``fit`` and
``calibrate --logs`` commands end to end."""

import json
import math
import warnings

import numpy as np
import pytest

from airspeed_fdi import DiagnoserConfig, calibrate_config, fit_config
from airspeed_fdi.cli import main
from airspeed_fdi.identify import (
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


def test_calibrate_config_refuses_a_v2_configuration_naming_the_campaign():
    flight = synthetic_flight(duration=300, seed=3)
    with pytest.raises(ValueError, match=r"detection: 'v2' configurations are calibrated per "
                                         r"detector by the campaign"):
        calibrate_config(DiagnoserConfig(detection="v2"), [flight], 0.1)
