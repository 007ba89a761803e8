"""Benchmark: the log readers on many hostile files, and the cost of their bounds.

Part 1 (fuzz): for each format, ``--count`` hostile variants of a valid 2-minute log (random
bytes, a valid beginning followed by garbage, cuts spread over the file; seeded) are read
with ``read_log``.  Each must give a table or one LogError naming the file within 5 s; the
script reports the outcomes, the slowest and the median read time, and exits 1 on any
failure.

Part 2 (overhead, in-run baseline): pyulog reads the same valid 1-hour ULog from a plain
``io.BytesIO`` (the old path) and from the budgeted :class:`BoundedStream` (the new one),
alternately, ``--repeat`` times; the times are given as ranges.

    python benchmarks/bench_fuzz_readers.py [--count 1000] [--seed 0] [--repeat 5]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from airspeed_fdi.logs.bounds import BoundedStream
from airspeed_fdi.logs.fuzz import hostile_cases, read_case
from airspeed_fdi.logs.table import write_table_csv
from airspeed_fdi.logs.ulog import TOPICS
from airspeed_fdi.logs.writers import write_dataflash, write_tlog, write_ulog
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

WRITERS = {"ulg": write_ulog, "bin": write_dataflash, "tlog": write_tlog,
           "csv": write_table_csv}
LIMIT_S = 5.0


def fuzz(folder: Path, count: int, seed: int) -> bool:
    tr = synthetic_flight(duration=120.0, seed=3, airspeed=20.0)
    tel = {k: tr[k] for k in TELEMETRY_NAMES}
    ok = True
    print(f"fuzz: {count} hostile files per format (seed {seed}), limit {LIMIT_S:g} s each")
    for ext, writer in WRITERS.items():
        good = writer(folder / f"good.{ext}", tel).read_bytes()
        path = folder / f"hostile.{ext}"
        outcomes: Counter[str] = Counter()
        times, bad = [], []
        for case in hostile_cases(good, count, seed):
            out = read_case(path, case)
            times.append(out.seconds)
            named = out.result == "LogError" and str(path) in out.message \
                and "\n" not in out.message
            outcomes[out.result] += 1
            if not (out.result == "ok" or named) or out.seconds > LIMIT_S:
                bad.append(f"    {case.kind} ({case.how}): {out.result} "
                           f"{out.seconds:.2f} s {out.message[:160]}")
        ok &= not bad
        print(f"  {ext:<5} {len(good):>8} bytes: {dict(outcomes)}; read time median "
              f"{statistics.median(times) * 1e3:.1f} ms, max {max(times) * 1e3:.1f} ms; "
              f"{len(bad)} failures")
        print("\n".join(bad[:10]))
    return ok


def overhead(folder: Path, repeat: int) -> None:
    from pyulog import ULog

    tr = synthetic_flight(duration=3600.0, seed=4, airspeed=20.0)
    data = write_ulog(folder / "hour.ulg", {k: tr[k] for k in TELEMETRY_NAMES}).read_bytes()
    runs: dict[str, list[float]] = {"io.BytesIO (old)": [], "BoundedStream (new)": []}
    for _ in range(repeat):
        for name, make in (("io.BytesIO (old)", io.BytesIO),
                           ("BoundedStream (new)", BoundedStream)):
            start = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(make(data), message_name_filter_list=TOPICS)
            runs[name].append(time.perf_counter() - start)
    print(f"overhead: pyulog on a 1 h ULog ({len(data) / 1e6:.1f} MB), {repeat} alternating "
          "runs each")
    for name, t in runs.items():
        print(f"  {name:<20} {min(t):.3f} .. {max(t):.3f} s (median {statistics.median(t):.3f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ok = fuzz(Path(tmp), args.count, args.seed)
        overhead(Path(tmp), args.repeat)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
