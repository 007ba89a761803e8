"""The native core with the adaptation drift r2.theta_drift on against off (issue 13).

    python benchmarks/bench_native_drift.py [--repeats 5] [--host-steps 3000000]

The drift (docs/v2-design.md section 9: spans 60/60/10 s, 1200 + 100 samples of Theta_uu
averaged per sample in numpy's order) costs two pairwise sums a step.  Per repeat, in this
one process, alternating which of on / off goes first:

1. the C host (fmu_src/native/bench_host.c: set 7 reals + gps_valid, doStep, get 4 reals)
   pinned to one core, on native FMI 2.0 FMUs built from models/diagnoser_banshee.toml with
   the drift off and on (the window is full after 150 s + 120 s = 2,700 steps);
2. the C core through ctypes (adf_run_trace) on the five reference flights one after the
   other with settle_time 0 (15,005 samples, the drift's window full from sample 1,200), by
   CPU time, the best of 3 calls.

Prints the ranges over the repeats, the on / off ratios and the load average before and
after (the machine is shared: compare the ratios, not the absolute rates).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_native import all_flights, core_rate, host_rate, span, times  # noqa: E402
from native import build as nb  # noqa: E402
from native import core as nc  # noqa: E402

from airspeed_fdi.config import DiagnoserConfig  # noqa: E402

CONFIG = ROOT / "models" / "diagnoser_banshee.toml"
#: the drift's provisional calibration (docs/v2-design.md 9.3)
DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}


def drift_toml(dest: Path) -> Path:
    """models/diagnoser_banshee.toml with the drift's fields in its [diagnoser] table."""
    text = CONFIG.read_text()
    lines = "".join(f"{k} = {v!r}\n" for k, v in DRIFT.items())
    if '\ndetection = "v2"\n' not in text:
        raise SystemExit(f"{CONFIG}: no 'detection = \"v2\"' line to put the drift after")
    dest.write_text(text.replace('\ndetection = "v2"\n', '\ndetection = "v2"\n' + lines))
    return dest


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--host-steps", type=int, default=3_000_000)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_native_drift_"))
    kind = next(k for k, v in nb.KINDS.items() if v == "2.0")
    fmus = {"off": nb.build_native(kind, work / "off", CONFIG, log=lambda _: None),
            "on": nb.build_native(kind, work / "on", drift_toml(work / "drift.toml"),
                                  log=lambda _: None)}
    exe = work / "bench_host"
    subprocess.run([nb.compiler(), "-std=c99", "-O2", "-o", str(exe),
                    str(ROOT / "fmu_src" / "native" / "bench_host.c"), "-ldl", "-lm"],
                   check=True)
    core = nc.NativeCore(nc.compile_core(work / "core"))
    every = all_flights()
    n = len(every["v_pitot"])
    base = DiagnoserConfig.from_toml(CONFIG).replace(settle_time=0.0)
    configs = {"off": base, "on": base.replace(**DRIFT)}
    res: dict[str, list[float]] = {f"{w}_{m}": [] for w in ("host", "host_cpu", "core")
                                   for m in ("off", "on")}
    load0 = os.getloadavg()
    t0 = time.time()
    for r in range(args.repeats):
        order = ("off", "on") if r % 2 == 0 else ("on", "off")
        for mode in order:
            wall, cpu = host_rate(exe, fmus[mode], args.host_steps, work)
            res[f"host_{mode}"].append(wall)
            res[f"host_cpu_{mode}"].append(cpu)
        for mode in order:
            res[f"core_{mode}"].append(core_rate(core, configs[mode], every, n,
                                                 clock=time.process_time))
        print(f"repeat {r + 1} ({order[0]} first): C host off {res['host_off'][-1]:,.0f}/s, "
              f"on {res['host_on'][-1]:,.0f}/s (CPU time {res['host_cpu_off'][-1]:,.0f} / "
              f"{res['host_cpu_on'][-1]:,.0f}); C core off {res['core_off'][-1]:,.0f}/s, "
              f"on {res['core_on'][-1]:,.0f}/s", flush=True)
    load1 = os.getloadavg()
    print(f"\n{args.repeats} repeats, {time.time() - t0:.0f} s, load average "
          f"{load0[0]:.2f} before, {load1[0]:.2f} after (2 cores shared)")
    for key, label in (("host", f"C host FMI 2.0, {args.host_steps:,} steps, wall"),
                       ("host_cpu", "C host FMI 2.0, by its CPU time"),
                       ("core", f"C core (ctypes), {n:,} samples, CPU time")):
        ratio = [a / b for a, b in zip(res[f"{key}_on"], res[f"{key}_off"], strict=True)]
        print(f"  {label}: off {span(res[f'{key}_off'])}, on {span(res[f'{key}_on'])}; "
              f"on / off {times(ratio)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
