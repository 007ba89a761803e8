"""Hostile logs: truncated, corrupt, empty, foreign, without airspeed, bad timestamps, wrong
units.  Each gives a warning or LogError that names the problem and the place in the file,
and whatever could be read is kept."""

import re

import numpy as np
import pytest

from airspeed_fdi.logs import LogError, read_log
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.logs.writers import write_dataflash, write_tlog, write_ulog
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

WRITERS = {"ulg": write_ulog, "bin": write_dataflash, "tlog": write_tlog,
           "csv": write_table_csv}


@pytest.fixture(scope="module")
def truth():
    tr = synthetic_flight(duration=60.0, seed=5, airspeed=20.0)
    return {k: tr[k] for k in TELEMETRY_NAMES}


@pytest.fixture(scope="module")
def good(truth, tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    return {ext: w(d / f"flight.{ext}", truth) for ext, w in WRITERS.items()}


@pytest.mark.parametrize("ext,message", [
    ("ulg", r"file ends inside a message at byte \d+ .*truncated"),
    ("bin", r"last \w+ record at byte \d+ is cut off \(truncated file\)"),
    ("tlog", r"file ends inside a message at byte \d+ \(truncated\)"),
    ("csv", r"cut\.csv:\d+: 1 row\(s\) with fewer than 10 fields dropped"),
])
def test_truncated_file_keeps_what_was_read(ext, message, good, tmp_path):
    data = good[ext].read_bytes()
    path = tmp_path / f"cut.{ext}"
    path.write_bytes(data[: len(data) // 2 + 7])
    log = read_log(path)
    assert any(re.search(message, w) for w in log.report.warnings), \
        log.report.warnings
    assert 25.0 < log.report.duration_s < 35.0  # about half the flight is kept
    assert np.isfinite(log.telemetry["v_pitot"][:-5]).all()


@pytest.mark.parametrize("ext,message", [
    ("ulg", r"corrupt data at byte \d+"),
    ("bin", r"\d+ byte\(s\) are not part of any record .*first at byte \d+"),
    ("tlog", r"1 corrupt chunk\(s\) \(bad CRC or framing\) skipped, first at byte \d+"),
    ("csv", r"flight\.csv:\d+: \d row\(s\) with fewer than 10 fields dropped"),
])
def test_corrupt_bytes_are_reported_and_skipped(ext, message, good, tmp_path):
    data = bytearray(good[ext].read_bytes())
    mid = len(data) // 3
    data[mid:mid + 50] = bytes(range(50))
    path = tmp_path / f"flight.{ext}"
    path.write_bytes(bytes(data))
    log = read_log(path)
    assert any(re.search(message, w) for w in log.report.warnings), \
        log.report.warnings
    assert log.report.duration_s == pytest.approx(59.9)
    # everything outside the damaged second is intact
    assert np.isfinite(log.telemetry["v_pitot"]).mean() > 0.97


def test_corrupt_far_future_timestamp_costs_one_sample(truth, tmp_path):
    path = write_dataflash(tmp_path / "stamp.bin", truth)
    data = bytearray(path.read_bytes())
    first_att = data.find(b"\xa3\x95\x98", 2000)  # an ATT record (type 152)
    data[first_att + 3:first_att + 11] = (2**62).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    log = read_log(path)
    info = log.report.signals["theta"]
    assert info.n_bad_time == 1
    assert info.n_samples == 599
    assert any("theta from ATT.Pitch: 1 sample(s) with bad timestamps" in w
               for w in log.report.warnings)


@pytest.mark.parametrize("content,name,message", [
    (b"", "empty.ulg", r"empty\.ulg: empty file"),
    (b"\x00\x01garbage-not-a-log" * 10, "junk.ulg", r"junk\.ulg: not a ULog file"),
    (b"\x00\x01garbage-not-a-log" * 10, "junk.dat", r"junk\.dat: unknown log format"),
    (b"ULog\x01\x12", "short.ulg", r"short\.ulg: not a ULog file"),
    (b"\xa3\x95\x80\x80", "short.bin", r"short\.bin: no usable samples"),
    (b"time,v_pitot\n", "header.csv", r"header\.csv: no data rows after the header"),
])
def test_unusable_files_raise_log_error_naming_the_file(content, name, message, tmp_path):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(LogError, match=message):
        read_log(path)


def test_missing_file_is_a_log_error(tmp_path):
    with pytest.raises(LogError, match="cannot read"):
        read_log(tmp_path / "nope.tlog")


@pytest.mark.parametrize("ext,hint", [("ulg", "airspeed, airspeed_validated"),
                                      ("bin", "ARSP, ARSP2"), ("tlog", "VFR_HUD"),
                                      ("csv", "no column mapped to v_pitot")])
def test_log_without_airspeed_is_an_error_with_the_rest_kept(ext, hint, truth, tmp_path):
    tel = {k: v for k, v in truth.items() if k != "v_pitot"}
    path = WRITERS[ext](tmp_path / f"noairspeed.{ext}", tel)
    with pytest.raises(LogError, match=f"no airspeed found .*{hint}") as err:
        read_log(path)
    partial = err.value.partial
    assert partial is not None
    assert np.isfinite(partial.telemetry["theta"]).all()
    np.testing.assert_allclose(partial.telemetry["theta"], truth["theta"], atol=1e-4)


def test_duplicated_and_backward_csv_times_are_dropped_with_line_numbers(truth, tmp_path):
    tel = {k: v.copy() for k, v in truth.items()}
    tel["time"][100] = tel["time"][99]  # duplicate
    tel["time"][200] = tel["time"][150]  # jumps back
    path = write_table_csv(tmp_path / "times.csv", tel)
    log = read_log(path)
    warning = next(w for w in log.report.warnings if "time not after" in w)
    # data rows start on line 2: row k is on line k + 2
    assert warning.startswith(f"{path}:102: 2 row(s) with a time not after the previous one "
                              "dropped (1 duplicated")
    assert len(log) == 600
    assert np.isfinite(log.telemetry["v_pitot"]).all()  # the hold covers the two holes


def test_out_of_order_dataflash_records_are_dropped_and_reported(truth, tmp_path):
    path = write_dataflash(tmp_path / "order.bin", truth)
    data = bytearray(path.read_bytes())
    # rewrite one ARSP record's TimeUS to an earlier time (out-of-order record)
    rec = [i for i in range(len(data)) if data[i:i + 3] == b"\xa3\x95\x96"][300]
    stamp = int.from_bytes(data[rec + 3:rec + 11], "little")
    data[rec + 3:rec + 11] = (stamp - 2_000_000).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    log = read_log(path)
    assert log.report.signals["v_pitot"].n_bad_time == 1
    assert any("v_pitot from ARSP.Airspeed: 1 sample(s) with bad timestamps dropped "
               "(0 duplicated, 1 non-increasing; first at sample 300" in w
               for w in log.report.warnings)


def test_airspeed_in_the_thousands_is_a_unit_error(truth, tmp_path):
    tel = dict(truth, v_pitot=truth["v_pitot"] * 100.0)  # cm/s logged as m/s
    path = write_table_csv(tmp_path / "cms.csv", tel)
    with pytest.raises(LogError, match=r"v_pitot from csv:v_pitot, first at sample 0 .* "
                                       r"outside the credible range \[-20, 150\] m/s "
                                       r"\(median 2\d\d\d\); wrong unit\? cm/s") as err:
        read_log(path)
    assert err.value.partial is not None
    # with the unit declared, it reads
    log = read_log(path, columns={**{k: k for k in TELEMETRY_NAMES}, "v_pitot": "v_pitot:cm/s"})
    np.testing.assert_allclose(log.telemetry["v_pitot"], truth["v_pitot"], rtol=1e-8)


def test_dataflash_airspeed_in_the_thousands_is_a_unit_error(truth, tmp_path):
    path = write_dataflash(tmp_path / "cms.bin", dict(truth, v_pitot=truth["v_pitot"] * 100))
    with pytest.raises(LogError, match=r"v_pitot from ARSP\.Airspeed.*median 2\d\d\d"):
        read_log(path)


def test_a_few_impossible_values_are_dropped_not_fatal(truth, tmp_path):
    v = truth["v_pitot"].copy()
    v[[10, 20, 30]] = 9999.0
    path = write_tlog(tmp_path / "spikes.tlog", dict(truth, v_pitot=v))
    log = read_log(path)
    assert log.report.signals["v_pitot"].n_implausible == 3
    assert any("v_pitot from VFR_HUD.airspeed, first at sample 10 (t=1.00 s): 3 value(s) "
               "outside [-20, 150] dropped" in w for w in log.report.warnings)
    assert np.isnan(log.telemetry["v_pitot"][[10, 20, 30]]).all()


def test_throttle_in_percent_is_a_unit_error(truth, tmp_path):
    path = write_table_csv(tmp_path / "pct.csv", dict(truth, throttle=truth["throttle"] * 100))
    with pytest.raises(LogError, match="throttle from csv:throttle.*percent instead of 0..1"):
        read_log(path)
