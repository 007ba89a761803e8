"""FMU throughput: the diagnoser FMU next to a passthrough FMU with the same interface, and
the composed two-FMU co-simulation of one flight hour at 10 Hz.

    python benchmarks/bench_fmu.py [--steps 6000] [--hours 1] [--baseline-rev c93ed56] \
        [--native-diagnoser]
    python benchmarks/bench_fmu.py --stall-only [--baseline-rev c93ed56]
    python benchmarks/bench_fmu.py --instantiate-only --repeats 7 --baseline-rev HEAD \
        [--fmus AirspeedDiagnoser AirframeSim]

Goals (issues 9, 12): the diagnoser FMU at least half the passthrough's steps/s; one flight
hour of the composed system in under 2 s on one core.  Each side (this checkout, and the
FMUs of ``--baseline-rev``) runs in its own fresh processes, ``--repeats`` of them,
alternating (one airspeed_fdi per process, FMI_NOTES trap 2); inside a process the two FMUs
run in alternating batches, so that their ratio compares neighbouring time windows of this
shared machine.  Stall (issue 12): in a fresh plain-fmpy
process, instantiate < 4 s with an empty kernel cache (cold) and < 0.5 s with the user's
cache filled (warm); the largest single doStep over a flight hour at 10 Hz < 5 ms.
``--baseline-rev`` also measures the FMUs built from that git revision (the old path),
run by that revision's own library (master, fmpy wrapper, plant: its sources beside its
FMUs), so that the baseline is the old path as a whole.  ``--native-diagnoser`` adds the
composed flight with the native C diagnoser (detection v2 only) for this checkout.
The process is pinned to one core.  The FMUs are built fresh into a temporary folder (in a
subprocess: one airspeed_fdi per process); the input is
the pitot_step reference trace (aircraft-simulator telemetry), repeated to --steps.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the airspeed_fdi a --measure process runs (master, fmpy wrapper, plant): this checkout,
#: or with --library the baseline revision's sources (the old path as a whole)
LIBRARY = Path(sys.argv[sys.argv.index("--library") + 1]) if "--library" in sys.argv[:-1] \
    else ROOT
sys.path.insert(0, str(LIBRARY))

from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.cosim.fmu import Fmu  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from _revision import export_revision  # noqa: E402

TRACE = ROOT / "tests" / "reference" / "pitot_step_in.csv"


def fmu_steps_per_second(path: Path, rows: list[list[float]]) -> float:
    """set 8 inputs, doStep, get all 19 outputs, per row; steps/s of that loop, measured on
    a second pass (the first loads numba's compiled GLRT kernel)."""
    rates = []
    for _ in range(2):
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
            rates.append(len(rows) / (time.perf_counter() - t0))
    return rates[-1]


def interleaved_rates(paths: dict[str, Path], rows: list[list[float]], batches: int,
                      batch: int = 500) -> dict[str, list[float]]:
    """steps/s of each FMU in ``batches`` alternating batches of ``batch`` steps (set 8
    inputs, doStep, get every output), all instances open at once: the FMUs see the same
    machine load, and a batch ratio compares two neighbouring time windows."""
    opened = {label: Fmu(path) for label, path in paths.items()}
    loops = {}
    try:
        for label, fmu in opened.items():
            fmu.__enter__()
            fmu.initialize()
            loops[label] = (fmu.writer(list(INPUT_NAMES)), fmu.stepper(),
                            fmu.reader(fmu.stream_order(OUTPUT_NAMES)))
        rates: dict[str, list[float]] = {label: [] for label in paths}
        k = 0
        for b in range(batches + 1):  # the first round warms up
            for label, (write, step, read) in loops.items():
                t0 = time.perf_counter()
                for j in range(k, k + batch):
                    write(rows[j % len(rows)])
                    step(0.1 * j, 0.1)
                    read()
                if b:
                    rates[label].append(batch / (time.perf_counter() - t0))
            k += batch
        return rates
    finally:
        for fmu in opened.values():
            fmu.close()


def library_steps_per_second(rows: list[list[float]], backend: str) -> float:
    """The same samples through Diagnoser.step directly (no FMI)."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.diagnoser import Diagnoser
    from airspeed_fdi.glrt import CauchyGLRT

    def make() -> Diagnoser:
        d = Diagnoser(DiagnoserConfig())
        if backend == "reference":  # what the FMU runs in a Python without numba
            c = d.config
            d.glrts = tuple(CauchyGLRT(c.glrt_window, null_scale=c.null_scale,
                                       backend="reference") for _ in d.glrts)
        return d

    d = make()
    for row in rows[:2000]:  # warm: load the compiled kernel
        d.step(*row, dt=0.1)
    d = make()
    t0 = time.perf_counter()
    for row in rows:
        d.step(*row, dt=0.1)
    return len(rows) / (time.perf_counter() - t0)


STALL_SCRIPT = r"""
import gc, sys, time
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.util import read_csv
fmu, trace, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
names = ["v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p"]
data = read_csv(trace)
rows = [[float(data[n][k]) for n in names] for k in range(len(data))]
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
t0 = time.perf_counter()
s.instantiate()
t_inst = time.perf_counter() - t0
s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
refs = [vr[n] for n in names]
wall, cpu = [0.0] * steps, [0.0] * steps
gc_steps = set()
gc.callbacks.append(lambda phase, info: gc_steps.add(k) if phase == "start" else None)
for k in range(steps):
    s.setReal(refs, rows[k % len(rows)])
    c0 = time.thread_time(); t0 = time.perf_counter()
    s.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
    wall[k] = time.perf_counter() - t0; cpu[k] = time.thread_time() - c0
s.terminate(); s.freeInstance()
def q(v, p):
    return sorted(v)[min(len(v) - 1, int(p * len(v)))]
worst = max(range(steps), key=wall.__getitem__)
print(t_inst, wall[worst], 0.1 * worst, sum(wall) / steps, q(wall, 0.5), q(wall, 0.99),
      q(cpu, 0.5), q(cpu, 0.99), max(cpu), cpu[worst], len(gc_steps))
"""


def stall(fmu: Path, cache: Path, steps: int) -> dict[str, float]:
    """Instantiate time and the largest doStep of ``steps`` in a fresh plain-fmpy process
    (nothing of airspeed_fdi imported) with the kernel cache in ``cache``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NUMBA_CACHE_DIR"] = str(cache)  # the library's kernel cache goes below it
    out = subprocess.run([sys.executable, "-c", STALL_SCRIPT, str(fmu), str(TRACE),
                          str(steps)], capture_output=True, text=True, env=env, check=True,
                         cwd=tempfile.gettempdir())
    (inst, worst, worst_t, mean, p50, p99, cpu50, cpu99, cpu_max, cpu_at_worst,
     gcs) = map(float, out.stdout.split()[-11:])
    return {"instantiate_s": inst, "max_do_step_ms": 1e3 * worst, "max_do_step_at_s": worst_t,
            "mean_do_step_ms": 1e3 * mean, "p50_do_step_ms": 1e3 * p50,
            "p99_do_step_ms": 1e3 * p99, "cpu_p50_do_step_ms": 1e3 * cpu50,
            "cpu_p99_do_step_ms": 1e3 * cpu99, "cpu_max_do_step_ms": 1e3 * cpu_max,
            "cpu_of_max_do_step_ms": 1e3 * cpu_at_worst, "gc_runs": gcs}


INSTANTIATE_SCRIPT = r"""
import sys, time
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
print("INSTANTIATE", file=sys.stderr, flush=True)
t0 = time.perf_counter()
s.instantiate()
t = time.perf_counter() - t0
s.freeInstance()
print(t)
"""
#: import-time buckets of the instantiation breakdown: (label, module name prefixes)
IMPORT_BUCKETS = (("numba + llvmlite", ("numba", "llvmlite")),
                  ("scipy", ("scipy",)),
                  ("airspeed_fdi + slaves", ("airspeed_fdi", "airspeed_diagnoser_slave",
                                             "airframe_sim_slave")),
                  ("pythonfmu", ("pythonfmu",)))


def instantiate_once(fmu: Path, cache: Path, importtime: bool = False
                     ) -> tuple[float, dict[str, float]]:
    """fmi2Instantiate [s] of ``fmu`` in a fresh plain-fmpy process with the kernel cache in
    ``cache``; with ``importtime`` also the self time [s] of the modules imported during it
    (``python -X importtime``), summed per :data:`IMPORT_BUCKETS` (the rest: "other")."""
    import re

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NUMBA_CACHE_DIR"] = str(cache)
    flags = ["-X", "importtime"] if importtime else []
    out = subprocess.run([sys.executable, *flags, "-c", INSTANTIATE_SCRIPT, str(fmu)],
                         capture_output=True, text=True, env=env, check=True,
                         cwd=tempfile.gettempdir())
    buckets: dict[str, float] = {}
    if importtime:
        after = out.stderr.split("INSTANTIATE", 1)[-1]
        for self_us, name in re.findall(r"import time:\s+(\d+) \|\s+\d+ \| *(\S+)", after):
            label = next((lab for lab, prefixes in IMPORT_BUCKETS
                          if name.split(".")[0] in prefixes), "other")
            buckets[label] = buckets.get(label, 0.0) + int(self_us) * 1e-6
    return float(out.stdout.split()[-1]), buckets


def instantiate_figures(sides: dict[str, Path], repeats: int) -> dict[str, dict]:
    """Warm instantiation (the kernel cache filled by a first, untimed process) of each
    side's FMU, ``repeats`` fresh processes per side, alternating; then one ``-X importtime``
    process per side for the breakdown."""
    figures: dict[str, dict] = {label: {"warm_s": []} for label in sides}
    with tempfile.TemporaryDirectory() as tmp:
        caches = {label: Path(tmp) / str(k) for k, label in enumerate(sides)}
        for label, fmu in sides.items():
            figures[label]["cold_s"] = instantiate_once(fmu, caches[label])[0]
        for _ in range(repeats):
            for label, fmu in sides.items():
                figures[label]["warm_s"].append(instantiate_once(fmu, caches[label])[0])
        for label, fmu in sides.items():
            t, buckets = instantiate_once(fmu, caches[label], importtime=True)
            figures[label]["importtime_instantiate_s"] = t
            figures[label]["importtime_self_s"] = buckets
    return figures


def print_instantiate(name: str, fig: dict) -> None:
    warm = fig["warm_s"]
    print(f"  {name}: warm {min(warm):.3f}-{max(warm):.3f} s (median "
          f"{sorted(warm)[len(warm) // 2]:.3f} s, {len(warm)} processes); first (cold) "
          f"{fig['cold_s']:.2f} s")
    parts = fig["importtime_self_s"]
    total = fig["importtime_instantiate_s"]
    text = ", ".join(f"{label} {1e3 * v:.0f}" for label, v in
                     sorted(parts.items(), key=lambda kv: -kv[1]))
    print(f"    under -X importtime {1e3 * total:.0f} ms: imports (self time, ms) {text}; "
          f"not imports {1e3 * (total - sum(parts.values())):.0f} ms")


def build_revision(rev: str, dest: Path,
                   names: tuple[str, ...] = ("AirspeedDiagnoser",)) -> Path:
    """The FMUs ``names`` built from git revision ``rev`` (the baseline) into ``dest``;
    returns the diagnoser's path."""
    src = export_revision(rev, dest / "src", "--baseline-rev")
    subprocess.run([sys.executable, str(src / "build_fmu.py"), "--dest", str(dest), "--no-ssp",
                    "--only", *names], check=True, capture_output=True,
                   cwd=str(src), env={**os.environ, "PYTHONPATH": str(src)})
    return dest / "AirspeedDiagnoser.fmu"


def stall_figures(fmu: Path, steps: int, repeats: int) -> dict[str, list[float]]:
    """Cold (empty cache) and warm (filled cache) runs, ``repeats`` each."""
    figures: dict[str, list[float]] = {}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            for label in ("cold", "warm"):
                for key, value in stall(fmu, Path(cache), steps).items():
                    figures.setdefault(f"{label}_{key}", []).append(value)
    return figures


def print_stall(name: str, figures: dict[str, list[float]]) -> None:
    def rng(key: str, fmt: str) -> str:
        v = figures[key]
        return f"{min(v):{fmt}}-{max(v):{fmt}}"
    print(f"  {name}")
    for label in ("cold", "warm"):
        print(f"    {label}: instantiate {rng(f'{label}_instantiate_s', '.2f')} s, "
              f"largest doStep {rng(f'{label}_max_do_step_ms', '.1f')} ms "
              f"(at t = {', '.join(f'{t:g}' for t in figures[f'{label}_max_do_step_at_s'])} "
              f"s; its CPU time {rng(f'{label}_cpu_of_max_do_step_ms', '.2f')} ms), "
              f"mean {rng(f'{label}_mean_do_step_ms', '.3f')} ms")
        print(f"      wall p50 {rng(f'{label}_p50_do_step_ms', '.3f')} p99 "
              f"{rng(f'{label}_p99_do_step_ms', '.3f')} max "
              f"{rng(f'{label}_max_do_step_ms', '.2f')} ms; CPU (thread time) p50 "
              f"{rng(f'{label}_cpu_p50_do_step_ms', '.3f')} p99 "
              f"{rng(f'{label}_cpu_p99_do_step_ms', '.3f')} max "
              f"{rng(f'{label}_cpu_max_do_step_ms', '.2f')} ms; gc runs "
              f"{rng(f'{label}_gc_runs', '.0f')}")


def composed_flight(fmu_dir: Path, hours: float, native_diagnoser: bool = False
                    ) -> dict[str, float]:
    """One flight of ``hours`` of fault_free.toml through AirframeSim -> the diagnoser FMU
    (``native_diagnoser``: AirspeedDiagnoserNative.fmu, detection v2, in place of the
    pythonfmu AirspeedDiagnoser.fmu); initialisation and stepping times [s]."""
    from airspeed_fdi.cosim.scenario import load_setup
    from airspeed_fdi.cosim.system import system_master

    duration = 3600.0 * hours
    setup = load_setup(LIBRARY / "models" / "scenarios" / "fault_free.toml",
                       {"flight.duration_s": duration})
    master = (system_master(fmu_dir, native_diagnoser=True) if native_diagnoser
              else system_master(fmu_dir))
    t0 = time.perf_counter()
    result = master.run(duration, {"airframe": setup.airframe})
    total = time.perf_counter() - t0
    n = result.time.size - 1
    return {"steps": n, "initialize_s": result.timing["initialize"],
            "stepping_s": result.timing["steps"], "total_s": total,
            "steps_per_s": n / result.timing["steps"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=6000, help="FMU steps per measurement")
    parser.add_argument("--hours", type=float, default=1.0, help="composed flight length [h]")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    parser.add_argument("--stall-only", action="store_true",
                        help="only the instantiate / largest-doStep figures")
    parser.add_argument("--instantiate-only", action="store_true",
                        help="only fmi2Instantiate, warm, --repeats processes per FMU and "
                             "side, with an import-time breakdown")
    parser.add_argument("--fmus", nargs="+", default=["AirspeedDiagnoser"],
                        choices=["AirspeedDiagnoser", "AirframeSim"],
                        help="with --instantiate-only: these FMUs")
    parser.add_argument("--stall-steps", type=int, default=36000,
                        help="doSteps per stall run (36000 = a flight hour at 10 Hz)")
    parser.add_argument("--repeats", type=int, default=2, help="stall runs per case")
    parser.add_argument("--baseline-rev", default=None,
                        help="also measure the FMUs of this git revision (the old path)")
    parser.add_argument("--batches", type=int, default=12,
                        help="alternating 500-step batches per FMU and process")
    parser.add_argument("--native-diagnoser", action="store_true",
                        help="also the composed flight with the native C diagnoser FMU "
                             "(AirspeedDiagnoserNative.fmu, detection v2 only; this checkout)")
    parser.add_argument("--measure", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--library", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    if args.instantiate_only:
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", tmp,
                            "--no-ssp", "--only", *args.fmus], check=True, capture_output=True)
            base = None
            if args.baseline_rev:
                base = build_revision(args.baseline_rev, Path(tmp) / "base",
                                      tuple(args.fmus)).parent
            figures = {}
            for name in args.fmus:
                sides = {"this checkout": Path(tmp) / f"{name}.fmu"}
                if base is not None:
                    sides[f"baseline {args.baseline_rev}"] = base / f"{name}.fmu"
                print(f"{name}: fmi2Instantiate in fresh plain-fmpy processes, one core")
                figures[name] = instantiate_figures(sides, args.repeats)
                for label, fig in figures[name].items():
                    print_instantiate(label, fig)
        if args.json:
            args.json.write_text(json.dumps(figures, indent=2) + "\n")
        return 0
    if args.stall_only:
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", tmp,
                            "--no-ssp", "--only", "AirspeedDiagnoser"], check=True,
                           capture_output=True)
            print(f"stall: fresh fmpy process, {args.stall_steps} doSteps, "
                  f"{args.repeats} repeats (ranges)")
            new = stall_figures(Path(tmp) / "AirspeedDiagnoser.fmu", args.stall_steps,
                                args.repeats)
            print_stall("this checkout", new)
            figures = {"this": new}
            if args.baseline_rev:
                old = stall_figures(build_revision(args.baseline_rev, Path(tmp) / "base"),
                                    args.stall_steps, args.repeats)
                print_stall(f"baseline {args.baseline_rev}", old)
                figures["baseline"] = old
        if args.json:
            args.json.write_text(json.dumps(figures, indent=2) + "\n")
        return 0
    if args.measure is not None:  # one side of the comparison, in its own process
        print(json.dumps(measure(args.measure, args.steps, args.hours, args.batches,
                                 args.native_diagnoser)))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
        native = ("AirspeedDiagnoserNative",) if args.native_diagnoser else ()
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", tmp, "--no-ssp",
                        "--only", *SYSTEM_FMUS, *native], check=True, capture_output=True,
                       env=env)
        # per side: the FMU folder and the options of its --measure processes
        sides = {"this checkout": (Path(tmp), ["--native-diagnoser"] if native else [])}
        if args.baseline_rev:  # its FMUs, run by its own library (src/ beside its FMUs)
            base = build_revision(args.baseline_rev, Path(tmp) / "base", SYSTEM_FMUS).parent
            sides[f"baseline {args.baseline_rev}"] = (base, ["--library", str(base / "src")])
        runs: dict[str, list[dict]] = {label: [] for label in sides}
        for _ in range(args.repeats):  # alternating, each in a fresh process
            for label, (fmu_dir, options) in sides.items():
                out = subprocess.run([sys.executable, __file__, "--measure", str(fmu_dir),
                                      "--steps", str(args.steps), "--hours", str(args.hours),
                                      "--batches", str(args.batches), *options], check=True,
                                     capture_output=True, text=True, env=env)
                runs[label].append(json.loads(out.stdout.splitlines()[-1]))
    print(f"FMU throughput: {args.batches} alternating batches of 500 steps of {TRACE.name} "
          f"per process, {args.repeats} processes per side, one core; ranges over processes "
          f"of the per-process median")
    figures: dict[str, object] = {"machine": f"{platform.processor() or platform.machine()}, "
                                             f"Python {platform.python_version()}, 1 core"}
    for label, results in runs.items():
        def rng(key: str, fmt: str = ".0f", results: list[dict] = results) -> str:
            v = [r[key] for r in results]
            return f"{min(v):{fmt}}-{max(v):{fmt}}"
        print(f"  {label}")
        print(f"    passthrough FMU {rng('passthrough_fmu_steps_per_s')} steps/s, diagnoser FMU "
              f"{rng('diagnoser_fmu_steps_per_s')} steps/s: ratio "
              f"{rng('ratio_diagnoser_to_passthrough', '.2f')} (goal >= 0.5; per batch pair "
              f"{min(r['ratio_batch_min'] for r in results):.2f}-"
              f"{max(r['ratio_batch_max'] for r in results):.2f})")
        print(f"    diagnoser library (Diagnoser.step) "
              f"{rng('diagnoser_library_numba_glrt_steps_per_s')} steps/s")
        print(f"    composed AirframeSim + AirspeedDiagnoser, {args.hours:g} h at 10 Hz: "
              f"initialise {rng('composed_initialize_s', '.2f')} s + steps "
              f"{rng('composed_stepping_s', '.2f')} s = {rng('composed_total_s', '.2f')} s "
              f"(goal < 2 s)")
        if "composed_native_total_s" in results[0]:
            print(f"    composed AirframeSim + AirspeedDiagnoserNative (C, detection v2 only): "
                  f"initialise {rng('composed_native_initialize_s', '.2f')} s + steps "
                  f"{rng('composed_native_stepping_s', '.2f')} s = "
                  f"{rng('composed_native_total_s', '.2f')} s")
        figures[label] = results
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


SYSTEM_FMUS = ("AirspeedDiagnoser", "AirframeSim", "Passthrough")


def measure(fmu_dir: Path, steps: int, hours: float, batches: int,
            native_diagnoser: bool = False) -> dict[str, float]:
    """The throughput figures of the FMUs in ``fmu_dir`` (this process loads only them);
    ``native_diagnoser``: also the composed flight with the native diagnoser, after the
    pythonfmu one."""
    import statistics

    data = read_csv(TRACE)
    base = [[float(data[n][k]) for n in INPUT_NAMES] for k in range(data["time"].size)]
    rows = (base * (steps // len(base) + 1))[:steps]
    rates = interleaved_rates({"passthrough": fmu_dir / "Passthrough.fmu",
                               "diagnoser": fmu_dir / "AirspeedDiagnoser.fmu"}, rows, batches)
    ratios = [d / p for d, p in zip(rates["diagnoser"], rates["passthrough"], strict=True)]
    figures = {
        "passthrough_fmu_steps_per_s": statistics.median(rates["passthrough"]),
        "diagnoser_fmu_steps_per_s": statistics.median(rates["diagnoser"]),
        "ratio_diagnoser_to_passthrough": statistics.median(ratios),
        "ratio_batch_min": min(ratios), "ratio_batch_max": max(ratios),
        "diagnoser_library_numba_glrt_steps_per_s": library_steps_per_second(rows, "auto"),
    }
    flight = composed_flight(fmu_dir, hours)
    figures.update({f"composed_{k}": v for k, v in flight.items()})
    if native_diagnoser:
        flight = composed_flight(fmu_dir, hours, native_diagnoser=True)
        figures.update({f"composed_native_{k}": v for k, v in flight.items()})
    return figures


if __name__ == "__main__":
    sys.exit(main())
