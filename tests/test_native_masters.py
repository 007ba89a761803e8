"""The two-FMU system (AirframeSim -> diagnoser) with the native FMI 2.0 diagnoser in three
masters: ours (airspeed_fdi.cosim, fmpy FMU2Slave), libcosim (a C++ master, from the .ssp)
and fmpy.ssp (from the .ssp).  Stated tolerances, as tests/test_cosim_masters.py:

* ours with the native diagnoser against ours with the pythonfmu diagnoser (the same v2
  design): discrete outputs identical, reals within rel/abs 1e-9 (the C core against the
  numpy library, tests/test_native_equality.py);
* libcosim: every output identical to ours with the native diagnoser (row i = our row i+1);
* fmpy.ssp: the airframe identical; after the 150 s settle time the diagnoser's alarm,
  fault code, return to normal and input_ok identical, its estimates within SSP_ATOL and the
  normalised statistics g1..g3 within G_ATOL + G_RTOL |g| (fmpy starts every connector at 0.0: the
  perturbed first sample fades over the settle time but not to zero); a threshold flag
  (adaptation_hold at hold_fraction * gamma, d_i at gamma) may differ only on a sample where
  the two runs' statistic lies within that tolerance of the level (measured: g2 = 0.5008 against
  0.4997 at the hold level 0.5 on one sample of 500).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from test_cosim_masters import (
    DISCRETE,
    N_STEPS,
    PARAMETERS,
    SETTLE,
    SSP_ATOL,
    STEP,
    run_external,
)

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import build as nb  # noqa: E402

import build_fmu  # noqa: E402
from airspeed_fdi.cosim.master import Master  # noqa: E402
from airspeed_fdi.cosim.system import AIRFRAME, DIAGNOSER, system_connections  # noqa: E402

CONFIG_FILE = ROOT / "models" / "diagnoser_banshee.toml"
G_ATOL, G_RTOL = 0.02, 0.05
EXACT = ("alarm", "fault_code", "normal_restored", "input_ok")


@pytest.fixture(scope="module")
def native_dir(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("native_system")
    shutil.copy2(fmu_dir / "AirframeSim.fmu", dest)
    fmu = nb.build_native("AirspeedDiagnoserNative", dest, CONFIG_FILE)
    build_fmu.write_system_ssp({"AirframeSim": dest / "AirframeSim.fmu",
                                "AirspeedDiagnoser": fmu}, dest / "AirspeedFDINative.ssp",
                               CONFIG_FILE)
    return dest


def master(airframe: Path, diagnoser: Path) -> Master:
    return Master({AIRFRAME: airframe, DIAGNOSER: diagnoser}, system_connections(False), STEP)


@pytest.fixture(scope="module")
def ours_native(native_dir: Path):  # noqa: ANN201 - a CoSimResult
    return master(native_dir / "AirframeSim.fmu",
                  native_dir / "AirspeedDiagnoserNative.fmu").run(N_STEPS * STEP, PARAMETERS)


def test_our_master_native_equals_pythonfmu(ours_native, fmu_dir: Path,  # noqa: ANN001
                                            diagnoser_fmu: Path) -> None:
    python = master(fmu_dir / "AirframeSim.fmu",
                    diagnoser_fmu).run(N_STEPS * STEP, PARAMETERS)
    diag = ours_native.outputs["diagnoser"]
    assert diag["alarm"].any() and diag["fault_code"][-1] == 1  # the pitot step, isolated
    for name, values in python.outputs["diagnoser"].items():
        got = diag[name]
        if values.dtype.kind == "f":
            np.testing.assert_allclose(got, values, rtol=1e-9, atol=1e-9, err_msg=name)
        else:
            np.testing.assert_array_equal(got, values, err_msg=name)


def test_libcosim_matches_our_master_exactly(ours_native, native_dir: Path,  # noqa: ANN001
                                             tmp_path: Path) -> None:
    got = run_external("libcosim", native_dir / "AirspeedFDINative.ssp", tmp_path)
    for inst, table in ours_native.outputs.items():
        for name, values in table.items():
            theirs = got[inst][name]
            assert theirs.shape == (N_STEPS,), (inst, name)
            assert np.array_equal(values[1:].astype(float), theirs.astype(float)), \
                f"{inst}.{name}"


def test_fmpy_ssp_matches_our_master(ours_native, native_dir: Path,  # noqa: ANN001
                                     tmp_path: Path) -> None:
    got = run_external("fmpy.ssp", native_dir / "AirspeedFDINative.ssp", tmp_path)
    for name, values in ours_native.outputs["airframe"].items():
        assert np.array_equal(values[1:], got["airframe"][name]), name
    diag, theirs = ours_native.outputs["diagnoser"], got["diagnoser"]
    assert set(EXACT) | {"adaptation_hold"} == set(DISCRETE)
    for name in EXACT:
        assert np.array_equal(diag[name][1 + SETTLE:], theirs[name][SETTLE:]), name
    g = {i: (diag[f"g{i}"][1 + SETTLE:], theirs[f"g{i}"][SETTLE:]) for i in (1, 2, 3)}
    for i, (a, b) in g.items():
        assert np.all(np.abs(a - b) <= G_ATOL + G_RTOL * np.abs(a)), f"g{i}"
    hold = 0.5  # hold_fraction * gamma_i of the shipped configuration

    def within(a: np.ndarray, b: np.ndarray, level: float) -> np.ndarray:
        tol = G_ATOL + G_RTOL * level
        return (np.abs(a - level) < tol) | (np.abs(b - level) < tol)

    near = {i: within(a, b, hold) for i, (a, b) in g.items()}
    differ = diag["adaptation_hold"][1 + SETTLE:] != theirs["adaptation_hold"][SETTLE:]
    assert not np.any(differ & ~(near[1] | near[2])), "adaptation_hold away from its level"
    for i, (a, b) in g.items():
        differ = diag[f"d{i}"][1 + SETTLE:] != theirs[f"d{i}"][SETTLE:]
        at = within(a, b, 1.0)
        assert not np.any(differ & ~at), f"d{i} away from its threshold"
    for name, atol in SSP_ATOL.items():
        dev = np.max(np.abs(diag[name][1 + SETTLE:] - theirs[name][SETTLE:]))
        assert dev <= atol, f"{name}: {dev:.3g} > {atol:g}"


def test_system_master_takes_the_native_diagnoser(ours_native, native_dir: Path) -> None:  # noqa: ANN001
    """``system_master(..., native_diagnoser=True)`` (what ``bench_fmu.py
    --native-diagnoser`` runs) is the system above: the native file in place of the
    pythonfmu one, every output identical."""
    from airspeed_fdi.cosim.system import FMU_FILES, NATIVE_DIAGNOSER_FILE, system_master

    assert FMU_FILES[DIAGNOSER] == "AirspeedDiagnoser.fmu"  # the default: pythonfmu
    assert NATIVE_DIAGNOSER_FILE == "AirspeedDiagnoserNative.fmu"
    with pytest.raises(FileNotFoundError, match="AirspeedDiagnoser.fmu: no such FMU"):
        system_master(native_dir)  # that folder has the native diagnoser only
    native = system_master(native_dir, native_diagnoser=True)
    assert native.paths == {AIRFRAME: native_dir / "AirframeSim.fmu",
                            DIAGNOSER: native_dir / "AirspeedDiagnoserNative.fmu"}
    got = native.run(N_STEPS * STEP, PARAMETERS)
    for inst, table in ours_native.outputs.items():
        for name, values in table.items():
            assert got.outputs[inst][name].dtype == values.dtype, (inst, name)
            assert np.array_equal(got.outputs[inst][name], values), (inst, name)
