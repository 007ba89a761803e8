"""``airspeed-fdi check`` over every reference trace, parametrised over the FMU kind: the
pythonfmu diagnoser and the native FMUs (FMI 2.0 and 3.0), with the same tolerances (the
checker's defaults: rtol 1e-6, atol 1e-9, discrete outputs within one 0.1 s sample).

The native core implements detection = "v2" only (not the paper's Cauchy GLRT of the
shipped default), so the references here are tests/reference/v2: the pythonfmu FMU's record
with the v2 preset models/diagnoser_banshee.toml on the inputs of tests/reference
(``make_references.py --config models/diagnoser_banshee.toml --dest tests/reference/v2``).
The pythonfmu diagnoser built with that preset passes them too; the library run with it is
checked against them as well, so a regeneration that drifted from the library shows.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import build as nb  # noqa: E402

from airspeed_fdi import Diagnoser  # noqa: E402
from airspeed_fdi.check import read_csv, write_csv  # noqa: E402
from airspeed_fdi.cli import main  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.fmi import variables as tables  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES  # noqa: E402

REFERENCE = ROOT / "tests" / "reference"
V2_REFERENCE = REFERENCE / "v2"
CONFIG_FILE = ROOT / "models" / "diagnoser_banshee.toml"
CASES = sorted(p.name.removesuffix("_in.csv") for p in REFERENCE.glob("*_in.csv")
               if (V2_REFERENCE / p.name.replace("_in.csv", "_ref.csv")).is_file())


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory: pytest.TempPathFactory, diagnoser_v2_fmu: Path
                ) -> dict[str, Path]:
    """The two native FMUs and the pythonfmu diagnoser with the v2 preset (conftest)."""
    dest = tmp_path_factory.mktemp("native_check")
    return {"AirspeedDiagnoser": diagnoser_v2_fmu,
            **{k: nb.build_native(k, dest, CONFIG_FILE) for k in nb.KINDS}}


def library_reference(case: str, path: Path) -> Path:
    """The reference from the library with the v2 preset (see the module docstring)."""
    config = DiagnoserConfig.from_toml(CONFIG_FILE)
    data = read_csv(REFERENCE / f"{case}_in.csv")
    time = np.asarray(data["time"], float)
    out = Diagnoser(config).run({k: data[k] for k in INPUT_NAMES}, 0.1)
    start = {v.name: v.start for v in tables.diagnoser_io(config)}
    columns = {"time": np.append(time, time[-1] + 0.1)}
    for name in OUTPUT_NAMES:
        columns[name] = np.concatenate([[float(start[name])], out[name].astype(float)])
    return write_csv(path, columns)


@pytest.mark.parametrize("kind", ["AirspeedDiagnoser", *sorted(nb.KINDS)])
@pytest.mark.parametrize("case", CASES)
def test_native_fmu_passes_the_reference_trace(native_fmus: dict[str, Path], kind: str,
                                               case: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    reference = V2_REFERENCE / f"{case}_ref.csv"
    code = main(["check", str(native_fmus[kind]), "--input", str(REFERENCE / f"{case}_in.csv"),
                 "--reference", str(reference)])
    assert code == 0, capsys.readouterr().out
    assert "PASS" in capsys.readouterr().out


@pytest.mark.parametrize("case", CASES)
def test_v2_references_are_the_library_record(case: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """tests/reference/v2 is what the library gives with the v2 preset (checker tolerances)."""
    from airspeed_fdi.check import compare
    from airspeed_fdi.signals import BY_NAME

    ours = read_csv(library_reference(case, tmp_path / f"{case}_lib.csv"))
    theirs = read_csv(V2_REFERENCE / f"{case}_ref.csv")
    kinds = {name: BY_NAME[name].kind for name in OUTPUT_NAMES}
    violations = compare(ours, theirs, kinds, OUTPUT_NAMES, rtol=1e-6, atol=1e-9,
                         time_tol=0.1)
    assert not violations, violations
