"""Benchmark: read + replay one flight hour of a 10 Hz log, per format (goal: < 10 s, 1 core).

The benchmark writes a synthetic 1 h flight (36,000 samples at 10 Hz, every topic at
10 Hz) as CSV, PX4 ULog, ArduPilot DataFlash and MAVLink tlog into a temporary folder,
then times ``read_log`` (format detection, parsing, causal resampling, report) and
``replay`` (the library Diagnoser on the table, with an injected step) separately, each the
best of ``--repeat`` runs, on one core.

    python benchmarks/bench_replay.py [--minutes 60] [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from airspeed_fdi.logs import read_log  # noqa: E402
from airspeed_fdi.logs.inject import FaultSpec  # noqa: E402
from airspeed_fdi.logs.replay import replay  # noqa: E402
from airspeed_fdi.logs.table import write_table_csv  # noqa: E402
from airspeed_fdi.logs.writers import write_dataflash, write_tlog, write_ulog  # noqa: E402
from airspeed_fdi.signals import TELEMETRY_NAMES  # noqa: E402
from airspeed_fdi.synthetic import synthetic_flight  # noqa: E402

WRITERS = {"csv": (write_table_csv, ".csv"), "ulog": (write_ulog, ".ulg"),
           "dataflash": (write_dataflash, ".bin"), "tlog": (write_tlog, ".tlog")}
GOAL_S = 10.0


def _best(fn, repeat: int) -> tuple[float, object]:
    best, value = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="flight length (default 60)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement (best)")
    ap.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # pin to one core
    duration = args.minutes * 60.0
    tr = synthetic_flight(duration=duration, seed=1)
    tel = {k: tr[k] for k in TELEMETRY_NAMES}
    fault = FaultSpec("step", duration * 0.75, amplitude=8.0)
    results = {"samples": len(tel["time"]), "minutes": args.minutes,
               "python": sys.version.split()[0], "machine": platform.machine(),
               "formats": {}}
    print(f"{len(tel['time'])} samples ({args.minutes:g} min at 10 Hz), best of "
          f"{args.repeat}, one core")
    print(f"{'format':<10} {'file MB':>8} {'read s':>8} {'replay s':>9} {'total s':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        replay_s = None
        for fmt, (writer, ext) in WRITERS.items():
            path = writer(Path(tmp) / f"flight{ext}", tel)
            read_s, log = _best(lambda p=path: read_log(p), args.repeat)
            if replay_s is None:  # the table is the same for every format
                replay_s, res = _best(lambda lg=log: replay(lg, None, fault), args.repeat)
                delay = res.summary["fault"]["delay_s"]
            total = read_s + replay_s
            size = path.stat().st_size / 1e6
            results["formats"][fmt] = {"file_mb": round(size, 2), "read_s": round(read_s, 3),
                                       "replay_s": round(replay_s, 3),
                                       "total_s": round(total, 3)}
            flag = "" if total < GOAL_S else "  (over the 10 s goal)"
            print(f"{fmt:<10} {size:8.1f} {read_s:8.2f} {replay_s:9.2f} {total:8.2f}{flag}")
            if fmt == "tlog":  # the message-by-message pymavlink decoder, for comparison
                slow_s, _ = _best(lambda p=path: read_log(p, tlog_engine="pymavlink"), 1)
                results["formats"]["tlog_pymavlink"] = {"read_s": round(slow_s, 3)}
                print(f"{'(tlog read with the pymavlink engine:':<28} {slow_s:.2f} s)")
    print(f"(replay detected the injected {fault.label} after "
          f"{'-' if delay is None else f'{delay:.1f}'} s)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
