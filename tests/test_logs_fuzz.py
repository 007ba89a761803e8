"""Fuzzing the log readers: random bytes, a valid header followed by garbage, and cuts at
offsets over the whole file.  Each file gives a table or one LogError naming the file,
within 5 s (it used to hang in pyulog, or raise a bare UnicodeDecodeError)."""

from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.logs import LogError, read_log
from airspeed_fdi.logs.bounds import BoundedStream, BudgetExceeded, ReadLimits
from airspeed_fdi.logs.fuzz import hostile_cases, read_case
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.logs.writers import write_dataflash, write_tlog, write_ulog
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

WRITERS = {"ulg": write_ulog, "bin": write_dataflash, "tlog": write_tlog,
           "csv": write_table_csv}
TIME_LIMIT_S = 5.0


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, bytes]:
    tr = synthetic_flight(duration=30.0, seed=3, airspeed=20.0)
    tel = {k: tr[k] for k in TELEMETRY_NAMES}
    d = tmp_path_factory.mktemp("fuzz_good")
    return {ext: w(d / f"good.{ext}", tel).read_bytes() for ext, w in WRITERS.items()}


def _fuzz(ext: str, data: bytes, n: int, seed: int, tmp_path: Path) -> None:
    path = tmp_path / f"hostile.{ext}"
    failures = []
    for case in hostile_cases(data, n, seed):
        out = read_case(path, case)
        ok = out.result == "ok" or (out.result == "LogError" and str(path) in out.message
                                     and "\n" not in out.message)
        if not ok or out.seconds > TIME_LIMIT_S:
            failures.append(f"{case.kind} ({case.how}): {out.result} after "
                            f"{out.seconds:.2f} s: {out.message[:200]}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("ext", list(WRITERS))
def test_hostile_files_give_a_table_or_one_error_naming_the_file(ext, good, tmp_path):
    _fuzz(ext, good[ext], n=36, seed=12, tmp_path=tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("ext", list(WRITERS))
def test_many_hostile_files(ext, good, tmp_path):
    _fuzz(ext, good[ext], n=300, seed=1200, tmp_path=tmp_path)


def test_ulog_header_then_garbage_is_an_error_not_a_hang(good, tmp_path):
    """The case of the issue: pyulog's definitions parser seeks back further than it read
    at a message cut by the end of the file, and looped forever."""
    rng = np.random.default_rng(5)
    path = tmp_path / "garbage.ulg"
    path.write_bytes(good["ulg"][:16] + rng.bytes(5000))
    with pytest.raises(LogError, match=r"garbage\.ulg: cannot parse ULog: corrupt data at "
                                       r"byte 16 .*pyulog made no progress near byte \d+"):
        read_log(path)


def test_random_bytes_with_a_log_extension_name_the_file(tmp_path):
    rng = np.random.default_rng(6)
    for ext in ("ulg", "bin", "tlog", "csv"):
        path = tmp_path / f"random.{ext}"
        path.write_bytes(b"\xe5" + rng.bytes(3000))
        with pytest.raises(LogError, match=rf"random\.{ext}(:\d+)?: "):
            read_log(path)


def test_non_utf8_text_detection_does_not_raise(tmp_path):
    path = tmp_path / "latin1.csv"
    path.write_bytes("time,v_pitot\n0,20\n0.1,20\n# caf\xe9\n".encode("latin-1"))
    assert len(read_log(path, nprop_fallback=False)) == 2


def test_file_larger_than_the_limit_is_refused_before_reading(good, tmp_path):
    path = tmp_path / "big.tlog"
    path.write_bytes(good["tlog"])
    with pytest.raises(LogError, match=r"big\.tlog: \d+ bytes is larger than the reader's "
                                       r"limit of 1000 bytes"):
        read_log(path, limits=ReadLimits(max_bytes=1000))


def test_time_limit_stops_a_slow_parse(good, tmp_path):
    data = bytearray(good["tlog"])
    data[2000:2050] = bytes(50)  # corrupt chunk: the scanner checks the deadline there
    path = tmp_path / "slow.tlog"
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"slow\.tlog: cannot read tlog: gave up after the "
                                       r"time limit of 1e-09 s"):
        read_log(path, limits=ReadLimits(time_limit_s=1e-9))


def test_bounded_stream_counts_backward_seeks():
    stream = BoundedStream(b"x" * 100, ReadLimits(reread_factor=0.0))
    stream.read(100)
    stream.seek(0)  # 100 bytes given back: within the 1 MiB floor
    assert stream.reread == 100
    stream.budget = 150
    stream.read(100)
    with pytest.raises(BudgetExceeded, match="made no progress near byte 100"):
        stream.seek(-60, 1)


def test_corrupt_timestamp_span_is_an_error_not_out_of_memory(tmp_path):
    path = tmp_path / "span.csv"
    path.write_text("time,v_pitot\n0,20\n0.1,20\n1e12,20\n")
    with pytest.raises(LogError, match=r"span\.csv: v_pitot span 1e\+12 s of log time"):
        read_log(path, nprop_fallback=False)


@pytest.mark.parametrize("fast_index", ["1", "0"])
def test_dataflash_format_of_length_zero_does_not_stall_the_indexer(fast_index, tmp_path,
                                                                    monkeypatch):
    """pymavlink's pure-Python indexer advances by the FMT record's length: 0 never ends."""
    import struct

    from airspeed_fdi.logs.writers import _df_fmt

    monkeypatch.setenv("PYMAVLINK_FAST_INDEX", fast_index)
    data = _df_fmt(0x80, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    data += b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", 0x96, 0, b"ARSP", b"Qf",
                                           b"TimeUS,Airspeed")
    data += (b"\xa3\x95\x96" + struct.pack("<Qf", 1000, 20.0)) * 50
    path = tmp_path / "zero.bin"
    path.write_bytes(data)
    with pytest.raises(LogError, match=r"zero\.bin: no usable samples"):
        read_log(path)
