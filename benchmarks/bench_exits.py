"""How often a host process exits cleanly after using each FMU (the issue-12 exit abort).

    python benchmarks/bench_exits.py                 # 50 fresh processes per host and FMU
    python benchmarks/bench_exits.py --runs 5 --fmus AirspeedDiagnoser
    python benchmarks/bench_exits.py --round-robin --jsonl exits.jsonl --resume
                                                     # interruptible: rerun to continue

Hosts: the ``fmpy simulate`` command, a ``simulate_fmu`` script, a plain ``FMU2Slave`` loop
(free the instance, as a user's script does), the same loop without freeInstance, a
libcosimpy execution, and the C host of tests/c_host (dlopen + fmi2* calls, as a Modelica
tool loads an FMU; libpython preloaded) with and without the ``finalizePythonInterpreter()``
call the README documents.  Each process is fresh (nothing of airspeed_fdi imported before,
the FMU extracted anew) and runs the FMU for 300 s of flight at 0.1 s (past the diagnoser's
150 s settling, so its numba kernels run).  Reports, per host and FMU, the exit codes
counted (0 = clean, 134 = SIGABRT) and the wall time per process.
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INPUT = ROOT / "tests" / "reference" / "fault_free_in.csv"

SCRIPTS = {
    "simulate_fmu": """
        import sys, fmpy
        from fmpy.util import read_csv
        fmu, inp, stop = sys.argv[1], sys.argv[2], float(sys.argv[3])
        kw = {"input": read_csv(inp)} if "Diagnoser" in fmu else {"output_interval": 0.1}
        fmpy.simulate_fmu(fmu, stop_time=stop, **kw)
    """,
    "FMU2Slave": """
        import sys, shutil
        from fmpy import read_model_description, extract
        from fmpy.fmi2 import FMU2Slave
        fmu = sys.argv[1]
        md = read_model_description(fmu)
        d = extract(fmu)
        s = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
        s.instantiate(); s.setupExperiment(startTime=0.0)
        s.enterInitializationMode(); s.exitInitializationMode()
        vr = [v.valueReference for v in md.modelVariables if v.name in ("v_pitot", "v_gps")]
        for k in range(round(float(sys.argv[3]) / 0.1)):
            if vr:
                s.setReal(vr, [50.0 + 0.1 * (k % 7), 48.0 + 0.1 * (k % 5)])
            s.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)
        FREE
    """,
    "libcosimpy": """
        import sys
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimSlave import CosimLocalSlave
        ex = CosimExecution.from_step_size(step_size=int(0.1e9))
        ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name="a"))
        ex.simulate_until(target_time=round(float(sys.argv[3]) * 1e9))
    """,
}


def command(host: str, fmu: Path, stop: float = 300.0) -> list[str]:
    """The command line of one fresh host process running ``fmu`` for ``stop`` seconds."""
    if host == "fmpy simulate":
        fmpy = Path(sys.executable).with_name("fmpy")
        args = ["--input-file", str(INPUT)] if "Diagnoser" in fmu.name else [
            "--output-interval", "0.1"]
        return [str(fmpy), "simulate", str(fmu), "--stop-time", f"{stop:g}", *args,
                "--output-file", os.devnull if os.name != "nt" else "NUL"]
    name = "FMU2Slave" if host.startswith("FMU2Slave") else host
    code = textwrap.dedent(SCRIPTS[name])
    free = "s.terminate(); s.freeInstance(); shutil.rmtree(d, ignore_errors=True)"
    code = code.replace("FREE", "pass" if host == "FMU2Slave (no free)" else free)
    return [sys.executable, "-c", code, str(fmu), str(INPUT), f"{stop:g}"]


C_HOSTS = ("C host", "C host (no finalize)")
HOSTS = ("fmpy simulate", "simulate_fmu", "FMU2Slave", "FMU2Slave (no free)", "libcosimpy",
         *C_HOSTS)
C_HOST_SOURCE = ROOT / "tests" / "c_host" / "fmi2_host.c"


def libpython() -> Path | None:
    """This interpreter's shared libpython (a C host preloads it), or None."""
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    if not libdir or not name or not name.endswith(".so"):
        return None
    path = Path(libdir) / name
    return path if path.is_file() else None


def c_host_available() -> str | None:
    """None if the C host can run here, else why not."""
    if not (shutil.which("gcc") or shutil.which("cc")):
        return "no C compiler (gcc/cc)"
    if libpython() is None:
        return "this Python has no shared libpython"
    return None


def compile_c_host(folder: Path) -> Path:
    """tests/c_host/fmi2_host.c compiled into ``folder``."""
    exe = folder / "fmi2_host"
    compiler = shutil.which("gcc") or shutil.which("cc")
    subprocess.run([compiler, "-std=c99", "-O1", "-Wall", "-o", str(exe), str(C_HOST_SOURCE),
                    "-ldl"], check=True, capture_output=True, text=True)
    return exe


def c_host_env(no_finalize: bool) -> dict[str, str]:
    """What a non-Python host needs for a pythonfmu FMU (README), and nothing else."""
    import scipy

    env = {"LD_PRELOAD": str(libpython()), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": str(Path(scipy.__file__).resolve().parents[1]),
           "PYTHONNOUSERSITE": "1", "PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/")}
    if "NUMBA_CACHE_DIR" in os.environ:
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    if no_finalize:
        env["FMI2_HOST_NO_FINALIZE"] = "1"
    return env


def c_host_command(exe: Path, fmu: Path, stop: float, workdir: Path) -> list[str]:
    """The C host's command line for ``fmu`` (extracted into ``workdir`` anew) over ``stop`` s:
    the diagnoser's and passthrough's inputs from the fault-free reference, AirframeSim's
    speed hold on; one real output read back per step."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unzipped = workdir / "fmu"
    shutil.rmtree(unzipped, ignore_errors=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    variables = {v.name: v for v in md.modelVariables}
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    reals = [v.name for v in inputs if v.type == "Real"]
    bools = [v.name for v in inputs if v.type == "Boolean"]
    out = next(v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real")
    rows = round(stop / 0.1)
    if reals:
        from fmpy.util import read_csv

        data = read_csv(str(INPUT))[:rows]
        table = [[float(r["time"]), *(float(r[n]) for n in reals), *(int(r[n]) for n in bools)]
                 for r in data]
    else:
        table = [[k * 0.1, *(1 for _ in bools)] for k in range(rows)]
    (workdir / "in.txt").write_text("".join(" ".join(map(repr, row)) + "\n" for row in table))
    vrs = [variables[n].valueReference for n in (*reals, *bools, out)]
    library = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return [str(exe), str(library), (unzipped / "resources").as_uri(), md.guid,
            str(workdir / "in.txt"), str(workdir / "out.txt"), str(len(reals)),
            str(len(bools)), "1", "0", "0", *map(str, vrs)]


def read_jsonl(jsonl: Path) -> list[dict]:
    """The results appended to ``jsonl`` by earlier round-robin runs (none if missing)."""
    import json

    if not jsonl.is_file():
        return []
    return [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]


def round_robin(fmus: list[Path], hosts: list[str], runs: int, stop: float,
                jsonl: Path | None = None, resume: bool = False,
                times: dict[tuple[str, str], list[float]] | None = None,
                ) -> dict[tuple[str, str], collections.Counter]:
    """Rounds of one fresh process per (FMU, host) until each pair has ``runs``: stopped at
    any time, every pair has been run about equally often.  Each result is appended to
    ``jsonl`` as it comes; with ``resume`` the results already in ``jsonl`` count (a pair
    that has ``runs`` is not run again).  The wall time of each process is appended to
    ``times[(fmu stem, host)]`` when given (the resumed ones too)."""
    import json

    counts: dict[tuple[str, str], collections.Counter] = {
        (f.stem, h): collections.Counter() for f in fmus for h in hosts}
    times = {} if times is None else times
    for key in counts:
        times.setdefault(key, [])
    if resume and jsonl is not None:
        for rec in read_jsonl(jsonl):
            key = (rec["fmu"], rec["host"])
            if key in counts:
                counts[key][rec["exit"]] += 1
                times[key].append(rec["s"])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    with tempfile.TemporaryDirectory() as cwd:
        exe = compile_c_host(Path(cwd)) if any(h in C_HOSTS for h in hosts) else None
        r = 0
        while any(sum(c.values()) < runs for c in counts.values()):
            for fmu in fmus:
                for host in hosts:
                    if sum(counts[(fmu.stem, host)].values()) >= runs:
                        continue
                    code, wall, stderr = one_process(host, fmu, stop, exe, cwd, env)
                    counts[(fmu.stem, host)][code] += 1
                    times[(fmu.stem, host)].append(wall)
                    if jsonl is not None:
                        with jsonl.open("a") as fh:
                            fh.write(json.dumps({
                                "round": r, "fmu": fmu.stem, "host": host, "exit": code,
                                "s": round(wall, 2),
                                "stderr": stderr[-300:] if code else ""}) + "\n")
            r += 1
    return counts


def run(fmu: Path, host: str, runs: int, stop: float = 300.0,
        times: list[float] | None = None,
        failures: list[str] | None = None) -> collections.Counter:
    """Exit codes of ``runs`` fresh processes (a signal N counts as 128 + N); the wall time
    of each is appended to ``times`` and the stderr tail of each non-zero exit to
    ``failures`` when given."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    codes: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as cwd:
        exe = compile_c_host(Path(cwd)) if host in C_HOSTS else None
        for _ in range(runs):
            code, wall, stderr = one_process(host, fmu, stop, exe, cwd, env)
            if times is not None:
                times.append(wall)
            codes[code] += 1
            if code != 0 and failures is not None:
                failures.append(f"{fmu.name} {host} exit {code}: {stderr[-400:]}")
    return codes


def one_process(host: str, fmu: Path, stop: float, exe: Path | None, cwd: str,
                env: dict[str, str]) -> tuple[int, float, str]:
    """(exit code, wall [s], stderr) of one fresh ``host`` process running ``fmu`` for
    ``stop`` s of flight (a signal N counts as 128 + N); ``exe`` the compiled C host."""
    if host in C_HOSTS:
        cmd = c_host_command(exe, fmu, stop, Path(cwd))
        host_env = c_host_env(no_finalize=host == "C host (no finalize)")
    else:
        cmd, host_env = command(host, fmu, stop), env
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, env=host_env, cwd=cwd, timeout=900)
    wall = time.perf_counter() - start
    code = proc.returncode if proc.returncode >= 0 else 128 - proc.returncode
    return code, wall, proc.stderr.decode(errors="replace")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--fmus", nargs="+", default=["AirspeedDiagnoser", "AirframeSim",
                                                       "Passthrough"])
    parser.add_argument("--hosts", nargs="+", default=list(HOSTS), choices=HOSTS)
    parser.add_argument("--stop", type=float, default=300.0, help="simulated time [s]")
    parser.add_argument("--round-robin", action="store_true",
                        help="one process per (FMU, host) per round instead of host by host")
    parser.add_argument("--jsonl", type=Path, default=None,
                        help="with --round-robin: append each process's result here")
    parser.add_argument("--resume", action="store_true",
                        help="with --round-robin --jsonl: count the results already in the "
                             "file and run each pair only up to --runs")
    args = parser.parse_args()
    hosts = list(args.hosts)
    why = c_host_available()
    if why is not None and any(h in C_HOSTS for h in hosts):
        print(f"skipping the C hosts: {why}")
        hosts = [h for h in hosts if h not in C_HOSTS]
    if "libcosimpy" in hosts:
        try:
            import libcosimpy  # noqa: F401
        except ImportError:
            print("skipping libcosimpy: not installed")
            hosts.remove("libcosimpy")
    if args.round_robin:
        times: dict[tuple[str, str], list[float]] = {}
        counts = round_robin([args.fmu_dir / f"{n}.fmu" for n in args.fmus], hosts,
                             args.runs, args.stop, args.jsonl, args.resume, times)
        print(f"{'FMU':20s} {'host':22s} exit codes (round robin)        s/process (min-max)")
        for (name, host), codes in counts.items():
            text = ", ".join(f"{code}: {n}" for code, n in sorted(codes.items()))
            wall = times[(name, host)]
            print(f"{name:20s} {host:22s} {text:30s} {min(wall):.1f}-{max(wall):.1f}")
        total = sum(counts.values(), collections.Counter())
        print(f"all: {', '.join(f'{code}: {n}' for code, n in sorted(total.items()))}")
        if args.jsonl is not None:
            for rec in read_jsonl(args.jsonl):
                if rec["exit"] and (rec["fmu"], rec["host"]) in counts:
                    print(f"{rec['fmu']} {rec['host']} exit {rec['exit']}: {rec['stderr']}")
        return 0 if set(total) <= {0} else 1
    print(f"{'FMU':20s} {'host':22s} exit codes over {args.runs} fresh processes   "
          f"s/process (min-max)")
    failures: list[str] = []
    total = collections.Counter()
    for name in args.fmus:
        fmu = args.fmu_dir / f"{name}.fmu"
        for host in hosts:
            times: list[float] = []
            codes = run(fmu, host, args.runs, args.stop, times, failures)
            total.update(codes)
            text = ", ".join(f"{code}: {n}" for code, n in sorted(codes.items()))
            print(f"{name:20s} {host:22s} {text:30s} {min(times):.1f}-{max(times):.1f}",
                  flush=True)
    print(f"all: {', '.join(f'{code}: {n}' for code, n in sorted(total.items()))}")
    for text in failures:
        print(text)
    return 0 if set(total) <= {0} else 1


if __name__ == "__main__":
    sys.exit(main())
