"""The one CSV writer: float64 round trip bit for bit, and every writer of the project uses it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.csvio import CsvRowWriter, cell, read_csv, write_csv

REFERENCE = Path(__file__).resolve().parent / "reference"


def _hard_floats() -> np.ndarray:
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**63 - 1, size=2000, dtype=np.int64)
    x = bits.view(np.float64)  # every exponent, most of them huge or tiny
    x = x[np.isfinite(x)]
    special = [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 0.1,
               1 / 3, 2 / 3, 49.1 + 1e-14, -1e-300, np.nextafter(1.0, 2.0), np.nan, np.inf,
               -np.inf]
    return np.concatenate([x, special, rng.normal(size=2000) * 10.0 ** rng.integers(-20, 20,
                                                                                   2000)])


def test_float64_round_trips_exactly(tmp_path):
    x = _hard_floats()
    n = x.size
    cols = {"time": 0.1 * np.arange(n), "x": x, "flag": np.arange(n) % 3 == 0,
            "code": np.arange(n, dtype=np.int64) - 5}
    back = read_csv(write_csv(tmp_path / "a.csv", cols))
    assert list(back) == ["time", "x", "flag", "code"]
    for name in ("time", "x"):  # bit for bit, NaN included, -0.0 kept
        assert back[name].tobytes() == cols[name].astype(np.float64).tobytes(), name
    np.testing.assert_array_equal(back["flag"], cols["flag"].astype(float))
    np.testing.assert_array_equal(back["code"], cols["code"].astype(float))
    rows = (tmp_path / "a.csv").read_text().splitlines()
    assert rows[1].endswith(",1,-5") and rows[2].endswith(",0,-4")  # Booleans as 0/1


def test_row_writer_writes_what_write_csv_writes(tmp_path):
    x = _hard_floats()[:300]
    flag = np.arange(x.size) % 2 == 0
    cols = {"time": 0.1 * np.arange(x.size), "x": x, "flag": flag}
    write_csv(tmp_path / "whole.csv", cols, comment="c")
    with CsvRowWriter(tmp_path / "rows.csv", list(cols), comment="c") as w:
        for row in zip(*(cols[k].tolist() for k in cols), strict=True):
            w.write_row(row)
        with pytest.raises(ValueError, match=r"rows\.csv: a row of 1 values for 3 columns"):
            w.write_row([1.0])
    assert (tmp_path / "rows.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert [cell(True), cell(np.int64(3)), cell(np.float32(0.5))] == [1, 3, "0.5"]


def test_time_goes_first_and_comments_come_before_the_header(tmp_path):
    path = write_csv(tmp_path / "b.csv", {"v": np.array([1.5]), "time": np.array([0.0])},
                     comment="made by a test\nsecond line")
    assert path.read_text().splitlines()[:3] == ["# made by a test", "# second line", "time,v"]
    assert read_csv(path)["v"].tolist() == [1.5]


def test_bad_columns_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match=r"c\.csv: CSV columns have different lengths: "
                                         r"time 2, v 1"):
        write_csv(tmp_path / "c.csv", {"time": np.zeros(2), "v": np.zeros(1)})
    with pytest.raises(ValueError, match=r"CSV column 'v' must be 1-D"):
        write_csv(tmp_path / "c.csv", {"v": np.zeros((2, 2))})
    (tmp_path / "d.csv").write_text("time,v\n0,abc\n")
    with pytest.raises(ValueError, match=r"d\.csv: data row 1: a field is not a number"):
        read_csv(tmp_path / "d.csv")


def test_every_writer_of_the_project_keeps_full_precision(tmp_path):
    from airspeed_fdi.check import write_csv as check_write
    from airspeed_fdi.cosim.master import CoSimResult
    from airspeed_fdi.logs.table import write_table_csv
    from airspeed_fdi.plant import load_scenario, simulate_flight
    from airspeed_fdi.plant.scenario import SCENARIOS_DIR

    x = _hard_floats()[:500]
    cols = {"time": 0.1 * np.arange(x.size), "v_pitot": x}
    for name, writer in (("check", check_write), ("table", write_table_csv)):
        back = read_csv(writer(tmp_path / f"{name}.csv", cols))
        assert back["v_pitot"].tobytes() == x.tobytes(), name
    result = CoSimResult(time=cols["time"], outputs={"diagnoser": {"r1": x}}, step_size=0.1)
    assert read_csv(result.to_csv(tmp_path / "m.csv"))["r1"].tobytes() == x.tobytes()
    flight = simulate_flight(load_scenario(SCENARIOS_DIR / "fault_free.toml").with_overrides(
        {"duration_s": 3.0}))
    tel_path, truth_path = flight.to_csv(tmp_path / "flight")
    for path, table in ((tel_path, flight.telemetry), (truth_path, flight.truth)):
        back = read_csv(path)
        for k, v in table.items():
            assert back[k].tobytes() == np.asarray(v, dtype=np.float64).tobytes(), k


@pytest.mark.parametrize("name", ["pitot_step_in.csv", "pitot_step_ref.csv"])
def test_committed_references_still_read(name):
    """The reference traces (inputs at 10 digits, references at repr) read as before."""
    from airspeed_fdi.check import read_csv as check_read

    new, old = read_csv(REFERENCE / name), check_read(REFERENCE / name)
    assert list(new) == list(old) and new["time"].size > 100
    for k in new:
        np.testing.assert_array_equal(new[k], old[k])
