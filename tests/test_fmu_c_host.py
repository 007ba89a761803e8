"""AirspeedDiagnoser.fmu in a C host (how Modelica tools load FMUs), compiled here with the
system compiler, against the same FMU through fmpy: identical outputs.

What a non-Python host needs (README): libpython preloaded (the FMU's binary does not link
it), PYTHONHOME naming that interpreter's prefix (the embedded interpreter otherwise looks
for its standard library beside the host executable) and PYTHONPATH naming a site-packages
with numpy and scipy; the airspeed_fdi package comes from the FMU's resources/ (PYTHONPATH
entries do not process the .pth file of this project's editable install).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy
from conftest import ROOT

from airspeed_fdi.check import read_csv
from airspeed_fdi.cosim.trace import simulate_trace
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

SOURCE = Path(__file__).resolve().parent / "c_host" / "fmi2_host.c"
INPUT = ROOT / "tests" / "reference" / "pitot_step_in.csv"


def libpython() -> Path | None:
    """The interpreter's shared libpython, or None when it is statically linked."""
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    if not libdir or not name or not name.endswith(".so"):
        return None
    path = Path(libdir) / name
    return path if path.is_file() else None


def site_packages_with_numpy_scipy() -> str:
    return str(Path(scipy.__file__).resolve().parents[1])


def host_env() -> dict[str, str]:
    """The environment a C host needs to run a pythonfmu FMU (and nothing else)."""
    return {"LD_PRELOAD": str(libpython()), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": site_packages_with_numpy_scipy(), "PYTHONNOUSERSITE": "1",
            "PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (gcc/cc) on this machine")
    if libpython() is None:
        pytest.skip("this Python has no shared libpython (built without --enable-shared); "
                    "a C host cannot load a pythonfmu FMU without one")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    subprocess.run([compiler, "-std=c99", "-O1", "-Wall", "-Werror", "-o", str(exe),
                    str(SOURCE), "-ldl"], check=True, capture_output=True, text=True)
    return exe


def run_host(host: Path, fmu: Path, workdir: Path, rows: int) -> tuple[np.ndarray, str]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unzipped = workdir / "fmu"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    variables = {v.name: v for v in md.modelVariables}
    reals = [n for n in INPUT_NAMES if variables[n].type == "Real"]
    bools = [n for n in INPUT_NAMES if variables[n].type == "Boolean"]
    outs = {kind: [n for n in OUTPUT_NAMES if variables[n].type == kind]
            for kind in ("Real", "Integer", "Boolean")}
    data = read_csv(INPUT)
    table = workdir / "in.txt"
    with table.open("w") as fh:
        for k in range(rows):
            fh.write(" ".join([repr(float(data["time"][k]))]
                              + [repr(float(data[n][k])) for n in reals]
                              + [str(int(data[n][k])) for n in bools]) + "\n")
    vrs = [variables[n].valueReference for n in reals + bools + outs["Real"] + outs["Integer"]
           + outs["Boolean"]]
    library = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    out = workdir / "out.txt"
    proc = subprocess.run(
        [str(host), str(library), (unzipped / "resources").as_uri(), md.guid, str(table),
         str(out), str(len(reals)), str(len(bools)), str(len(outs["Real"])),
         str(len(outs["Integer"])), str(len(outs["Boolean"])), *map(str, vrs)],
        capture_output=True, text=True, env=host_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.loadtxt(out, ndmin=2), proc.stderr


def test_c_host_gets_the_same_outputs_as_fmpy(host, diagnoser_fmu, tmp_path):
    rows = 2300  # 230 s: the pitot step at 200 s, its alarm and isolation
    got, log = run_host(host, diagnoser_fmu, tmp_path, rows)
    assert f"fmi2_host: {rows} steps" in log
    data = read_csv(INPUT)
    want = simulate_trace(diagnoser_fmu, {k: data[k][:rows] for k in ("time", *INPUT_NAMES)})
    order = ([n for n in OUTPUT_NAMES if want[n].dtype == np.float64]
             + [n for n in OUTPUT_NAMES if want[n].dtype == np.int64]
             + [n for n in OUTPUT_NAMES if want[n].dtype == np.bool_])
    assert got.shape == (rows, 1 + len(order))
    assert np.allclose(got[:, 0], want["time"][1:], rtol=0, atol=1e-9)
    for j, name in enumerate(order, start=1):
        assert np.array_equal(got[:, j], want[name][1:].astype(float)), name
    assert want["alarm"].any()  # the comparison covered the detection


def test_c_host_reports_an_fmu_error(host, diagnoser_fmu, tmp_path):
    """A doStep of zero length is refused: the C host gets fmi2Error and the message
    through its logger (the status shim; loggingOn does not matter), and exits cleanly."""
    fmu_dir = tmp_path / "bad"
    fmu_dir.mkdir()
    data = read_csv(INPUT)
    row = " ".join([repr(float(data[n][0])) for n in INPUT_NAMES[:-1]] + ["1"])
    (fmu_dir / "in.txt").write_text(f"0.0 {row}\n0.0 {row}\n")
    from fmpy import read_model_description

    md = read_model_description(str(diagnoser_fmu))
    variables = {v.name: v for v in md.modelVariables}
    unzipped = fmu_dir / "fmu"
    with zipfile.ZipFile(diagnoser_fmu) as zf:
        zf.extractall(unzipped)
    vrs = [variables[n].valueReference for n in (*INPUT_NAMES, "r1")]
    proc = subprocess.run(
        [str(host), str(unzipped / "binaries" / "linux64" / "AirspeedDiagnoser.so"),
         (unzipped / "resources").as_uri(), md.guid, str(fmu_dir / "in.txt"),
         str(fmu_dir / "out.txt"), str(len(INPUT_NAMES) - 1), "1", "1", "0", "0",
         *map(str, vrs)], capture_output=True, text=True, env=host_env(), timeout=300)
    assert proc.returncode == 1
    assert "refused: the communication step must be a positive number" in proc.stderr
    assert "do_step(c, t, h, 1) failed (status 3" in proc.stderr
