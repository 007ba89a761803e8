"""All four log formats read into the same telemetry table (writers in airspeed_fdi.logs.writers
produce minimal valid files in each format's own units and encodings)."""

import math

import numpy as np
import pytest

from airspeed_fdi.logs import detect_format, read_log
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.logs.tlog import read_tlog
from airspeed_fdi.logs.writers import write_dataflash, write_tlog, write_ulog
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

WRITERS = {"ulog": (write_ulog, ".ulg"), "dataflash": (write_dataflash, ".bin"),
           "tlog": (write_tlog, ".tlog"), "csv": (write_table_csv, ".csv")}
#: worst error each format's encoding allows (float32, centi-degrees, cm/s, percent, ...)
TOL = {"v_pitot": 1e-5, "v_gps": 0.006, "psi_gps": 1e-4, "theta": 1e-4, "n_prop": 1e-4,
       "alpha": 1e-6, "h_p": 0.02, "throttle": 0.006}


def _table(duration=60.0, seed=3, **kw):
    tr = synthetic_flight(duration=duration, seed=seed, airspeed=20.0, **kw)
    return {k: tr[k] for k in TELEMETRY_NAMES}


@pytest.fixture(scope="module")
def truth():
    return _table()


@pytest.fixture(scope="module")
def files(truth, tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    return {fmt: writer(d / f"flight{ext}", truth) for fmt, (writer, ext) in WRITERS.items()}


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_each_format_reads_back_the_table(fmt, files, truth):
    log = read_log(files[fmt])
    assert log.report.format == fmt
    tel = log.telemetry
    assert list(tel) == list(TELEMETRY_NAMES)
    np.testing.assert_allclose(tel["time"], np.arange(len(truth["time"])) * 0.1, atol=1e-9)
    for name, tol in TOL.items():
        err = np.abs(np.asarray(tel[name]) - truth[name])
        if name == "psi_gps":
            err = np.abs(np.angle(np.exp(1j * err)))
        assert np.nanmax(err) <= tol, (fmt, name, np.nanmax(err))
        assert np.isfinite(tel[name]).all(), (fmt, name)
    np.testing.assert_array_equal(tel["gps_valid"], truth["gps_valid"])
    assert log.report.alpha_logged
    assert not log.report.nprop_from_throttle
    assert log.report.warnings == []


def test_all_formats_give_the_same_table(files):
    tables = {fmt: read_log(p).telemetry for fmt, p in files.items()}
    ref = tables.pop("csv")
    for fmt, tel in tables.items():
        for name, tol in TOL.items():
            err = np.abs(tel[name] - ref[name])
            if name == "psi_gps":
                err = np.abs(np.angle(np.exp(1j * err)))
            assert np.max(err) <= 2 * tol, (fmt, name)


@pytest.mark.parametrize("fmt,source", [
    ("ulog", {"v_pitot": "airspeed.true_airspeed_m_s", "theta": "vehicle_attitude.q -> pitch",
              "n_prop": "rpm.indicated_frequency_rpm", "h_p": "vehicle_air_data.baro_alt_meter",
              "throttle": "actuator_controls_0.control[3]"}),
    ("dataflash", {"v_pitot": "ARSP.Airspeed", "psi_gps": "GPS.GCrs", "theta": "ATT.Pitch",
                   "n_prop": "RPM.rpm1", "h_p": "BARO.Press", "throttle": "CTUN.ThO"}),
    ("tlog", {"v_pitot": "VFR_HUD.airspeed", "v_gps": "GPS_RAW_INT.vel",
              "theta": "ATTITUDE.pitch", "n_prop": "RPM.rpm1",
              "h_p": "SCALED_PRESSURE.press_abs", "alpha": "AOA_SSA.AOA"}),
])
def test_report_names_the_topic_behind_each_signal(fmt, source, files):
    report = read_log(files[fmt]).report
    for name, src in source.items():
        assert report.signals[name].source == src
        assert report.signals[name].rate_hz == pytest.approx(10.0)
    text = report.text()
    assert f"v_pitot   <- {source['v_pitot']}" in text


def test_format_is_detected_from_content_not_extension(files, tmp_path):
    assert detect_format(files["ulog"]) == ("ulog", None)
    renamed = tmp_path / "flight.csv"
    renamed.write_bytes(files["dataflash"].read_bytes())
    fmt, warning = detect_format(renamed)
    assert fmt == "dataflash"
    assert "extension '.csv' says csv but the content is dataflash" in warning
    log = read_log(renamed)
    assert log.report.format == "dataflash"
    assert any("content is dataflash" in w for w in log.report.warnings)


def test_tlog_fast_engine_agrees_with_pymavlink(files):
    fast, slow = read_tlog(files["tlog"]), read_tlog(files["tlog"], engine="pymavlink")
    assert set(fast.streams) == set(slow.streams)
    for name, s in slow.streams.items():
        np.testing.assert_array_equal(fast.streams[name].t, s.t)
        np.testing.assert_array_equal(fast.streams[name].x, s.x)
    assert fast.topics["VFR_HUD"] == slow.topics["VFR_HUD"] == 600


def test_mavlink1_tlog_reads_the_same(truth, tmp_path):
    v1 = read_log(write_tlog(tmp_path / "v1.tlog", truth, mavlink_version=1))
    assert v1.report.warnings == []
    assert not v1.report.alpha_logged  # AOA_SSA (id 11020) does not fit MAVLink 1
    v2 = read_log(write_tlog(tmp_path / "v2.tlog", truth))
    for name in set(TELEMETRY_NAMES) - {"alpha"}:
        np.testing.assert_array_equal(v1.telemetry[name], v2.telemetry[name], err_msg=name)


def test_slow_topics_are_held_and_reported_at_their_own_rate(truth, tmp_path):
    path = write_ulog(tmp_path / "rates.ulg", truth,
                      rates={"vehicle_gps_position": 2.0, "vehicle_air_data": 1.0})
    log = read_log(path)
    assert log.report.signals["v_gps"].rate_hz == pytest.approx(2.0)
    assert log.report.signals["h_p"].rate_hz == pytest.approx(1.0)
    # 1 Hz with the default 2 s hold: always valid; the value is the one logged at the
    # last full second (zero-order hold, never the next one)
    tel = log.telemetry
    k = np.arange(len(tel["time"]))
    np.testing.assert_allclose(tel["h_p"], truth["h_p"][(k // 10) * 10], atol=0.02)
    assert tel["gps_valid"].all()


def test_gps_dropout_clears_gps_valid_and_is_reported(truth, tmp_path):
    t_table = truth["time"] - truth["time"][0]  # the table's time 0 is the first sample
    keep = (t_table < 20.0) | (t_table >= 25.0)  # 5 s without GPS messages
    gps = {k: np.where(keep, truth[k], np.nan) for k in ("v_gps", "psi_gps")}
    path = write_table_csv(tmp_path / "dropout.csv", {**truth, **gps})
    log = read_log(path)
    valid, t = log.telemetry["gps_valid"], log.telemetry["time"]
    hold = log.report.signals["v_gps"].hold_limit_s
    last = 19.9  # last GPS sample before the dropout
    assert valid[(t <= last + hold) | (t >= 25.0 - 1e-6)].all()
    assert not valid[(t > last + hold + 1e-6) & (t < 25.0 - 1e-6)].any()
    # the held GPS values stay finite (the diagnoser runs R2 alone meanwhile)
    assert np.isfinite(log.telemetry["v_gps"]).all()
    gaps = log.report.signals["v_gps"].gaps
    assert len(gaps) == 1
    np.testing.assert_allclose(gaps[0], (last + hold, 25.0 - last - hold), atol=1e-3)
    assert any("v_gps" in w and "gps_valid false" in w for w in log.report.warnings)


def test_missing_alpha_is_zero_and_flagged(truth, tmp_path):
    tel = {k: v for k, v in truth.items() if k != "alpha"}
    log = read_log(write_dataflash(tmp_path / "noaoa.bin", tel))
    assert not log.report.alpha_logged
    np.testing.assert_array_equal(log.telemetry["alpha"], 0.0)
    assert "alpha not logged, set to 0" in log.report.text()


def test_to_csv_round_trip_keeps_the_table(files, tmp_path):
    log = read_log(files["tlog"])
    path = log.to_csv(tmp_path / "table.csv", comment="converted from a tlog")
    assert path.read_text().startswith("# converted from a tlog\ntime,v_pitot,")
    back = read_log(path)
    for name in TELEMETRY_NAMES:
        np.testing.assert_allclose(back.telemetry[name].astype(float),
                                   log.telemetry[name].astype(float), rtol=1e-8, atol=1e-8)


def test_rate_option_resamples_to_another_grid(files):
    log = read_log(files["ulog"], rate_hz=4.0)
    assert log.dt == pytest.approx(0.25)
    assert len(log) == math.floor(59.9 * 4) + 1
