"""Benchmark: the live monitor's added latency per message and the largest rate it keeps up
with, against bare pymavlink parsing in the same run (goal: < 1 ms added per message).

1. In process, per message: the datagrams of a synthetic tlog (``--minutes`` of flight,
   about 14.6 messages per 0.1 s: VFR_HUD, GPS_RAW_INT, ATTITUDE, RPM, SERVO_OUTPUT_RAW,
   SCALED_PRESSURE, AOA_SSA at 10 Hz, HEARTBEAT at 1 Hz) are parsed by pymavlink alone
   (baseline), then parsed and handled by the monitor (live resampling, diagnoser step on
   each final row, CSV row written and flushed).  Each message is timed from its bytes to
   its end of processing; the added latency is monitor minus baseline, for all messages
   and for those that complete a row (they pay for the diagnoser step).  The work per
   message is the same in every repeat (a fresh monitor each time), so the per-message
   minimum over the repeats is also given: it removes the preemptions of a shared machine
   (a plain 10 us loop measured beside it shows how often they hit).
2. Over loopback UDP, sustained rate: a sender paces the datagrams at R messages/s for
   ``--seconds``; the receiver (the monitor, ``airspeed-fdi monitor --no-ui``, or a bare
   pymavlink receiver as the baseline) runs in its own process; a rate is sustained when
   every message arrives.  On a shared machine the largest sustained rate is noisy.

    python benchmarks/bench_monitor.py [--minutes 10] [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ["MAVLINK20"] = "1"

import numpy as np  # noqa: E402

from airspeed_fdi.logs.writers import write_tlog  # noqa: E402
from airspeed_fdi.signals import TELEMETRY_NAMES  # noqa: E402
from airspeed_fdi.synthetic import synthetic_flight  # noqa: E402

GOAL_US = 1000.0
RATES = (2_000, 5_000, 10_000, 20_000, 40_000)

BARE_RECEIVER = """
import os, sys, time
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
conn = mavutil.mavlink_connection("udpin:127.0.0.1:0")
print(conn.port.getsockname()[1], flush=True)
n, last = 0, None
while True:
    if conn.select(0.2):
        while (m := conn.recv_msg()) is not None:
            if m.get_type() != "BAD_DATA":
                n += 1
            last = time.time()
    if last is not None and time.time() - last > 1.0:
        break
print(n, flush=True)
"""


def _datagrams(minutes: float, folder: Path) -> list[bytes]:
    from pymavlink import mavutil

    tr = synthetic_flight(duration=60.0 * minutes, seed=1, airspeed=20.0)
    path = write_tlog(folder / "bench.tlog", {k: tr[k] for k in TELEMETRY_NAMES})
    conn = mavutil.mavlink_connection(str(path))
    out = []
    while (m := conn.recv_msg()) is not None:
        out.append(bytes(m.get_msgbuf()))
    conn.close()
    return out


def _parser():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    return mav


def _time_baseline(datagrams: list[bytes]) -> np.ndarray:
    mav, clock = _parser(), time.perf_counter
    dt = np.empty(len(datagrams))
    for i, buf in enumerate(datagrams):
        t = clock()
        mav.parse_buffer(buf)
        dt[i] = clock() - t
    return dt


def _time_monitor(datagrams: list[bytes], folder: Path) -> tuple[np.ndarray, np.ndarray]:
    from airspeed_fdi.monitor import Link, Monitor

    mon = Monitor(Link("udpin:127.0.0.1:0"), log_path=folder / "bench_monitor.csv")
    mav, clock = _parser(), time.perf_counter
    dt = np.empty(len(datagrams))
    made_row = np.zeros(len(datagrams), dtype=bool)
    for i, buf in enumerate(datagrams):
        t = clock()
        rows = mon.n_rows
        for m in mav.parse_buffer(buf) or ():
            mon.handle(m)
        dt[i] = clock() - t
        made_row[i] = mon.n_rows > rows
    mon.close()
    return dt, made_row


def _span(runs: list[dict], key: str, stat: str) -> str:
    values = [r[key][stat] for r in runs]
    return f"{min(values):.1f}-{max(values):.1f}"


def _noise_probe(n: int = 20_000) -> dict[str, float]:
    """How often a ~10 us pure-Python loop is preempted for > 1 ms on this machine now."""
    clock, dt = time.perf_counter, np.empty(n)
    for i in range(n):
        t = clock()
        s = 0.0
        for j in range(300):
            s += j * 0.5
        dt[i] = clock() - t
    us = 1e6 * dt
    return {"median_us": float(np.median(us)), "max_us": float(us.max()),
            "over_1ms_per_10k": float(1e4 * np.mean(us > 1000.0))}


def _stats(x_s: np.ndarray) -> dict[str, float]:
    us = 1e6 * x_s
    return {"mean": float(us.mean()), "median": float(np.median(us)),
            "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def _send(port: int, datagrams: list[bytes], rate: float, seconds: float) -> int:
    n_total = int(rate * seconds)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.perf_counter()
    sent, i = 0, 0
    try:
        while sent < n_total:
            due = int((time.perf_counter() - t0) * rate) + 1
            while sent < min(due, n_total):
                sock.sendto(datagrams[i % len(datagrams)], ("127.0.0.1", port))
                sent += 1
                i += 1
            time.sleep(0.0005)
    finally:
        sock.close()
    return sent


def _udp_run(kind: str, datagrams: list[bytes], rate: float, seconds: float,
             folder: Path) -> tuple[int, int]:
    """(sent, received) at ``rate`` msg/s by the monitor or the bare receiver."""
    if kind == "bare":
        proc = subprocess.Popen([sys.executable, "-c", BARE_RECEIVER], stdout=subprocess.PIPE,
                                text=True)
        port = int(proc.stdout.readline())
    else:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        log = folder / f"udp_{rate}.csv"
        proc = subprocess.Popen([sys.executable, "-m", "airspeed_fdi", "monitor",
                                 f"udpin:127.0.0.1:{port}", "--no-ui", "--max-idle", "1",
                                 "--duration", str(seconds + 60), "--log", str(log)],
                                stdout=subprocess.PIPE, text=True)
        while "monitoring" not in proc.stdout.readline():
            pass
    n_msgs = sum(1 for d in datagrams if d)  # one message per datagram
    sent = _send(port, datagrams, rate, seconds)
    out, _ = proc.communicate(timeout=seconds + 120)
    if kind == "bare":
        received = int(out.strip().splitlines()[-1])
    else:
        summary = json.loads((folder / f"udp_{rate}_summary.json").read_text())
        received = summary["counts"]["messages"] + summary["counts"]["before_lock"]
    assert n_msgs
    return sent, received


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="flight minutes streamed")
    ap.add_argument("--repeat", type=int, default=3, help="repeats of each measurement")
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per UDP rate")
    ap.add_argument("--rates", type=str, default=",".join(map(str, RATES)),
                    help="UDP rates to try [messages/s]")
    ap.add_argument("--no-udp", action="store_true", help="skip the UDP rate part")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    result: dict = {"python": platform.python_version(), "machine": platform.machine(),
                    "minutes": args.minutes, "repeat": args.repeat}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        datagrams = _datagrams(args.minutes, folder)
        print(f"{len(datagrams)} messages ({args.minutes:g} min of flight), "
              f"{args.repeat} repeats")
        runs, bases, mons = [], [], []
        for r in range(args.repeat):
            base = _time_baseline(datagrams)
            mon, made_row = _time_monitor(datagrams, folder)
            added = mon - base
            run = {"baseline_us": _stats(base), "monitor_us": _stats(mon),
                   "added_us": _stats(added), "added_row_us": _stats(added[made_row]),
                   "baseline_rate_msg_s": len(base) / base.sum(),
                   "monitor_rate_msg_s": len(mon) / mon.sum()}
            runs.append(run)
            print(f"  run {r + 1}: per message pymavlink {run['baseline_us']['mean']:.1f} us, "
                  f"monitor {run['monitor_us']['mean']:.1f} us; added median "
                  f"{run['added_us']['median']:.1f}, p99 {run['added_us']['p99']:.1f}, max "
                  f"{run['added_us']['max']:.0f} us; row-completing messages: median "
                  f"{run['added_row_us']['median']:.1f}, p99 {run['added_row_us']['p99']:.1f}"
                  f" us; in-process rate {run['monitor_rate_msg_s']:.0f} msg/s (pymavlink "
                  f"alone {run['baseline_rate_msg_s']:.0f})")
            bases.append(base)
            mons.append(mon)
        result["in_process"] = runs
        print(f"  over runs: added median {_span(runs, 'added_us', 'median')} us, p99 "
              f"{_span(runs, 'added_us', 'p99')} us; row-completing median "
              f"{_span(runs, 'added_row_us', 'median')} us, p99 "
              f"{_span(runs, 'added_row_us', 'p99')} us")
        base_min, mon_min = np.min(bases, axis=0), np.min(mons, axis=0)
        added_min = mon_min - base_min
        best = {"baseline_us": _stats(base_min), "monitor_us": _stats(mon_min),
                "added_us": _stats(added_min), "added_row_us": _stats(added_min[made_row])}
        result["min_over_repeats"] = best
        probe = _noise_probe()
        result["noise_probe"] = probe
        worst = best["added_row_us"]["p99"]
        print(f"  per-message minimum over the {args.repeat} runs: added median "
              f"{best['added_us']['median']:.1f} us, p99 {best['added_us']['p99']:.1f} us, "
              f"max {best['added_us']['max']:.0f} us; row-completing median "
              f"{best['added_row_us']['median']:.1f} us, p99 {worst:.1f} us, max "
              f"{best['added_row_us']['max']:.0f} us (goal < {GOAL_US:.0f} us: "
              f"{'met' if worst < GOAL_US else 'NOT met'})")
        print(f"  machine noise: a 10 us loop took > 1 ms in {probe['over_1ms_per_10k']:.1f} "
              f"of 10,000 calls (max {probe['max_us']:.0f} us)")
        if not args.no_udp:
            rates = [float(x) for x in args.rates.split(",")]
            udp = {"bare": {}, "monitor": {}}
            for kind in ("bare", "monitor"):
                for rate in rates:
                    got = [_udp_run(kind, datagrams, rate, args.seconds, folder)
                           for _ in range(args.repeat)]
                    udp[kind][str(int(rate))] = [{"sent": s, "received": n} for s, n in got]
                    losses = [1 - n / s for s, n in got]
                    print(f"  UDP {kind:<7} {rate:>7.0f} msg/s: received "
                          f"{100 * (1 - max(losses)):.2f}-{100 * (1 - min(losses)):.2f} %")
            result["udp"] = udp
            for kind in ("bare", "monitor"):
                ok = [float(r) for r, v in udp[kind].items()
                      if all(x["received"] == x["sent"] for x in v)]
                result[f"udp_sustained_{kind}_msg_s"] = max(ok, default=0.0)
                print(f"largest rate with no loss in all repeats, {kind}: "
                      f"{max(ok, default=0.0):.0f} msg/s")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
