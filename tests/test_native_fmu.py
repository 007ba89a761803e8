"""The native diagnoser FMUs (FMI 2.0 and 3.0, fmu_src/native/): built by build_fmu.py,
valid, the pythonfmu diagnoser's interface, equal to the C core and to each other, the FMI
error contract, FMU state, and a rebuild from the FMU's own sources with fmpy.build.

The native FMUs run the v2 detection (their start values: the v2 preset
models/diagnoser_banshee.toml, gamma_i = 1 the calibrated threshold).
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, V2_SENSITIVE_THRESHOLDS

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import build as nb  # noqa: E402
from native import core as nc  # noqa: E402
from native.drive import REAL_INPUTS, FmuDriver, run_fmu  # noqa: E402

from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.fmi import variables as tables  # noqa: E402

CONFIG = ROOT / "models" / "diagnoser_banshee.toml"
DT = 0.1
V2 = {"gamma1": 1.0, "gamma2": 1.0, "gamma3": 1.0}
REL, ABS = 1e-12, 1e-12  # FMU against the core: the same C code, the same arithmetic
#: the parameters that select a Python-only variant: accepted, no effect in C
PYTHON_ONLY = {"detection", "extra_detectors", "glrt_window", "isolation", "null_scale"}
#: the adaptation drift's provisional calibration (docs/v2-design.md 9.3)
DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler")
    dest = tmp_path_factory.mktemp("native_fmus")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--only",
                           *nb.KINDS, "--dest", str(dest), "--no-ssp"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return {k: dest / f"{k}.fmu" for k in nb.KINDS}


@pytest.fixture(scope="module")
def core(tmp_path_factory: pytest.TempPathFactory) -> nc.NativeCore:
    return nc.NativeCore(nc.compile_core(tmp_path_factory.mktemp("native_core")))


@pytest.fixture(scope="module")
def step_trace() -> dict[str, np.ndarray]:
    return read_csv(ROOT / "tests" / "reference" / "pitot_step_in.csv")


def test_valid_and_carry_their_sources(fmus: dict[str, Path]) -> None:
    from fmpy.validation import validate_fmu

    for kind, path in fmus.items():
        assert list(validate_fmu(str(path))) == [], kind
        names = zipfile.ZipFile(path).namelist()
        assert "sources/adf_core.c" in names and "sources/adf_model.h" in names
        if nb.KINDS[kind] == "3.0":
            assert "sources/buildDescription.xml" in names
            assert f"binaries/x86_64-linux/{kind}.so" in names
        else:
            assert f"binaries/linux64/{kind}.so" in names


def test_interface_is_the_pythonfmu_diagnosers(fmus: dict[str, Path]) -> None:
    """Every variable of the pythonfmu diagnoser (same table, --config start values) with the
    same type, causality, variability, unit, description and start; DefaultExperiment too."""
    from fmpy import read_model_description

    expected = tables.diagnoser_variables(DiagnoserConfig.from_toml(CONFIG))
    for path in fmus.values():
        md = read_model_description(str(path))
        got = {v.name: v for v in md.modelVariables}
        for v in expected:
            g = got[v.name]
            assert g.causality == v.causality and g.variability == v.variability, v.name
            assert (g.description or "") == v.description, v.name
            assert {"Float64": "Real", "Int32": "Integer"}.get(g.type, g.type) == v.kind
            if v.kind == "Real":
                assert g.unit == v.unit and float(g.start) == float(v.start), v.name
            elif v.kind == "String":
                assert g.start == v.start, v.name
            elif v.kind == "Boolean":
                assert g.start in (v.start, str(v.start).lower()), v.name
            else:
                assert int(g.start) == int(v.start), v.name
        de = md.defaultExperiment
        assert (de.startTime, de.stopTime, de.stepSize) in ((0.0, 300.1, 0.1),
                                                            ("0.0", "300.1", "0.1"))
        tunable = {v.name for v in md.modelVariables if v.variability == "tunable"}
        assert tunable == set(tables.TUNABLE_PARAMETERS)


def test_fmi2_and_fmi3_equal_the_core(fmus: dict[str, Path], core: nc.NativeCore,
                                      step_trace: dict[str, np.ndarray]) -> None:
    """A faulty reference flight: both FMUs give the C core's record, sample by sample."""
    n = 2200  # past the 150 s settling and the 180 s step
    tel = {k: step_trace[k][:n] for k in (*REAL_INPUTS, "gps_valid")}
    params = {**V2, **V2_SENSITIVE_THRESHOLDS, "settle_time": 150.0}  # every fault alarms
    values = nc.core_values(core, DiagnoserConfig.from_toml(CONFIG))
    ref = nc.NativeDiagnoser(core, {**values, **params})
    rows = [ref.step(*(float(tel[k][i]) for k in REAL_INPUTS), bool(tel["gps_valid"][i]), DT)
            for i in range(n)]
    assert any(r["alarm"] for r in rows), "the step must be detected at the sensitive thresholds"
    for kind, path in fmus.items():
        out = run_fmu(path, tel, DT, params)
        for name in rows[0]:
            want = np.array([r[name] for r in rows])
            if want.dtype.kind == "f":
                np.testing.assert_allclose(out[name], want, rtol=REL, atol=ABS,
                                           err_msg=f"{kind}.{name}")
            else:
                np.testing.assert_array_equal(out[name].astype(want.dtype), want,
                                              err_msg=f"{kind}.{name}")


def test_threshold_r2_jump_tuned_during_the_run(fmus: dict[str, Path], core: nc.NativeCore,
                                                step_trace: dict[str, np.ndarray]) -> None:
    """threshold_r2_jump set between steps 10 s before the pitot step: both FMUs give the
    core's record with the same change (adf_retune) at the same sample (the step alarms)."""
    n, k = 2100, 1900
    tel = {key: step_trace[key][:n] for key in (*REAL_INPUTS, "gps_valid")}
    params = {**V2, **V2_SENSITIVE_THRESHOLDS, "settle_time": 150.0}
    values = nc.core_values(core, DiagnoserConfig.from_toml(CONFIG))
    ref = nc.NativeDiagnoser(core, {**values, **params})
    rows = []
    for i in range(n):
        if i == k:
            ref.retune({"threshold_r2_jump": 10.0})
        rows.append(ref.step(*(float(tel[key][i]) for key in REAL_INPUTS),
                             bool(tel["gps_valid"][i]), DT))
    assert any(r["alarm"] for r in rows[k:k + 110])
    for kind, path in fmus.items():
        drv = FmuDriver(path, params)
        try:
            for i in range(n):
                if i == k:
                    drv.set("threshold_r2_jump", 10.0)
                drv.step(tuple(float(tel[key][i]) for key in REAL_INPUTS),
                         bool(tel["gps_valid"][i]), DT)
                got = drv.record()
                for name, want in rows[i].items():
                    assert got[name] == pytest.approx(want, rel=REL, abs=ABS, nan_ok=True), \
                        (kind, i, name)
        finally:
            drv.close()


def test_errors_follow_the_fmi_contract(fmus: dict[str, Path]) -> None:
    """fmi2Error / fmi3Error with a logged message naming the cause; never a crash."""
    from fmpy.fmi1 import FMICallException

    for path in fmus.values():
        with pytest.raises(FMICallException):
            FmuDriver(path, {"gamma1": -5.0})
        drv = FmuDriver(path, V2)
        with pytest.raises(FMICallException):
            drv.set("mass", 80.0)  # fixed after exitInitializationMode
        assert any("parameter 'mass' is fixed" in m
                   and m.endswith("tunable: " + ", ".join(tables.TUNABLE_PARAMETERS))
                   for m in drv.log), drv.log
        with pytest.raises(FMICallException):
            drv.slave.doStep(0.0, -0.1)
        assert any("communication step must be a positive" in m for m in drv.log)
        drv.set("gamma2", 2.0)  # tunable: accepted
        with pytest.raises(FMICallException):
            drv.set("hold_fraction", 7.0)
        assert any("hold_fraction" in m for m in drv.log)
        drv.step((25.0, 24.0, 0.0, 0.0, 80.0, 0.0, 300.0), True, DT)  # the next step works
        assert drv.record()["input_ok"]
        drv.close()


def test_invalid_parameter_refuses_every_step_with_the_reason(fmus: dict[str, Path]) -> None:
    """exitInitializationMode: error naming the parameter and bound; then each doStep is
    refused with that reason (the instance stays usable for freeInstance)."""
    from fmpy.fmi1 import FMICallException

    for path in fmus.values():
        drv = FmuDriver.__new__(FmuDriver)
        try:
            FmuDriver.__init__(drv, path, {"ekf_r": 0.0})
        except FMICallException:
            pass
        assert any("invalid parameter: DiagnoserConfig.ekf_r: must be > 0" in m
                   for m in drv.log), drv.log
        with pytest.raises(FMICallException):
            drv.slave.doStep(0.0, 0.1)
        assert "doStep: refused: invalid parameter: DiagnoserConfig.ekf_r" in drv.log[-1]
        drv.slave.freeInstance()


def test_config_sets_the_start_values(tmp_path: Path) -> None:
    """build_fmu.py --config: the native FMUs start at that [diagnoser] table, like the
    pythonfmu one; a configuration the native core cannot run is refused at initialisation."""
    from fmpy import read_model_description

    toml = tmp_path / "heavy.toml"
    toml.write_text(CONFIG.read_text().replace("mass = 70.0", "mass = 82.5"))
    assert "mass = 82.5" in toml.read_text()
    heavy_kind, paper_kind = sorted(nb.KINDS)  # one build each keeps CI short
    for kind in (heavy_kind,):
        fmu = nb.build_native(kind, tmp_path / "out", toml)
        start = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
        assert float(start["mass"]) == 82.5
        sample = dict(zip(REAL_INPUTS, (20.0, 19.0, 0.1, 0.02, 60.0, 0.05, 300.0),
                          strict=True))
        out = run_fmu(fmu, {k: np.full(20, v) for k, v in sample.items()}, DT)
        assert out["input_ok"].all()
    paper = tmp_path / "paper.toml"
    paper.write_text(CONFIG.read_text().replace('detection = "v2"', 'detection = "paper"'))
    from fmpy.fmi1 import FMICallException

    for kind in (paper_kind,):
        fmu = nb.build_native(kind, tmp_path / "paper", paper)
        drv = FmuDriver.__new__(FmuDriver)
        with pytest.raises(FMICallException):
            FmuDriver.__init__(drv, fmu)
        assert any("detection: the native FMU implements 'v2' only" in m for m in drv.log)
        drv.slave.freeInstance()


def test_built_with_the_drift_on_equals_the_library(tmp_path: Path) -> None:
    """build_fmu.py --config with the adaptation drift on (r2.theta_drift, docs/v2-design.md
    section 9): the native FMU starts with it and, in fmpy, gives the library's record on a
    closed-loop 4 m/s pitot ramp that only the drift detects (its alarm, the observer's
    reset, the pitot isolation), within the equality tests' tolerances."""
    from fmpy import read_model_description

    from airspeed_fdi import Diagnoser
    from airspeed_fdi.campaign.backend import make_flight
    from airspeed_fdi.campaign.tasks import FlightTask

    toml = tmp_path / "drift.toml"
    lines = "".join(f"{k} = {v!r}\n" for k, v in DRIFT.items())
    toml.write_text(CONFIG.read_text().replace('\ndetection = "v2"\n',
                                               '\ndetection = "v2"\n' + lines))
    config = DiagnoserConfig.from_toml(toml)
    assert config.v2_drift_horizon_s == 60.0
    fmu = nb.build_native(sorted(nb.KINDS)[1], tmp_path / "drift", toml)
    start = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    assert float(start["v2_drift_horizon_s"]) == 60.0
    task = FlightTask(kind="ramp", seed=7524, duration_s=372.0, turbulence="light",
                      magnitude=4.0, rate=0.35, onset_s=300.0, settle_s=150.0)
    tel = make_flight(task).telemetry
    want = Diagnoser(config, engine="reference").run(tel, DT)
    got = run_fmu(fmu, tel, DT)
    for name, values in got.items():
        if want[name].dtype.kind == "f":
            np.testing.assert_allclose(values, want[name], rtol=1e-9, atol=1e-9,
                                       err_msg=name)
        else:
            np.testing.assert_array_equal(values.astype(want[name].dtype), want[name],
                                          err_msg=name)
    k = int(np.argmax(want["alarm"]))
    assert want["alarm"][k] and want["fault_code"][k + 100] == 1
    assert not Diagnoser(config.replace(v2_drift_horizon_s=0.0)).run(tel, DT)["alarm"].any()


def _replays_from_its_state(drv: FmuDriver, rows: list[tuple[float, ...]], split: int,
                            kind: str) -> list:
    """Step ``rows[:split]``, save the FMU state (and serialize it), step the rest; then
    restore each (the state, the deserialized copy) and step the rest again: the records
    must be equal.  Returns the records after ``split``."""
    for r in rows[:split]:
        drv.step(r, True, DT)
    state = drv.get_state()
    blob = drv.serialize(state)
    t0 = drv.time
    first = []
    for r in rows[split:]:
        drv.step(r, True, DT)
        first.append(drv.record())
    for restore in (state, drv.deserialize(blob)):
        drv.set_state(restore)
        drv.time = t0
        again = []
        for r in rows[split:]:
            drv.step(r, True, DT)
            again.append(drv.record())
        assert again == first, kind
    return first


def test_fmu_state_get_set_serialize(fmus: dict[str, Path],
                                     step_trace: dict[str, np.ndarray]) -> None:
    """Rewinding to a saved (or serialized and restored) state reproduces the same outputs
    (with R2's persistent jump at a threshold that makes it g2: its window is state too)."""
    for kind, path in fmus.items():
        drv = FmuDriver(path, {**V2, "settle_time": 10.0, "threshold_r2_jump": 0.05})
        rows = [tuple(float(step_trace[k][i]) for k in REAL_INPUTS) for i in range(400)]
        _replays_from_its_state(drv, rows, 200, kind)
        drv.close()


def test_fmu_state_with_the_drift(fmus: dict[str, Path],
                                  step_trace: dict[str, np.ndarray]) -> None:
    """The drift's ring of Theta_uu is FMU state: rewinding to a saved (or serialized) state
    after the window filled reproduces the record (short spans and a small sigma, so that
    the drift is R2's strongest detector: g2 is its statistic)."""
    params = {**V2, "settle_time": 10.0, "v2_drift_horizon_s": 3.0,
              "v2_drift_reference_s": 3.0, "v2_drift_average_s": 1.0,
              "v2_drift_sigma": 1e-6, "threshold_r2_theta_drift": 1e6}
    rows = [tuple(float(step_trace[k][i]) for k in REAL_INPUTS) for i in range(400)]
    for kind, path in fmus.items():
        drv = FmuDriver(path, params)
        # fed from sample 100, the window of 60 full from 160: the state is saved at 250
        first = _replays_from_its_state(drv, rows, 250, kind)
        drv.close()
        off = run_fmu(path, {k: step_trace[k][:400] for k in REAL_INPUTS}, DT,
                      {**params, "v2_drift_horizon_s": 0.0})
        g2 = np.array([r["g2"] for r in first])
        assert not np.array_equal(g2, off["g2"][250:]), "the drift must lead g2"


def test_rebuilt_from_its_own_sources(fmus: dict[str, Path], tmp_path: Path,
                                      step_trace: dict[str, np.ndarray]) -> None:
    """fmpy.build compiles the FMU's sources (FMI 2.0 SourceFiles, FMI 3.0
    buildDescription.xml) into a new binary: the same outputs."""
    if shutil.which("cmake") is None:
        pytest.skip("fmpy.build needs cmake")
    from fmpy.build import build_platform_binary

    tel = {k: step_trace[k][:300] for k in REAL_INPUTS}
    for kind, path in fmus.items():
        unzip = tmp_path / kind
        with zipfile.ZipFile(path) as zf:
            zf.extractall(unzip)
        binary = next((unzip / "binaries").rglob(f"{kind}.so"))
        binary.unlink()
        (tmp_path / f"build_{kind}").mkdir()
        build_platform_binary(unzip, build_dir=tmp_path / f"build_{kind}")
        assert binary.is_file()
        rebuilt = tmp_path / f"{kind}_rebuilt.fmu"
        shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzip)
        rebuilt.with_suffix(".zip").rename(rebuilt)
        a = run_fmu(path, tel, DT, {"settle_time": 5.0})
        b = run_fmu(rebuilt, tel, DT, {"settle_time": 5.0})
        for name in a:
            np.testing.assert_allclose(b[name].astype(float), a[name].astype(float),
                                       rtol=1e-12, atol=1e-12, err_msg=f"{kind}.{name}")
        assert math.isfinite(float(b["u_hat"][-1]))


def test_the_c_sources_know_every_variable() -> None:
    """The native variables are the pythonfmu diagnoser's table, and the C code computes every
    output and reads only configuration fields that exist (else the build stops)."""
    config = DiagnoserConfig.from_toml(CONFIG)
    assert nb.native_variables(config) == tables.diagnoser_variables(config)
    fields, outputs = nb.core_names()
    assert outputs == {v.name for v in tables.diagnoser_io(config) if v.causality == "output"}
    parameters = {v.name for v in tables.config_parameters(config)}
    assert fields <= parameters
    # every other parameter is read by the core (a new DiagnoserConfig field fails here
    # until adf_core.c's table has it), as fmu_src/README.md lists them
    assert parameters - fields == PYTHON_ONLY


def test_two_instances_in_one_process_are_independent(fmus: dict[str, Path],
                                                      step_trace: dict[str, np.ndarray]
                                                      ) -> None:
    """Interleaved steps of two instances (different gamma2) give each its own record."""
    rows = [tuple(float(step_trace[k][i]) for k in REAL_INPUTS) for i in range(600)]
    for path in fmus.values():
        solo = run_fmu(path, {k: step_trace[k][:600] for k in REAL_INPUTS}, DT,
                       {"settle_time": 20.0})
        a = FmuDriver(path, {"settle_time": 20.0}, instance="a")
        b = FmuDriver(path, {"settle_time": 20.0, "gamma2": 50.0}, instance="b")
        got = []
        for r in rows:
            a.step(r, True, DT)
            b.step(r, True, DT)
            got.append(a.record())
        a.close()
        b.close()
        for name in ("r1", "g2", "u_hat", "alarm", "fault_code"):
            np.testing.assert_array_equal(np.array([g[name] for g in got]), solo[name])


def test_communication_step_rounded_as_the_pythonfmu_slave(fmus: dict[str, Path],
                                                          core: nc.NativeCore,
                                                          step_trace: dict[str, np.ndarray]
                                                          ) -> None:
    """The sample time is the step rounded to 12 digits (a master counting nanoseconds
    hands over 1e8 * 1e-9 s), kept from one step to the next until the step changes: steps
    alternating 0.1 / 1e8 * 1e-9 give the record of 0.1 throughout, steps alternating
    0.1 / 0.05 the core's record with those sample times."""
    n = 1700  # past the 150 s settling: the detectors run
    tel = {k: step_trace[k][:n] for k in (*REAL_INPUTS, "gps_valid")}
    values = nc.core_values(core, DiagnoserConfig.from_toml(CONFIG))
    for steps, sample_times in (((0.1, 1e8 * 1e-9), (0.1, 0.1)), ((0.1, 0.05), (0.1, 0.05))):
        ref = nc.NativeDiagnoser(core, values)
        want = [ref.step(*(float(tel[k][i]) for k in REAL_INPUTS), bool(tel["gps_valid"][i]),
                         sample_times[i % 2]) for i in range(n)]
        for kind, path in fmus.items():
            drv = FmuDriver(path)
            try:
                for i in range(n):
                    drv.step(tuple(float(tel[k][i]) for k in REAL_INPUTS),
                             bool(tel["gps_valid"][i]), steps[i % 2])
                    got = drv.record()
                    for name in ("r1", "r2", "g1", "g2", "u_hat", "wind_speed"):
                        assert got[name] == want[i][name], (kind, steps, i, name)
            finally:
                drv.close()
