"""How often a host process exits cleanly after using each FMU (the issue-12 exit abort).

    python benchmarks/bench_exits.py                 # 50 fresh processes per host and FMU
    python benchmarks/bench_exits.py --runs 5 --fmus AirspeedDiagnoser

Hosts: the ``fmpy simulate`` command, a ``simulate_fmu`` script, a plain ``FMU2Slave`` loop
(free the instance, as a user's script does), the same loop without freeInstance, and a
libcosimpy execution.  Each process is fresh (nothing of airspeed_fdi imported before) and
runs the FMU for 300 s of flight at 0.1 s (past the diagnoser's 150 s settling, so its numba
kernels run).  Reports, per host and FMU, the exit codes counted (0 = clean, 134 = SIGABRT).
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import textwrap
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


HOSTS = ("fmpy simulate", "simulate_fmu", "FMU2Slave", "FMU2Slave (no free)", "libcosimpy")


def run(fmu: Path, host: str, runs: int, stop: float = 300.0) -> collections.Counter:
    """Exit codes of ``runs`` fresh processes (a signal N counts as 128 + N)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    codes: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as cwd:
        for _ in range(runs):
            proc = subprocess.run(command(host, fmu, stop), capture_output=True, env=env,
                                  cwd=cwd, timeout=900)
            codes[proc.returncode if proc.returncode >= 0 else 128 - proc.returncode] += 1
    return codes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--fmus", nargs="+", default=["AirspeedDiagnoser", "AirframeSim",
                                                       "Passthrough"])
    parser.add_argument("--hosts", nargs="+", default=list(HOSTS), choices=HOSTS)
    parser.add_argument("--stop", type=float, default=300.0, help="simulated time [s]")
    args = parser.parse_args()
    print(f"{'FMU':20s} {'host':22s} exit codes over {args.runs} fresh processes")
    for name in args.fmus:
        fmu = args.fmu_dir / f"{name}.fmu"
        for host in args.hosts:
            codes = run(fmu, host, args.runs, args.stop)
            text = ", ".join(f"{code}: {n}" for code, n in sorted(codes.items()))
            print(f"{name:20s} {host:22s} {text}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
