"""The FMUs as a new user drives them with plain fmpy (each in a fresh process, because
pythonfmu keeps one ``airspeed_fdi`` per process): fmpy's defaults, errors as fmi2Error,
tunable and fixed parameters, repeated simulations, clean exits.

The exit counts over 50 processes per host are in ``benchmarks/bench_exits.py``; here a
small count per host kind on every run.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import ROOT, project_env

REF = ROOT / "tests" / "reference"


def run_script(code: str, *args: str, timeout: float = 300.0,
               env_extra: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter that has not imported airspeed_fdi."""
    env = project_env(**(env_extra or {}))
    env.pop("PYTHONPATH", None)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=str(Path(ROOT).parent))


def test_fmpy_defaults_reproduce_reference(diagnoser_fmu: Path) -> None:
    """simulate_fmu(fmu, input=X_in) with nothing else set gives X_ref.csv (0.1 s rows)."""
    proc = run_script("""
        import sys, numpy as np, fmpy
        from fmpy.util import read_csv
        fmu, ref_dir = sys.argv[1], sys.argv[2]
        for case in ("fault_free", "pitot_step"):
            res = fmpy.simulate_fmu(fmu, input=read_csv(f"{ref_dir}/{case}_in.csv"))
            ref = read_csv(f"{ref_dir}/{case}_ref.csv")
            assert len(res) == len(ref), (case, len(res), len(ref))
            assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-9)
            for name in ref.dtype.names[1:]:
                a, b = np.asarray(res[name], float), np.asarray(ref[name], float)
                assert np.allclose(a, b, rtol=1e-9, atol=1e-9), (case, name)
            print(case, "ok", int(res["alarm"].max()))
    """, str(diagnoser_fmu), str(REF))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "fault_free ok 0" in proc.stdout and "pitot_step ok 1" in proc.stdout


@pytest.mark.parametrize("bad, needle", [
    ({"gamma1": -5.0}, "DiagnoserConfig.gamma1: must be >= 1.0, got -5.0"),
    ({"alarm_rule": "bogus"}, "DiagnoserConfig.alarm_rule: 'bogus' is not one of"),
    ({"glrt_window": 2}, "DiagnoserConfig.glrt_window: must be >= 3, got 2"),
])
def test_invalid_parameter_is_fmi2error(diagnoser_fmu: Path, bad: dict, needle: str) -> None:
    proc = run_script(f"""
        import sys, fmpy
        from fmpy.fmi1 import FMICallException
        try:
            fmpy.simulate_fmu(sys.argv[1], start_values={bad!r}, stop_time=1.0)
        except FMICallException as exc:
            print("status", exc.status, exc)
        else:
            print("no exception")
    """, str(diagnoser_fmu))
    assert proc.returncode == 0, proc.stderr
    assert "status 3" in proc.stdout and "fmi2ExitInitializationMode" in proc.stdout
    assert needle in proc.stdout  # fmpy's default logger prints the FMU's message


SLAVE_LOOP = """
    import sys, math
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy.fmi1 import calloc, free
    from fmpy.logging import addLoggerProxy
    from ctypes import byref
    fmu = sys.argv[1]
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []
    def logger(env, name, status, category, message):
        messages.append(message.decode())
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))  # formats the variadic message
    s.instantiate(loggingOn=False, callbacks=callbacks)
    s.setupExperiment(startTime=0.0)
    s.setReal([vr["settle_time"], vr["gamma1"]], [0.0, 1.0])  # before initialisation: any
    # the paper's statistic L_G >= 1 makes g1 >= gamma1 = 1 on any input (the shipped v2
    # statistic is normalised and starts at 0)
    s.setString([vr["detection"]], ["paper"])
    s.enterInitializationMode()
    s.exitInitializationMode()
    def status(call, *args):
        try:
            call(*args)
            return 0
        except FMICallException as exc:
            return exc.status
"""


def test_tunable_fixed_and_refused_steps(diagnoser_fmu: Path) -> None:
    """gamma1 is tunable and takes effect; mass is fixed (fmi2Error, unchanged); a negative
    step is fmi2Error and the next valid step is fmi2OK."""
    proc = run_script(SLAVE_LOOP + """
    reals = [vr[n] for n in ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p")]
    sample = [50.0, 48.0, 0.3, 0.05, 75.0, 0.05, 300.0]
    t = 0.0
    for k in range(40):
        s.setReal(reals, [x + 0.01 * math.sin(k) for x in sample])
        s.doStep(currentCommunicationPoint=t, communicationStepSize=0.1); t += 0.1
    print("d1 before", s.getBoolean([vr["d1"]])[0])
    print("fixed", status(s.setReal, [vr["mass"]], [10.0]), s.getReal([vr["mass"]])[0])
    print("tune", status(s.setReal, [vr["gamma1"]], [1e30]), s.getReal([vr["gamma1"]])[0])
    print("bad tune", status(s.setReal, [vr["gamma1"]], [-1.0]), s.getReal([vr["gamma1"]])[0])
    print("negative step", status(s.doStep, t, -0.1))
    s.setReal(reals, sample)
    print("next step", status(s.doStep, t, 0.1))
    print("d1 after", s.getBoolean([vr["d1"]])[0])
    print("messages", " | ".join(messages))
    s.terminate(); s.freeInstance()
    """, str(diagnoser_fmu))
    out = proc.stdout
    assert proc.returncode == 0, out + proc.stderr
    assert "fixed 3 70.0" in out
    assert "tune 0 1e+30" in out
    assert "bad tune 3 1e+30" in out
    assert "negative step 3" in out and "next step 0" in out
    # g1 >= gamma1 = 1 held before; g1 >= 1e30 cannot: the new threshold is in effect
    assert "d1 before 1" in out and "d1 after 0" in out
    assert "parameter 'mass' is fixed" in out and "tunable: gamma1, gamma2, gamma3, " \
        "gamma_clog, hold_fraction, threshold_clog_variance_drop" in out
    assert "DiagnoserConfig.gamma1: must be >= 1.0" in out


def test_airframe_twice_per_process(airframe_fmu: Path) -> None:
    """The second simulate_fmu of AirframeSim reads its aircraft model from its own
    extraction (the first one is deleted by then)."""
    proc = run_script("""
        import sys, fmpy
        for _ in range(3):
            r = fmpy.simulate_fmu(sys.argv[1], stop_time=20.0, output_interval=0.1)
            print("rows", len(r))
    """, str(airframe_fmu))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.split().count("201") == 3, proc.stdout


def bench_exits() -> object:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_exits
    finally:
        sys.path.pop(0)
    return bench_exits


@pytest.mark.parametrize("host", ["fmpy simulate", "simulate_fmu", "FMU2Slave",
                                  "FMU2Slave (no free)", "libcosimpy", "C host (no finalize)"])
def test_hosts_exit_cleanly(host: str, diagnoser_fmu: Path, airframe_fmu: Path) -> None:
    """A few fresh processes per host kind and FMU exit 0 (50 each: bench_exits.py).  20 s
    of flight: the diagnoser's kernels are compiled and run by the instantiate warm-up.
    The C host that does not call finalizePythonInterpreter() is the deterministic case of
    the former exit abort: with pythonfmu's own exit path (the FMUs of c93ed56) the
    diagnoser's host aborted in 5 of 5 runs (``free(): corrupted unsorted chunks``); the
    Python hosts aborted in about 1 of 50 (valgrind test below)."""
    bench = bench_exits()
    if host == "libcosimpy":
        pytest.importorskip("libcosimpy")
    if host.startswith("C host") and bench.c_host_available():
        pytest.skip(bench.c_host_available())
    for fmu, runs in ((diagnoser_fmu, 2), (airframe_fmu, 1)):
        failures: list[str] = []
        codes = bench.run(fmu, host, runs, stop=20.0, failures=failures)
        assert codes == {0: runs}, (fmu.name, host, dict(codes), failures)


@pytest.mark.slow
def test_exit_path_has_no_invalid_memory_access(passthrough_fmu: Path, tmp_path: Path) -> None:
    """The exit abort's cause, deterministically: pythonfmu 0.7 resets its static interpreter
    state (a std::shared_ptr) from an ELF destructor after the C++ static destructor already
    freed it, a use-after-free at every exit that aborts only when the freed chunk's
    neighbours make glibc notice (1 in 50 runs here).  valgrind sees the access every time;
    with the status shim's exit handler there is none.  The passthrough FMU (no numba: fast
    under valgrind) has the same binary and the same exit path as the others."""
    import shutil

    if shutil.which("valgrind") is None:
        pytest.skip("valgrind not installed")
    code = bench_exits().command("FMU2Slave", passthrough_fmu, 2.0)
    log = tmp_path / "valgrind.log"
    env = project_env(PYTHONMALLOC="malloc")
    env.pop("PYTHONPATH", None)
    proc = subprocess.run(["valgrind", "--error-exitcode=0", f"--log-file={log}",
                           "--num-callers=12", *code], capture_output=True, text=True,
                          timeout=600, env=env, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    records = valgrind_records(log.read_text())
    assert any("ERROR SUMMARY" in r for r in records)  # valgrind ran to the end
    bad = [r for r in records if r.startswith("Invalid")
           and ("_pythonfmu.so" in r or "finalizePythonInterpreter" in r)]
    assert not bad, "invalid access in pythonfmu's exporter:\n" + "\n\n".join(bad)[:4000]


def valgrind_records(text: str) -> list[str]:
    """valgrind's log as its records (the lines between two empty ``==pid==`` lines), without
    the ``==pid==`` prefixes."""
    records, current = [], []
    for line in text.splitlines():
        body = re.sub(r"^==\d+== ?", "", line)
        if body.strip():
            current.append(body)
        elif current:
            records.append("\n".join(current))
            current = []
    if current:
        records.append("\n".join(current))
    return records


def test_fmus_ship_the_compiled_kernels_and_load_them(diagnoser_fmu: Path, airframe_fmu: Path,
                                                      tmp_path: Path) -> None:
    """A machine with an empty kernel cache (a fresh NUMBA_CACHE_DIR) instantiates both FMUs
    without compiling: the kernels come from the seed in resources/numba_seed (loaded, not
    compiled: numba's dispatcher statistics), and the user's cache is filled from it."""
    pytest.importorskip("numba")
    proc = run_script("""
        import sys, shutil
        from fmpy import read_model_description, extract
        from fmpy.fmi2 import FMU2Slave
        for fmu in sys.argv[1:3]:
            md = read_model_description(fmu)
            d = extract(fmu)
            s = FMU2Slave(guid=md.guid, unzipDirectory=d,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
            s.instantiate(); s.setupExperiment(startTime=0.0)
            s.enterInitializationMode(); s.exitInitializationMode()
            s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
            s.terminate(); s.freeInstance()
        from numba.core.registry import CPUDispatcher
        import gc
        hits = misses = 0
        for obj in gc.get_objects():
            if isinstance(obj, CPUDispatcher) and "airspeed_fdi" in obj.py_func.__module__:
                hits += sum(obj.stats.cache_hits.values())
                misses += sum(obj.stats.cache_misses.values())
        print("hits", hits, "misses", misses)
    """, str(diagnoser_fmu), str(airframe_fmu), env_extra={"NUMBA_CACHE_DIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    hits, misses = (int(w) for w in proc.stdout.split()[1::2])
    assert misses == 0 and hits >= 3, proc.stdout
    folders = sorted(p.name.rsplit("-", 1)[0] for p in tmp_path.iterdir())
    assert folders == ["airspeed_fdi", "airspeed_fdi-plant"], folders


FIRST_DETECTION_SCRIPT = """
    import gc, sys, time
    from fmpy import read_model_description, extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.util import read_csv
    fmu, trace, detection = sys.argv[1], sys.argv[2], sys.argv[3]
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}
    names = ["v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p"]
    data = read_csv(trace)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
    s.instantiate(); s.setupExperiment(startTime=0.0); s.enterInitializationMode()
    if detection != start["detection"]:  # the host switches the scheme before initialising
        s.setString([vr["detection"]], [detection])
    s.exitInitializationMode()

    def census():
        from numba.core.registry import CPUDispatcher
        return {o.py_func.__qualname__: (len(o.overloads),
                                         sum(o.stats.cache_misses.values()))
                for o in gc.get_objects()
                if isinstance(o, CPUDispatcher) and "airspeed_fdi" in o.py_func.__module__}

    ready = census()
    refs, g = [vr[n] for n in names], [vr["g1"], vr["g2"], vr["g3"]]
    first = round(float(start["settle_time"]) / 0.1)  # the first detection step
    worst, moved = 0.0, 0.0
    for k in range(first + 20):
        s.setReal(refs, [float(data[n][k]) for n in names])
        t0 = time.perf_counter()
        s.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
        if k >= first:
            worst = max(worst, time.perf_counter() - t0)
            moved = max(moved, *(abs(x - y) for x, y in zip(s.getReal(g), g0)))
        g0 = s.getReal(g)
    after = census()
    changed = {n: (ready.get(n), c) for n, c in after.items() if c != ready.get(n) or c[1]}
    print("dispatchers", len(after), "changed", changed, "moved", moved, "worst_ms",
          1e3 * worst)
"""


@pytest.mark.parametrize("detection", ["v2", "paper"])
def test_first_detection_step_does_not_compile(detection: str, tmp_path: Path,
                                               diagnoser_fmu: Path) -> None:
    """Issue 12 (no stall in a run): on a machine with an empty kernel cache, the steps
    through the first detection steps (after settle_time) compile nothing and load nothing:
    every kernel they call was loaded from the FMU's seed at instantiation or
    initialisation.  For the shipped (v2) FMU and the shipped FMU switched to detection =
    "paper" before initialisation (warmed up in exitInitializationMode).  ~2 s each."""
    pytest.importorskip("numba")
    fmu = diagnoser_fmu
    proc = run_script(FIRST_DETECTION_SCRIPT, str(fmu), str(REF / "pitot_step_in.csv"),
                      detection, env_extra={"NUMBA_CACHE_DIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    words = proc.stdout.split()
    assert int(words[1]) >= 3, proc.stdout  # the kernels are numba dispatchers here
    assert words[3] == "{}", proc.stdout  # no overload added, no cache miss, anywhere
    assert float(words[5]) > 0.0, proc.stdout  # the detectors ran: the statistics moved


def test_numba_blas_probe_without_scipy_linalg_changes_nothing_for_numba_or_the_host() -> None:
    """The diagnoser's warm-up lets numba's BLAS probe find scipy's Cython BLAS/LAPACK
    without importing the scipy.linalg package (0.15-0.2 s of a warm instantiation):
    inside, numba starts its target with BLAS found and scipy.linalg not imported; after,
    the host's ``import scipy.linalg.cython_blas`` gives the same module, as an attribute
    of the package, and numba's BLAS-backed np.dot works."""
    pytest.importorskip("numba")
    proc = run_script("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from airspeed_fdi_fmu_support import numba_blas_probe_without_scipy_linalg
        with numba_blas_probe_without_scipy_linalg():
            blas = sys.modules.get("scipy.linalg.cython_blas")
            from numba.np import arraymath  # numba's probe, as at its first compile
            print("inside", arraymath._HAVE_BLAS, "scipy.linalg" in sys.modules,
                  blas is not None)
        print("after", "scipy.linalg.cython_blas" in sys.modules)
        import numpy as np, numba, scipy.linalg.cython_blas
        print("same", scipy.linalg.cython_blas is blas,
              float(numba.njit(lambda a, b: np.dot(a, b))(np.eye(3), np.ones(3)).sum()))
    """, str(ROOT / "fmu_src"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.split() == ["inside", "True", "False", "True", "after", "False",
                                   "same", "True", "3.0"], proc.stdout
