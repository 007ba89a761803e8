"""The native FMUs in plain C hosts (tests/c_host/fmi2_host.c, fmi3_host.c): no Python in
the process (no LD_PRELOAD, no PYTHONHOME, no PYTHONPATH), the same outputs as through
fmpy, an FMU error reported through the logger, and fresh processes that all exit 0
(10 here; benchmarks/bench_native.py --exits runs 250)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import build as nb  # noqa: E402
from native.drive import run_fmu  # noqa: E402

from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES  # noqa: E402

INPUT = ROOT / "tests" / "reference" / "pitot_step_in.csv"
HOSTS = {"2.0": ROOT / "tests" / "c_host" / "fmi2_host.c",
         "3.0": ROOT / "tests" / "c_host" / "fmi3_host.c"}
ENV = {"PATH": "/usr/bin:/bin"}  # nothing of Python


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    dest = tmp_path_factory.mktemp("native_host")
    out = {}
    for kind, version in nb.KINDS.items():
        fmu = nb.build_native(kind, dest, ROOT / "models" / "diagnoser_banshee.toml")
        exe = dest / f"fmi{version[0]}_host"
        subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", "-o", str(exe),
                        str(HOSTS[version]), "-ldl"], check=True, capture_output=True)
        out[kind] = (fmu, exe)
    return out


def host_command(fmu: Path, exe: Path, workdir: Path, rows: int,
                 data: dict[str, np.ndarray]) -> tuple[list[str], list[str]]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unzipped = workdir / "fmu"
    if not unzipped.exists():
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzipped)
    variables = {v.name: v for v in md.modelVariables}
    reals = [n for n in INPUT_NAMES if n != "gps_valid"]
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    kinds = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
             "Boolean": "Boolean"}
    by = {k: [n for n in outs if kinds[variables[n].type] == k]
          for k in ("Real", "Integer", "Boolean")}
    table = workdir / "in.txt"
    with table.open("w") as fh:
        for k in range(rows):
            fh.write(" ".join([repr(float(data["time"][k]))]
                              + [repr(float(data[n][k])) for n in reals]
                              + [str(int(data["gps_valid"][k]))]) + "\n")
    vrs = [variables[n].valueReference for n in [*reals, "gps_valid", *by["Real"],
                                                 *by["Integer"], *by["Boolean"]]]
    library = next((unzipped / "binaries").rglob("*.so"))
    resources = (unzipped / "resources").as_uri() if md.fmiVersion == "2.0" \
        else str(unzipped / "resources") + "/"
    cmd = [str(exe), str(library), resources, md.guid, str(table), str(workdir / "out.txt"),
           str(len(reals)), "1", *(str(len(by[k])) for k in ("Real", "Integer", "Boolean")),
           *map(str, vrs)]
    return cmd, by["Real"] + by["Integer"] + by["Boolean"]


def test_no_python_in_the_binary(built: dict[str, tuple[Path, Path]], tmp_path: Path) -> None:
    for kind, (fmu, _) in built.items():
        with zipfile.ZipFile(fmu) as zf:
            name = next(n for n in zf.namelist() if n.endswith(".so"))
            lib = tmp_path / f"{kind}.so"
            lib.write_bytes(zf.read(name))
        needed = subprocess.run(["readelf", "-d", str(lib)], capture_output=True,
                                text=True).stdout
        assert "NEEDED" in needed and "python" not in needed.lower(), needed
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)],
                                   capture_output=True, text=True).stdout
        assert "Py" not in undefined, undefined


def test_c_hosts_get_the_fmpy_outputs(built: dict[str, tuple[Path, Path]],
                                      tmp_path: Path) -> None:
    """2300 samples of the pitot-step flight in each C host, environment PATH only."""
    rows = 2300
    data = read_csv(INPUT)
    for kind, (fmu, exe) in built.items():
        work = tmp_path / kind
        work.mkdir()
        cmd, order = host_command(fmu, exe, work, rows, data)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        got = np.loadtxt(work / "out.txt", ndmin=2)
        want = run_fmu(fmu, {k: data[k][:rows] for k in INPUT_NAMES}, 0.1)
        assert got.shape == (rows, 1 + len(order))
        for j, name in enumerate(order, start=1):
            np.testing.assert_array_equal(got[:, j], want[name].astype(float),
                                          err_msg=f"{kind}.{name}")


def test_c_host_reports_an_fmu_error(built: dict[str, tuple[Path, Path]],
                                     tmp_path: Path) -> None:
    """A zero-length doStep: fmi2Error/fmi3Error, the message in the host's logger, exit 1."""
    data = read_csv(INPUT)
    data = {k: np.asarray(v)[:2].copy() for k, v in data.items()}
    data["time"][:] = 0.0
    for kind, (fmu, exe) in built.items():
        work = tmp_path / kind
        work.mkdir()
        cmd, _ = host_command(fmu, exe, work, 2, data)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=60)
        assert proc.returncode == 1, proc.stderr
        assert "communication step must be a positive number" in proc.stderr


def test_fresh_processes_exit_cleanly(built: dict[str, tuple[Path, Path]],
                                      tmp_path: Path) -> None:
    rows = 400
    data = read_csv(INPUT)
    for kind, (fmu, exe) in built.items():
        work = tmp_path / kind
        work.mkdir()
        cmd, _ = host_command(fmu, exe, work, rows, data)
        codes = [subprocess.run(cmd, capture_output=True, env=ENV, timeout=60).returncode
                 for _ in range(10)]
        assert codes == [0] * 10, (kind, codes)
