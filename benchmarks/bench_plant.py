"""Speed of the plant: the whole-flight compiled kernel beside the step loop, same run.

    python benchmarks/bench_plant.py [--hours 1] [--repeats 5] [--scenario ...] [--no-compile]

Goal (issue 9): ``simulate_flight`` >= 20,000x real time on one core (one flight hour, 36,000
samples at 10 Hz and 180,000 RK4 steps at 50 Hz, in < 0.18 s). Each repeat times, in the same
process and alternating, the compiled kernel (``simulate_flight``, whole call: set-up, trim,
random draws, loop, arrays) and the step loop (``simulate_flight_steps``: ``AircraftSim.step``
per sample, the reference) and the compiled step (``CompiledAircraftSim.step`` per sample,
what an FMU could call), checks the flights are equal bit for bit, and splits the
kernel's time into set-up, random draws and the compiled loop. Times are wall clock and
process CPU time (the CPU time is what one core spends; on a shared machine the wall clock
also counts waiting for a core). Compile time is measured in fresh processes: cold (empty
numba cache) and cached (second process on the same cache).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from airspeed_fdi.plant import SCENARIOS_DIR, AircraftSim, load_scenario
from airspeed_fdi.plant import kernel as K
from airspeed_fdi.plant.compiled_sim import CompiledAircraftSim
from airspeed_fdi.plant.flight import simulate_flight, simulate_flight_steps

_FIRST_FLIGHT = """
import time
t0 = time.perf_counter()
from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight
t1 = time.perf_counter()
sc = load_scenario(SCENARIOS_DIR / "fault_free.toml").with_overrides({"duration_s": 1.0})
simulate_flight(sc)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _fresh_process(cache_dir: str) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _FIRST_FLIGHT], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def _kernel_parts(sc) -> tuple[float, float, float]:
    """(set-up, random draws, compiled loop) CPU time [s] of one kernel flight."""
    n_steps = int(round(sc.flight.duration_s / sc.flight.sample_time_s))
    t0 = time.process_time()
    sim = AircraftSim.__new__(AircraftSim)
    sim._init_models(sc)
    t1 = time.process_time()
    dist = K.disturbances(sim, n_steps)
    noise = K.sensor_noise(sim, n_steps + 1)
    fault_u = K.fault_uniforms(sim, n_steps)
    cfg = K.config_array(sim)
    t2 = time.process_time()
    ap = np.array([float(sim.autopilot.wp), sim.autopilot.integral, sim.autopilot.v_filt])
    out = np.empty((len(K.OUT_KEYS), n_steps + 1))
    K.compiled_loop()(cfg, sim.params, sim.y, n_steps, np.ones(n_steps, bool), *dist, noise,
                      fault_u, ap, out)
    return t1 - t0, t2 - t1, time.process_time() - t2


def _timed(func, *args):
    """(result, wall [s], CPU [s])."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = func(*args)
    return out, time.perf_counter() - w0, time.process_time() - c0


def _compiled_steps(sc) -> list[dict]:
    """The samples of CompiledAircraftSim stepped through the flight (speed hold on)."""
    sim = CompiledAircraftSim(sc)
    rows = [sim.sample]
    while not sim.done:
        rows.append(sim.step())
    return rows


def _same_rows(rows: list[dict], flight) -> bool:
    return all(np.array_equal(np.array([r[k] for r in rows]), getattr(flight, t)[k])
               for t in ("telemetry", "truth") for k in getattr(flight, t))


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, t)[k], getattr(b, t)[k])
               for t in ("telemetry", "truth") for k in getattr(b, t))


def _range(xs: list[float], fmt: str = "{:.3f}") -> str:
    return (f"{fmt.format(min(xs))}-{fmt.format(max(xs))} "
            f"(median {fmt.format(statistics.median(xs))})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default=str(SCENARIOS_DIR / "fault_free.toml"))
    ap.add_argument("--no-compile", action="store_true", help="skip the fresh-process "
                    "compile timings")
    args = ap.parse_args()
    if not args.no_compile:
        with tempfile.TemporaryDirectory() as cache:
            imp_c, first_c = _fresh_process(cache)
            imp_w, first_w = _fresh_process(cache)
        print(f"fresh process, first 1 s flight: cold numba cache {first_c:.1f} s, cached "
              f"{first_w:.2f} s (imports {imp_c:.1f} / {imp_w:.1f} s apart)")
    sc = load_scenario(args.scenario).with_overrides({"duration_s": 3600.0 * args.hours})
    simulate_flight(sc.with_overrides({"duration_s": 1.0}))  # compile or load the kernel
    kern, steps, kern_cpu, steps_cpu, parts = [], [], [], [], []
    csteps, csteps_cpu = [], []
    equal = True
    for _ in range(args.repeats):
        a, wall, cpu = _timed(simulate_flight, sc)
        kern.append(wall)
        kern_cpu.append(cpu)
        b, wall, cpu = _timed(simulate_flight_steps, sc)
        steps.append(wall)
        steps_cpu.append(cpu)
        rows, wall, cpu = _timed(_compiled_steps, sc)
        csteps.append(wall)
        csteps_cpu.append(cpu)
        equal = equal and _same(a, b) and (len(csteps) > 1 or _same_rows(rows, a))
        parts.append(_kernel_parts(sc))
    hours = a.duration / 3600.0
    print(f"{sc.name}: {hours:.2f} flight hours, {args.repeats} repeats, "
          f"flights equal bit for bit: {equal}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores")
    for clock, k_t, s_t, c_t in (("wall", kern, steps, csteps),
                                 ("CPU", kern_cpu, steps_cpu, csteps_cpu)):
        k_h = [t / hours for t in k_t]
        s_h = [t / hours for t in s_t]
        c_h = [t / hours for t in c_t]
        print(f"  {clock} clock:")
        print(f"    kernel     {_range(k_h)} s per flight hour = "
              f"{_range([3600.0 / t for t in k_h], '{:,.0f}')} x real time (goal >= 20,000)")
        print(f"    step loop  {_range(s_h)} s per flight hour = "
              f"{_range([3600.0 / t for t in s_h], '{:,.0f}')} x real time")
        print(f"    speed-up   "
              f"{_range([s / k for s, k in zip(s_t, k_t, strict=True)], '{:.1f}')}")
        print(f"    compiled step loop {_range(c_h)} s per flight hour "
              f"({_range([1e6 * t / len(rows) for t in c_t], '{:.1f}')} us per step; "
              f"{_range([s / c for s, c in zip(s_t, c_t, strict=True)], '{:.1f}')}x the "
              "step loop)")
    for i, name in enumerate(("set-up (trim, filters, generators)", "random draws",
                              "compiled loop")):
        print(f"  kernel part, CPU: {name:36s} {_range([p[i] / hours for p in parts])} s/h")


if __name__ == "__main__":
    main()
