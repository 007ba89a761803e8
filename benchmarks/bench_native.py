"""Native diagnoser FMUs: throughput next to the passthrough pythonfmu FMU, the C host on one
core, the C core against the library from Python, and fresh C-host processes.

    python benchmarks/bench_native.py [--steps 36000] [--repeats 5] [--exits 250] [--json P]
                                      [--baseline GIT_REF]

Figures, each over ``--repeats`` runs in this one process (ranges, the machine is shared):

1. fmpy FMU2Slave loop (airspeed_fdi.cosim.fmu fast paths: set 8 inputs, doStep, get every
   output) over the pitot-step reference telemetry repeated to --steps: the native FMI 2.0
   FMU next to Passthrough.fmu (pythonfmu, the diagnoser's interface, a trivial step) in
   the same run; goal native >= 5x the passthrough.  The FMI 3.0 FMU through fmpy's
   FMU3Slave wrappers (slower per call, reported beside).
2. The C host (fmu_src/native/bench_host.c: set 7 reals + gps_valid, doStep, get 4 reals)
   pinned to one core (taskset), FMI 2.0 and 3.0; goal >= 1e6 steps/s.
3. The diagnoser from Python on a whole trace: the library's ``Diagnoser.run`` (detection
   "v2"; its numba kernel, and the objects) against the C core in one ctypes call
   (adf_run_trace, the best of 3 calls) on the pitot-step flight (its first 150 s settle:
   no detector runs); and the C core alone on the five reference flights one after the
   other with settle_time 0 (15,005 samples, every one through the detectors; by CPU time).
4. ``--exits N``: N fresh C-host processes per native FMU (400 samples each), exit codes.

``--baseline REF`` (a commit of this repository, e.g. the one before a speed change): its
``fmu_src/native`` sources are built too (``git archive``; its build_fmu.py), and every
repeat runs them beside the current ones, alternating which goes first: the fmpy loop of its
FMI 2.0 FMU, its C host rates (FMI 2.0 and 3.0) and its core through ctypes, with the
speed-up of the current sources as ranges over the repeats.  The C host reports its rate by
wall clock and by its own CPU time (``cpu``: without the time other processes on the shared
core took).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from _revision import export_revision  # noqa: E402
from native import build as nb  # noqa: E402
from native import core as nc  # noqa: E402
from native.drive import REAL_INPUTS, FmuDriver  # noqa: E402

from airspeed_fdi import Diagnoser  # noqa: E402
from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.cosim.fmu import Fmu  # noqa: E402
from airspeed_fdi.diagnoser import kernel_available  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES  # noqa: E402

TRACE = ROOT / "tests" / "reference" / "pitot_step_in.csv"
FLIGHTS = ("fault_free", "pitot_step", "gps_bias", "pitot_clog", "thrust_loss")
CONFIG = ROOT / "models" / "diagnoser_banshee.toml"


def rows_of(steps: int) -> list[list[float]]:
    data = read_csv(TRACE)
    n = len(data["time"])
    return [[float(data[name][k % n]) for name in INPUT_NAMES] for k in range(steps)]


def fmi2_rate(path: Path, rows: list[list[float]]) -> float:
    """steps/s of set inputs + doStep + get outputs through airspeed_fdi.cosim.fmu."""
    with Fmu(path) as fmu:
        fmu.initialize()
        write = fmu.writer(list(INPUT_NAMES))
        read = fmu.reader(fmu.stream_order(OUTPUT_NAMES))
        step = fmu.stepper()
        t0 = time.perf_counter()
        for k, row in enumerate(rows):
            write(row)
            step(0.1 * k, 0.1)
            read()
        return len(rows) / (time.perf_counter() - t0)


def fmi3_rate(path: Path, rows: list[list[float]]) -> float:
    drv = FmuDriver(path)
    t0 = time.perf_counter()
    for row in rows:
        drv.step(tuple(row[:7]), bool(row[7]), 0.1)
        drv.record()
    rate = len(rows) / (time.perf_counter() - t0)
    drv.close()
    return rate


def host_rate(exe: Path, fmu: Path, steps: int, work: Path,
              env: dict[str, str] | None = None) -> tuple[float, float]:
    """steps/s of bench_host.c on ``fmu`` by wall clock and by its CPU time (environment
    PATH only unless ``env``)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unzip = work / "unzipped" / fmu.parent.name / fmu.stem  # the baseline's have the same stem
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
    lib = next((unzip / "binaries").rglob("*.so"))
    v = {x.name: x.valueReference for x in md.modelVariables}
    vrs = [v[n] for n in (*REAL_INPUTS, "gps_valid", "r1", "r2", "r3", "wind_speed")]
    resources = (unzip / "resources").as_uri() if md.fmiVersion == "2.0" \
        else str(unzip / "resources") + "/"
    cmd = [str(exe), md.fmiVersion[0], str(lib), resources, md.guid, str(steps),
           *map(str, vrs)]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", "0", *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True,
                          env=env or {"PATH": "/usr/bin:/bin"})
    out = proc.stdout.split()
    if "steps_per_s" not in out:
        raise RuntimeError(f"bench_host on {fmu.name} failed ({proc.returncode}): "
                           f"{proc.stderr.strip()}")
    return float(out[out.index("steps_per_s") + 1]), float(out[out.index("cpu_steps_per_s")
                                                                + 1])


def build_baseline(ref: str, work: Path) -> tuple[Path, Path, Path]:
    """The native FMUs (FMI 2.0, 3.0) and libadf_core.so of commit ``ref``."""
    src = export_revision(ref, work / "baseline_src")
    dest = work / "baseline"
    proc = subprocess.run([sys.executable, str(src / "build_fmu.py"), "--only", *nb.KINDS,
                           "--dest", str(dest), "--no-ssp"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"--baseline {ref}: building its native FMUs failed:\n{proc.stderr}")
    lib = nc.compile_core(dest / "core", sources=(src / "fmu_src" / "native" / "adf_core.c",))
    fmi2, fmi3 = (dest / f"{k}.fmu" for k in nb.KINDS)
    return fmi2, fmi3, lib


def python_env() -> dict[str, str]:
    """What a C host needs to run a pythonfmu FMU (tests/test_fmu_c_host.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_fmu_c_host import host_env

    return host_env()


def exits(fmu: Path, host_src: Path, n: int, work: Path) -> dict[int, int]:
    """Exit codes of n fresh C-host processes running 400 samples of the step flight."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_native_c_host import host_command

    exe = work / host_src.stem
    subprocess.run([nb.compiler(), "-std=c99", "-O1", "-o", str(exe), str(host_src), "-ldl"],
                   check=True)
    run_dir = work / f"exits_{fmu.stem}"
    run_dir.mkdir()
    cmd, _ = host_command(fmu, exe, run_dir, 400, read_csv(TRACE))
    codes: dict[int, int] = {}
    for _ in range(n):
        rc = subprocess.run(cmd, capture_output=True, env={"PATH": "/usr/bin:/bin"}).returncode
        codes[rc] = codes.get(rc, 0) + 1
    return codes


def span(values: list[float]) -> str:
    return f"{min(values):,.0f}-{max(values):,.0f} (median {statistics.median(values):,.0f})"


def times(values: list[float]) -> str:
    return (f"x{min(values):.2f}-{max(values):.2f} (median "
            f"{statistics.median(values):.2f})")


def core_rate(core: nc.NativeCore, config: DiagnoserConfig, tel: dict[str, np.ndarray],
              n: int, best_of: int = 3, clock: Callable[[], float] = time.perf_counter
              ) -> float:
    """samples/s of the C core in one ctypes call (adf_run_trace) on ``tel``: the best of
    ``best_of`` fresh diagnosers (one call takes milliseconds)."""
    rates = []
    for _ in range(best_of):
        t0 = clock()
        nc.NativeDiagnoser(core, nc.core_values(core, config)).run(tel, 0.1)
        rates.append(n / (clock() - t0))
    return max(rates)


def all_flights() -> dict[str, np.ndarray]:
    """The five reference flights one after the other (the inputs)."""
    parts = [read_csv(ROOT / "tests" / "reference" / f"{f}_in.csv") for f in FLIGHTS]
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in INPUT_NAMES}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=36000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--host-steps", type=int, default=3_000_000)
    parser.add_argument("--exits", type=int, default=0)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--baseline", metavar="GIT_REF",
                        help="also run the native sources of this commit, interleaved")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_native_"))
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--only", "Passthrough",
                           *nb.KINDS, "--dest", str(work), "--no-ssp"], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        print(proc.stderr)
        return 1
    native2, native3 = (work / f"{k}.fmu" for k in nb.KINDS)
    passthrough = work / "Passthrough.fmu"
    rows = rows_of(args.steps)
    res: dict[str, list[float]] = {k: [] for k in ("native2", "passthrough", "ratio",
                                                   "native3", "host2", "host3", "library",
                                                   "ctypes", "core_ratio", "host_passthrough",
                                                   "objects", "host_ratio", "host2_cpu",
                                                   "host3_cpu", "core_all")}
    base = build_baseline(args.baseline, work) if args.baseline else None
    if base:
        res.update({k: [] for k in ("base_native2", "base_ratio", "base_host2",
                                    "base_host2_cpu", "base_host3", "base_host3_cpu",
                                    "base_ctypes", "base_core_all", "gain_native2",
                                    "gain_host2", "gain_host2_cpu", "gain_host3",
                                    "gain_host3_cpu", "gain_ctypes", "gain_core_all")})
    exe = work / "bench_host"
    subprocess.run([nb.compiler(), "-std=c99", "-O2", "-o", str(exe),
                    str(ROOT / "fmu_src" / "native" / "bench_host.c"), "-ldl", "-lm"],
                   check=True)
    core = nc.NativeCore(nc.compile_core(work / "core"))
    base_core = nc.NativeCore(base[2]) if base else None
    config = DiagnoserConfig.from_toml(CONFIG)
    data = read_csv(TRACE)
    tel = {k: np.asarray(data[k]) for k in INPUT_NAMES}
    n = len(data["time"])
    every = all_flights()
    every_config = config.replace(settle_time=0.0)
    for r in range(args.repeats):
        first = r % 2 == 0 or not base  # alternate which of current / baseline goes first
        if base and not first:
            res["base_native2"].append(fmi2_rate(base[0], rows))
        a, b = fmi2_rate(native2, rows), fmi2_rate(passthrough, rows)
        if base and first:
            res["base_native2"].append(fmi2_rate(base[0], rows))
        res["native2"].append(a)
        res["passthrough"].append(b)
        res["ratio"].append(a / b)
        res["native3"].append(fmi3_rate(native3, rows[: args.steps // 4]))
        for key, fmu, i in (("host2", native2, 0), ("host3", native3, 1)):
            runs = [(key, fmu)] + ([(f"base_{key}", base[i])] if base else [])
            for name, path in runs if first else runs[::-1]:
                wall, cpu = host_rate(exe, path, args.host_steps, work)
                res[name].append(wall)
                res[f"{name}_cpu"].append(cpu)
        res["host_passthrough"].append(host_rate(exe, passthrough, args.host_steps // 20,
                                                 work, python_env())[0])
        res["host_ratio"].append(res["host2"][-1] / res["host_passthrough"][-1])
        Diagnoser(config).run(tel, 0.1)  # numba: load or compile the kernel first
        t0 = time.perf_counter()
        Diagnoser(config).run(tel, 0.1)
        lib = len(data["time"]) / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        Diagnoser(config, engine="reference").run(tel, 0.1)
        res["objects"].append(len(data["time"]) / (time.perf_counter() - t0))
        cores = [("", core)] + ([("base_", base_core)] if base_core else [])
        for prefix, lib_ in cores if first else cores[::-1]:
            res[f"{prefix}ctypes"].append(core_rate(lib_, config, tel, n))
            res[f"{prefix}core_all"].append(core_rate(
                lib_, every_config, every, len(every["v_pitot"]), clock=time.process_time))
        c = res["ctypes"][-1]
        res["library"].append(lib)
        res["ctypes"].append(c)
        res["core_ratio"].append(c / lib)
        print(f"repeat {r + 1}: native FMI 2.0 {a:,.0f}/s, passthrough {b:,.0f}/s "
              f"(x{a / b:.1f}); FMI 3.0 {res['native3'][-1]:,.0f}/s; C host "
              f"{res['host2'][-1]:,.0f}/s (FMI 2.0; CPU time {res['host2_cpu'][-1]:,.0f}/s), "
              f"{res['host3'][-1]:,.0f}/s (FMI 3.0), "
              f"passthrough {res['host_passthrough'][-1]:,.0f}/s; "
              f"library {lib:,.0f}/s, C core via ctypes {c:,.0f}/s", flush=True)
        if base:
            res["base_ratio"].append(res["base_native2"][-1] / b)
            for key in ("native2", "host2", "host2_cpu", "host3", "host3_cpu", "ctypes",
                        "core_all"):
                res[f"gain_{key}"].append(res[key][-1] / res[f"base_{key}"][-1])
            print(f"  baseline {args.baseline}: native FMI 2.0 {res['base_native2'][-1]:,.0f}/s"
                  f", C host {res['base_host2'][-1]:,.0f}/s (CPU time "
                  f"{res['base_host2_cpu'][-1]:,.0f}/s), C core via ctypes "
                  f"{res['base_ctypes'][-1]:,.0f}/s", flush=True)
    print(f"\nfmpy loop, {args.steps} steps, {args.repeats} repeats (steps/s):")
    print(f"  native FMI 2.0   {span(res['native2'])}")
    print(f"  passthrough      {span(res['passthrough'])}")
    print(f"  ratio            {min(res['ratio']):.1f}-{max(res['ratio']):.1f} (goal >= 5)")
    # what the loop costs besides the FMU's own work (its C host CPU time per step), and
    # the ratio a native FMU taking no time at all would reach
    over = [1e6 / a - 1e6 / c for a, c in zip(res["native2"], res["host2_cpu"], strict=True)]
    ceiling = [1e6 / p / o for p, o in zip(res["passthrough"], over, strict=True)]
    res["loop_overhead_us"], res["ratio_ceiling"] = over, ceiling
    print(f"  loop overhead    {min(over):.1f}-{max(over):.1f} us a step (fmpy loop time minus "
          f"the C host's CPU time); a native step taking no time: ratio "
          f"{min(ceiling):.1f}-{max(ceiling):.1f}")
    print(f"  native FMI 3.0   {span(res['native3'])} (fmpy FMU3Slave wrappers)")
    print(f"C host, one core, {args.host_steps} steps: FMI 2.0 {span(res['host2'])}, "
          f"FMI 3.0 {span(res['host3'])} (goal >= 1,000,000); by its CPU time: FMI 2.0 "
          f"{span(res['host2_cpu'])}, FMI 3.0 {span(res['host3_cpu'])}")
    print(f"C host, passthrough pythonfmu FMU (libpython preloaded): "
          f"{span(res['host_passthrough'])}; native FMI 2.0 / passthrough "
          f"x{min(res['host_ratio']):.0f}-{max(res['host_ratio']):.0f}")
    print(f"from Python, {len(data['time'])} samples: library Diagnoser.run "
          f"{span(res['library'])} (numba kernel: {'yes' if kernel_available() else 'no'}), "
          f"objects {span(res['objects'])}, C core (ctypes, one call) {span(res['ctypes'])}, "
          f"x{min(res['core_ratio']):.1f}-{max(res['core_ratio']):.1f} the kernel")
    print(f"C core alone (ctypes), the five reference flights with every sample through the "
          f"detectors (settle_time 0, CPU time): {span(res['core_all'])} samples/s")
    if base:
        print(f"\nbaseline {args.baseline}, the same repeats (current / baseline):")
        print(f"  fmpy loop FMI 2.0  {span(res['base_native2'])} steps/s (ratio to the "
              f"passthrough {min(res['base_ratio']):.1f}-{max(res['base_ratio']):.1f}); "
              f"speed-up {times(res['gain_native2'])}")
        for key, label in (("host2", "C host FMI 2.0"), ("host3", "C host FMI 3.0")):
            print(f"  {label:<18} {span(res[f'base_{key}'])} steps/s, CPU time "
                  f"{span(res[f'base_{key}_cpu'])}; speed-up {times(res[f'gain_{key}'])}, "
                  f"by CPU time {times(res[f'gain_{key}_cpu'])}")
        print(f"  C core via ctypes  {span(res['base_ctypes'])} samples/s; speed-up "
              f"{times(res['gain_ctypes'])}")
        print(f"  C core, all flights {span(res['base_core_all'])} samples/s; speed-up "
              f"{times(res['gain_core_all'])}")
    report: dict[str, object] = {"machine": os.uname().nodename, "baseline": args.baseline,
                                 **res}
    if args.exits:
        for fmu, src in ((native2, "fmi2_host.c"), (native3, "fmi3_host.c")):
            codes = exits(fmu, ROOT / "tests" / "c_host" / src, args.exits, work)
            report[f"exits_{fmu.stem}"] = codes
            print(f"{args.exits} fresh {src[:-2]} processes on {fmu.name}: exit codes {codes}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    shutil.rmtree(work, ignore_errors=True)
    sys.stdout.flush()
    os._exit(0)  # pythonfmu's Passthrough was loaded here: leave without its exit handlers


if __name__ == "__main__":
    sys.exit(main())
