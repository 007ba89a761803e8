"""Both FMUs in a fresh virtual environment with only numpy, scipy and fmpy (the host):
this project is not installed there, so the ``airspeed_fdi`` package inside the FMUs'
resources/ is what runs, without numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version

import numpy as np
import pytest
from conftest import ROOT

from airspeed_fdi.check import compare, read_csv

REFERENCE = ROOT / "tests" / "reference"

SCRIPT = """
import json, sys
import numpy as np
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave

def instance(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v for v in md.modelVariables}

try:
    import airspeed_fdi
    raise SystemExit(f"airspeed_fdi is importable here: {airspeed_fdi.__path__}")
except ImportError:
    pass
diagnoser_path, airframe_path, input_csv, out_json = sys.argv[1:5]
fmu, var = instance(diagnoser_path, "diagnoser")
data = np.genfromtxt(input_csv, delimiter=",", names=True)
inputs = [n for n in data.dtype.names if n != "time"]
real_in = [var[n].valueReference for n in inputs if var[n].type == "Real"]
bool_in = [var[n].valueReference for n in inputs if var[n].type == "Boolean"]
outputs = [v for v in var.values() if v.causality == "output"]
getters = {"Real": fmu.getReal, "Integer": fmu.getInteger, "Boolean": fmu.getBoolean}
rows = {v.name: [] for v in outputs}
for k in range(data.size):
    fmu.setReal(real_in, [float(data[n][k]) for n in inputs if var[n].type == "Real"])
    fmu.setBoolean(bool_in, [bool(data[n][k]) for n in inputs if var[n].type == "Boolean"])
    fmu.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
    for v in outputs:
        rows[v.name].append(float(getters[v.type]([v.valueReference])[0]))
fmu.terminate()
fmu.freeInstance()
sim, avar = instance(airframe_path, "airframe")
v_pitot = []
for k in range(300):
    sim.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
    v_pitot.append(sim.getReal([avar["v_pitot"].valueReference])[0])
sim.terminate()
sim.freeInstance()
json.dump({"diagnoser": rows, "v_pitot": v_pitot}, open(out_json, "w"))
print("ok")
"""


@pytest.mark.slow
def test_fmus_run_in_a_venv_without_this_project(fmu_dir, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    pins = [f"{p}=={version(p)}" for p in ("numpy", "scipy", "fmpy")]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run([str(python), "-m", "pip", "install", "--quiet",
                    "--disable-pip-version-check", *pins],
                   check=True, capture_output=True, text=True, env=env, timeout=900)
    out = tmp_path / "out.json"
    case = "pitot_step"
    proc = subprocess.run(
        [str(python), "-c", SCRIPT, str(fmu_dir / "AirspeedDiagnoser.fmu"),
         str(fmu_dir / "AirframeSim.fmu"), str(REFERENCE / f"{case}_in.csv"), str(out)],
        capture_output=True, text=True, env={**env, "PYTHONNOUSERSITE": "1"},
        cwd=tmp_path, timeout=900)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), \
        proc.stdout[-3000:] + proc.stderr[-3000:]
    got = json.loads(out.read_text())
    reference = read_csv(REFERENCE / f"{case}_ref.csv")
    actual = {"time": reference["time"],
              **{n: np.concatenate([[reference[n][0]], v]) for n, v in got["diagnoser"].items()}}
    kinds = {n: "Boolean" if n in ("alarm", "adaptation_hold", "normal_restored", "input_ok")
             else "Integer" if n == "fault_code" else "Real" for n in got["diagnoser"]}
    assert compare(actual, reference, kinds, list(kinds), rtol=1e-6, atol=1e-9,
                   time_tol=0.1) == []
    v_pitot = np.asarray(got["v_pitot"])
    assert v_pitot.shape == (300,) and 40.0 < v_pitot.mean() < 60.0  # trimmed at 50 m/s
