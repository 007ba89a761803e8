"""CSV logs with a column mapping: names, units (knots, deg, rpm, %, ms), scale/offset."""

import math

import numpy as np
import pytest

from airspeed_fdi.logs import LogError, read_log
from airspeed_fdi.logs.csvlog import Column, load_mapping, parse_mapping
from airspeed_fdi.logs.units import KNOT_M_S, unit_scale

HEADER = "t_ms,ias_kt,gs_kmh,course_deg,pitch_deg,rpm,thr_pct,alt_ft,fix\n"


def _foreign_csv(path, n=50):
    """A CSV in an autopilot's own units; returns the SI truth."""
    t = np.arange(n) * 0.1
    v = 20.0 + np.sin(t)
    rows = [HEADER]
    for k in range(n):
        rows.append(f"{t[k] * 1000:.0f},{v[k] / KNOT_M_S:.6f},{v[k] * 3.6:.6f},"
                    f"{(30 + k) % 360},{2.0:.1f},{6000 + k},{40 + k * 0.1:.2f},"
                    f"{1000 + k},{1 if k < 40 else 0}\n")
    path.write_text("".join(rows))
    return t, v


MAPPING = {"time": "t_ms:ms", "v_pitot": "ias_kt:knots", "v_gps": "gs_kmh:km/h",
           "psi_gps": "course_deg:deg", "theta": "pitch_deg:deg", "n_prop": "rpm:rpm",
           "throttle": "thr_pct:%", "h_p": "alt_ft:ft", "gps_valid": "fix"}


def test_mapping_converts_every_unit_to_si(tmp_path):
    t, v = _foreign_csv(tmp_path / "foreign.csv")
    log = read_log(tmp_path / "foreign.csv", columns=MAPPING)
    tel = log.telemetry
    np.testing.assert_allclose(tel["time"], t, atol=1e-9)
    np.testing.assert_allclose(tel["v_pitot"], v, rtol=1e-6)
    np.testing.assert_allclose(tel["v_gps"], v, rtol=1e-6)
    k = np.arange(50)
    course_err = np.angle(np.exp(1j * (tel["psi_gps"] - np.radians((30 + k) % 360))))
    np.testing.assert_allclose(course_err, 0.0, atol=1e-12)
    assert np.all(np.abs(tel["psi_gps"]) <= math.pi)
    np.testing.assert_allclose(tel["theta"], math.radians(2.0), rtol=1e-12)
    np.testing.assert_allclose(tel["n_prop"], (6000 + k) / 60.0, rtol=1e-12)
    np.testing.assert_allclose(tel["throttle"], (40 + k * 0.1) / 100.0, rtol=1e-9)
    np.testing.assert_allclose(tel["h_p"], (1000 + k) * 0.3048, rtol=1e-12)
    np.testing.assert_array_equal(tel["gps_valid"], k < 40)
    assert log.report.signals["v_pitot"].source == "csv:ias_kt [knots]"


def test_mapping_from_toml_with_scale_and_offset(tmp_path):
    _foreign_csv(tmp_path / "foreign.csv")
    (tmp_path / "map.toml").write_text(
        '[columns]\ntime = "t_ms:ms"\nv_pitot = "ias_kt:knots"\ngps_valid = "fix"\n'
        'v_gps = { column = "gs_kmh", unit = "km/h" }\npsi_gps = "course_deg:deg"\n'
        'theta = "pitch_deg:deg"\nh_p = { column = "alt_ft", scale = 0.3048, offset = 100 }\n'
        'n_prop = "rpm:rpm"\n')
    mapping = load_mapping(tmp_path / "map.toml")
    assert mapping["h_p"] == Column("alt_ft", 0.3048, 100.0, "m")
    log = read_log(tmp_path / "foreign.csv", columns=mapping)
    assert log.telemetry["h_p"][0] == pytest.approx(1000 * 0.3048 + 100)


@pytest.mark.parametrize("mapping,message", [
    ({"v_pitot": "a:deg"}, r"unit 'deg' measures angle, but v_pitot is a speed"),
    ({"v_pitot": "a:furlongs"}, r"unknown unit 'furlongs' for v_pitot"),
    ({"airspeed": "a"}, r"'airspeed' is not a telemetry signal"),
    ({"v_pitot": {"col": "a"}}, r"v_pitot needs 'column'"),
    ({"v_pitot": 3}, r"expected 'column\[:unit\]' or a table"),
])
def test_bad_mappings_name_the_entry(mapping, message):
    with pytest.raises(ValueError, match=message):
        parse_mapping(mapping)


def test_unknown_column_names_the_header(tmp_path):
    _foreign_csv(tmp_path / "foreign.csv")
    with pytest.raises(LogError, match=r"foreign\.csv:1: column\(s\) not in the header: "
                                       r"v_pitot -> 'airspeed' \(header has: t_ms, ias_kt"):
        read_log(tmp_path / "foreign.csv", columns={"time": "t_ms:ms", "v_pitot": "airspeed"})


def test_no_time_column_is_an_error(tmp_path):
    _foreign_csv(tmp_path / "foreign.csv")
    with pytest.raises(LogError, match="no time column"):
        read_log(tmp_path / "foreign.csv", columns={"v_pitot": "ias_kt:knots"})


def test_cells_that_are_not_numbers_are_reported_by_line(tmp_path):
    path = tmp_path / "cells.csv"
    lines = ["# a comment line\n", "time,v_pitot,v_gps\n"]
    lines += [f"{k * 0.1:.1f},{20 + k * 0.01},{'n/a' if k in (7, 9) else 21}\n"
              for k in range(30)]
    path.write_text("".join(lines))
    log = read_log(path)
    assert any(w.startswith(f"{path}:10: column 'v_gps': 2 cell(s) not a number "
                            "(first 'n/a') read as missing") for w in log.report.warnings)
    # a missing cell is no sample: the previous value is held
    assert log.telemetry["v_gps"][7] == 21.0
    assert log.report.signals["v_gps"].n_samples == 28


def test_unit_scale_table():
    assert unit_scale("n_prop", "rpm") == (pytest.approx(1 / 60), 0.0)
    assert unit_scale("throttle", "pwm") == (pytest.approx(1e-3), -1.0)
    assert unit_scale("v_pitot", "KNOTS")[0] == pytest.approx(0.514444, rel=1e-6)
