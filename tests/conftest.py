"""Session fixtures: the project's FMUs, built once per test session in a subprocess.

``build_fmu.py`` runs in its own process (FMI_NOTES trap 2: pythonfmu's builder imports the
slave modules, and a module stays cached in the process that imported it).  The FMUs and
the SSP go to a session temporary folder, so a test run never touches build/ or models/.

Hypothesis runs under the ``ci`` profile unless ``HYPOTHESIS_PROFILE`` names another: examples
derived from each test's name (``derandomize``), no example database, no deadline, so a
property test gives the same verdict on every machine and every run.  ``HYPOTHESIS_PROFILE=dev``
explores new random examples (and remembers failing ones in .hypothesis/).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ROOT = Path(__file__).resolve().parents[1]
FMU_NAMES = ("AirspeedDiagnoser", "AirframeSim", "Passthrough")


def project_env(**extra: str) -> dict[str, str]:
    """The environment for a subprocess that imports this checkout's ``airspeed_fdi``."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path, "PYTHONDONTWRITEBYTECODE": "1", **extra}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with AirspeedDiagnoser.fmu, AirframeSim.fmu, Passthrough.fmu, AirspeedFDI.ssp."""
    dest = tmp_path_factory.mktemp("fmus")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "--dest", str(dest),
         "--ssp", str(dest / "AirspeedFDI.ssp"), "--only", *FMU_NAMES],
        capture_output=True, text=True, env=project_env(), cwd=ROOT, timeout=600)
    if proc.returncode != 0:
        pytest.fail(f"build_fmu.py failed (exit {proc.returncode}):\n{proc.stdout}\n"
                    f"{proc.stderr}")
    return dest


V2_CONFIG = ROOT / "models" / "diagnoser_banshee.toml"  #: the shipped v2 configuration
#: the provisional v2 operating point of examples/calibrate_v2.py (Huber c 1.345, hold at 0.5
#: of the thresholds, no turn gate, thresholds 1.25 x the largest floated statistic of 9.4
#: fault-free hours, nats): a sensitive point at which every fault family of the reference
#: flights raises its alarm (the preset's tail-fitted ones miss the 5 m/s GPS bias), for the
#: tests of the v2 decision logic and of the native port
V2_SENSITIVE_THRESHOLDS = {
    "v2_huber_c": 1.345, "hold_fraction": 0.5, "v2_turn_gate_rad": 1e9,
    "threshold_r1_step_huber": 19.5, "threshold_r1_ramp_huber": 23.0,
    "threshold_r1_step_kf": 3.49, "threshold_r2_step_huber": 14.7,
    "threshold_r2_ramp_huber": 19.6, "threshold_r2_step_kf": 3.58,
    "threshold_r3_step_huber": 8.92, "threshold_r3_ramp_huber": 25.6,
    "threshold_clog_variance_drop": 76.5}


@pytest.fixture(scope="session")
def diagnoser_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "AirspeedDiagnoser.fmu"


@pytest.fixture(scope="session")
def airframe_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "AirframeSim.fmu"


@pytest.fixture(scope="session")
def passthrough_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "Passthrough.fmu"


@pytest.fixture(scope="session")
def system_ssp(fmu_dir: Path) -> Path:
    return fmu_dir / "AirspeedFDI.ssp"


def gps_fault_episode() -> dict:
    """A light fault-free flight (20 min, seed 4242) whose GPS ground speed reads 5 m/s high
    from 300 to 500 s: a GPS velocity fault that comes and goes (the return-to-normal tests
    of the library and of the C core)."""
    import numpy as np

    from airspeed_fdi.plant import load_scenario, simulate_flight

    sc = load_scenario(ROOT / "models" / "scenarios" / "fault_free_light.toml")
    tel = dict(simulate_flight(sc.with_overrides({"flight.seed": 4242,
                                                  "flight.duration_s": 1200.0})).telemetry)
    t = tel["time"]
    tel["v_gps"] = tel["v_gps"] + np.where((t >= 300.0) & (t < 500.0), 5.0, 0.0)
    return tel
