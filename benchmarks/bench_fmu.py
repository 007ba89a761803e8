"""FMU throughput: the diagnoser FMU next to a passthrough FMU with the same interface, and
the composed two-FMU co-simulation of one flight hour at 10 Hz.

    python benchmarks/bench_fmu.py [--steps 6000] [--hours 1] [--json PATH]

Goals (issue): the diagnoser FMU at least half the passthrough's steps/s; one flight hour of
the composed system in under 4 s on one core.  The process is pinned to one core.  The FMUs
are built fresh into a temporary folder (in a subprocess, FMI_NOTES trap 2); the input is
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
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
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
