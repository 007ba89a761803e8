"""FMU throughput: the diagnoser FMU next to a passthrough FMU with the same interface, and
the composed two-FMU co-simulation of one flight hour at 10 Hz.

    python benchmarks/bench_fmu.py [--steps 6000] [--hours 1] [--json PATH]
    python benchmarks/bench_fmu.py --stall-only [--baseline-rev e06e49d]

Goals (issue): the diagnoser FMU at least half the passthrough's steps/s; one flight hour of
the composed system in under 4 s on one core.  Stall (issue 12): in a fresh plain-fmpy
process, instantiate < 4 s with an empty kernel cache (cold) and < 0.5 s with the user's
cache filled (warm); the largest single doStep over a flight hour at 10 Hz < 5 ms.
``--baseline-rev`` also measures an FMU built from that git revision (the old path).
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
sys.path.insert(0, str(ROOT))

from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.cosim.fmu import Fmu  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES  # noqa: E402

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
import sys, time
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
worst, worst_t, total = 0.0, 0.0, 0.0
for k in range(steps):
    s.setReal(refs, rows[k % len(rows)])
    t0 = time.perf_counter()
    s.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
    dt = time.perf_counter() - t0
    total += dt
    if dt > worst:
        worst, worst_t = dt, 0.1 * k
s.terminate(); s.freeInstance()
print(t_inst, worst, worst_t, total / steps)
"""


def stall(fmu: Path, cache: Path, steps: int) -> dict[str, float]:
    """Instantiate time and the largest doStep of ``steps`` in a fresh plain-fmpy process
    (nothing of airspeed_fdi imported) with the kernel cache in ``cache``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NUMBA_CACHE_DIR"] = str(cache)  # the library's kernel cache goes below it
    out = subprocess.run([sys.executable, "-c", STALL_SCRIPT, str(fmu), str(TRACE),
                          str(steps)], capture_output=True, text=True, env=env, check=True,
                         cwd=tempfile.gettempdir())
    inst, worst, worst_t, mean = map(float, out.stdout.split()[-4:])
    return {"instantiate_s": inst, "max_do_step_ms": 1e3 * worst, "max_do_step_at_s": worst_t,
            "mean_do_step_ms": 1e3 * mean}


def build_revision(rev: str, dest: Path) -> Path:
    """The diagnoser FMU built from git revision ``rev`` (the baseline)."""
    src = dest / "src"
    src.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    subprocess.run([sys.executable, str(src / "build_fmu.py"), "--dest", str(dest), "--no-ssp",
                    "--only", "AirspeedDiagnoser"], check=True, capture_output=True,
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
              f"s), mean {rng(f'{label}_mean_do_step_ms', '.3f')} ms")


def composed_flight(fmu_dir: Path, hours: float) -> dict[str, float]:
    from airspeed_fdi.cosim.scenario import load_setup
    from airspeed_fdi.cosim.system import system_master

    duration = 3600.0 * hours
    setup = load_setup(ROOT / "models" / "scenarios" / "fault_free.toml",
                       {"flight.duration_s": duration})
    t0 = time.perf_counter()
    result = system_master(fmu_dir).run(duration, {"airframe": setup.airframe})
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
    parser.add_argument("--stall-steps", type=int, default=36000,
                        help="doSteps per stall run (36000 = a flight hour at 10 Hz)")
    parser.add_argument("--repeats", type=int, default=2, help="stall runs per case")
    parser.add_argument("--baseline-rev", default=None,
                        help="also measure the diagnoser FMU of this git revision")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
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
    data = read_csv(TRACE)
    base = [[float(data[n][k]) for n in INPUT_NAMES] for k in range(data["time"].size)]
    rows = (base * (args.steps // len(base) + 1))[:args.steps]
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", tmp, "--no-ssp",
                        "--only", "AirspeedDiagnoser", "AirframeSim", "Passthrough"],
                       check=True, capture_output=True, env=env)
        fmus = Path(tmp)
        figures = {
            "passthrough_fmu_steps_per_s": fmu_steps_per_second(fmus / "Passthrough.fmu", rows),
            "diagnoser_fmu_steps_per_s": fmu_steps_per_second(fmus / "AirspeedDiagnoser.fmu",
                                                              rows),
            "diagnoser_library_reference_glrt_steps_per_s":
                library_steps_per_second(rows, "reference"),
            "diagnoser_library_numba_glrt_steps_per_s": library_steps_per_second(rows, "auto"),
        }
        figures["ratio_diagnoser_to_passthrough"] = (figures["diagnoser_fmu_steps_per_s"]
                                                     / figures["passthrough_fmu_steps_per_s"])
        flight = composed_flight(fmus, args.hours)
    figures.update({f"composed_{k}": v for k, v in flight.items()})
    figures["machine"] = f"{platform.processor() or platform.machine()}, " \
                         f"Python {platform.python_version()}, 1 core"
    print(f"FMU throughput ({args.steps} steps of {TRACE.name}, one core)")
    print(f"  {'passthrough FMU':<38} {figures['passthrough_fmu_steps_per_s']:>10.0f} steps/s")
    print(f"  {'diagnoser FMU':<38} {figures['diagnoser_fmu_steps_per_s']:>10.0f} steps/s "
          f"({figures['ratio_diagnoser_to_passthrough']:.2f} x passthrough; goal >= 0.5)")
    print(f"  {'diagnoser library, numpy GLRT (no numba)':<38} "
          f"{figures['diagnoser_library_reference_glrt_steps_per_s']:>10.0f} steps/s")
    print(f"  {'diagnoser library, numba GLRT':<38} "
          f"{figures['diagnoser_library_numba_glrt_steps_per_s']:>10.0f} steps/s")
    print(f"composed AirframeSim + AirspeedDiagnoser, {args.hours:g} h at 10 Hz "
          f"({flight['steps']} steps)")
    print(f"  initialise {flight['initialize_s']:.2f} s + steps {flight['stepping_s']:.2f} s "
          f"= {flight['total_s']:.2f} s ({flight['steps_per_s']:.0f} steps/s; goal < 4 s)")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
