"""The composed system in three masters: ours (fmpy FMU2Slave, Jacobi), libcosim from the
.ssp, fmpy's SSP simulator from the .ssp.  Stated tolerances:

* libcosim: every output of both FMUs identical to ours (|difference| = 0), row for row
  (libcosim's row i is our row i + 1: it records after each step).
* fmpy.ssp: the airframe's outputs identical (same shift); the diagnoser's discrete outputs
  identical after the 150 s settle time and its estimates within SSP_ATOL below: fmpy starts
  every connector at 0.0, so the diagnoser's first sample is all zeros instead of the
  airframe's first sample, a perturbation the estimators forget over the settle time.
  The GLRT statistics (orders of magnitude above their thresholds) are not compared.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, project_env

from airspeed_fdi.cosim.system import system_master
from airspeed_fdi.fmi.variables import airframe_parameters

N_STEPS = 2000  # 200 s: settle (150 s), a pitot step at 160 s, its alarm and isolation
STEP = 0.1
CODES = {v.name: v for v in airframe_parameters()}
PARAMETERS = {"airframe": {"fault.type": CODES["fault.type"].item_value("pitot_step"),
                           "fault.onset_s": 160.0, "fault.magnitude": 8.0,
                           "flight.duration_s": 300.0, "flight.seed": 5}}
SETTLE = 1500  # rows (150 s)
SSP_ATOL = {"r1": 1e-3, "wind_speed": 1e-3, "v_gps2air": 1e-3, "wind_dir": 5e-3,
            "r2": 0.05, "r3": 0.05, "u_hat": 0.05, "v_thrust": 0.05, "r4": 0.5,
            "pitot_scale": 1e-5, "theta_uu": 2e-3}
DISCRETE = ("alarm", "fault_code", "adaptation_hold", "normal_restored", "input_ok")

EXTERNAL_SCRIPT = """
import json, os, sys
import numpy as np
from airspeed_fdi.cosim import external
run = {"libcosim": external.run_libcosim, "fmpy.ssp": external.run_fmpy_ssp}[sys.argv[1]]
out = run(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), json.loads(sys.argv[5]))
np.savez(sys.argv[6], **{f"{i}.{n}": v for i, t in out.items() for n, v in t.items()})
sys.stdout.flush()
# These masters free the FMUs their own way, leaving pythonfmu 0.7's interpreter state to
# the exit handlers, which delete it twice (see airspeed_fdi.cosim.fmu._finalize_pythonfmu):
# a fraction of such processes abort at exit after a correct run.  Leave without them.
os._exit(0)
"""


def run_external(master: str, ssp, tmp_path) -> dict[str, dict[str, np.ndarray]]:
    """Run ``master`` on the .ssp in a subprocess; {instance: {output: array}}."""
    npz = tmp_path / f"{master}.npz"
    proc = subprocess.run(
        [sys.executable, "-c", EXTERNAL_SCRIPT, master, str(ssp), str(N_STEPS), str(STEP),
         json.dumps(PARAMETERS), str(npz)],
        capture_output=True, text=True, env=project_env(), cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out: dict[str, dict[str, np.ndarray]] = {}
    with np.load(npz) as data:
        for key in data.files:
            inst, name = key.split(".", 1)
            out.setdefault(inst, {})[name] = data[key]
    return out


@pytest.fixture(scope="module")
def ours(fmu_dir):
    return system_master(fmu_dir).run(N_STEPS * STEP, PARAMETERS)


def test_our_master_detects_and_isolates_the_pitot_step(ours):
    diag = ours.outputs["diagnoser"]
    assert ours.time.size == N_STEPS + 1
    assert np.allclose(np.diff(ours.time), STEP, rtol=0, atol=1e-9)
    alarm = np.flatnonzero(diag["alarm"])
    assert alarm.size and 160.0 < ours.time[alarm[0]] < 170.0
    assert diag["fault_code"][-1] == 1


def test_libcosim_matches_our_master_exactly(ours, system_ssp, tmp_path):
    got = run_external("libcosim", system_ssp, tmp_path)
    for inst, table in ours.outputs.items():
        for name, values in table.items():
            theirs = got[inst][name]
            assert theirs.shape == (N_STEPS,), (inst, name)
            assert np.array_equal(values[1:].astype(float), theirs.astype(float)), \
                f"{inst}.{name}: max |difference| " \
                f"{np.max(np.abs(values[1:].astype(float) - theirs.astype(float)))}"


def test_fmpy_ssp_matches_our_master_within_the_stated_tolerance(ours, system_ssp, tmp_path):
    got = run_external("fmpy.ssp", system_ssp, tmp_path)
    assert got["time"]["time"].size == N_STEPS  # (n - 1/2) h keeps fmpy's float loop exact
    for name, values in ours.outputs["airframe"].items():
        assert np.array_equal(values[1:], got["airframe"][name]), name
    diag, theirs = ours.outputs["diagnoser"], got["diagnoser"]
    for name in DISCRETE:
        assert np.array_equal(diag[name][1 + SETTLE:], theirs[name][SETTLE:]), name
    for name, atol in SSP_ATOL.items():
        dev = np.max(np.abs(diag[name][1 + SETTLE:] - theirs[name][SETTLE:]))
        assert dev <= atol, f"{name}: {dev:.3g} > {atol:g}"
    # before the settle time the all-zero first sample shows (the documented fmpy.ssp limit)
    assert np.max(np.abs(diag["u_hat"][1:101] - theirs["u_hat"][:100])) > 1.0


def test_ssp_declares_both_fmus_and_the_connections_by_name(system_ssp):
    from fmpy.ssp.ssd import find_components, read_ssd

    ssd = read_ssd(str(system_ssp), validate=True)  # against the SSP 1.0 schema
    names = {c.name: c.source for c in find_components(ssd.system)}
    assert names == {"airframe": "resources/AirframeSim.fmu",
                     "diagnoser": "resources/AirspeedDiagnoser.fmu"}
    from airspeed_fdi.signals import INPUT_NAMES

    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}
    assert pairs == {("airframe", n, "diagnoser", n) for n in INPUT_NAMES}
    assert {u.name for u in ssd.units} >= {"m/s", "rad", "1/s", "m"}
