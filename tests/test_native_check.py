"""``airspeed-fdi check`` over every reference trace, parametrised over the FMU kind: the
pythonfmu diagnoser and the native FMUs (FMI 2.0 and 3.0), with the same tolerances (the
checker's defaults: rtol 1e-6, atol 1e-9, discrete outputs within one 0.1 s sample).

The references are the shipped FMU's record (diagnoser v2, models/diagnoser_banshee.toml) on
the inputs of tests/reference (``make_references.py``).  The library run with that
configuration is checked against them as well, so a regeneration that drifted from the
library shows; tests/reference/paper_banshee (the paper's scheme) likewise.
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
CONFIG_FILE = ROOT / "models" / "diagnoser_banshee.toml"
CASES = sorted(p.name.removesuffix("_in.csv") for p in REFERENCE.glob("*_in.csv"))


PAPER_CONFIG_FILE = ROOT / "models" / "presets" / "paper_banshee.toml"
#: the references of each configuration: the shipped one (v2) and the paper's scheme
REFERENCES = {"shipped": (CONFIG_FILE, REFERENCE),
              "paper_banshee": (PAPER_CONFIG_FILE, REFERENCE / "paper_banshee")}


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The two native FMUs with the shipped start values (the pythonfmu FMU's run over the
    same references is tests/test_check.py)."""
    dest = tmp_path_factory.mktemp("native_check")
    return {k: nb.build_native(k, dest, CONFIG_FILE) for k in nb.KINDS}


def library_reference(config_file: Path, case: str, path: Path) -> Path:
    """The reference from the library with the configuration ``config_file``."""
    config = DiagnoserConfig.from_toml(config_file)
    data = read_csv(REFERENCE / f"{case}_in.csv")
    time = np.asarray(data["time"], float)
    out = Diagnoser(config).run({k: data[k] for k in INPUT_NAMES}, 0.1)
    start = {v.name: v.start for v in tables.diagnoser_io(config)}
    columns = {"time": np.append(time, time[-1] + 0.1)}
    for name in OUTPUT_NAMES:
        columns[name] = np.concatenate([[float(start[name])], out[name].astype(float)])
    return write_csv(path, columns)


@pytest.mark.parametrize("kind", sorted(nb.KINDS))
@pytest.mark.parametrize("case", CASES)
def test_native_fmu_passes_the_reference_trace(native_fmus: dict[str, Path], kind: str,
                                               case: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    reference = REFERENCE / f"{case}_ref.csv"
    code = main(["check", str(native_fmus[kind]), "--input", str(REFERENCE / f"{case}_in.csv"),
                 "--reference", str(reference)])
    assert code == 0, capsys.readouterr().out
    assert "PASS" in capsys.readouterr().out


@pytest.mark.parametrize("which", sorted(REFERENCES))
@pytest.mark.parametrize("case", CASES)
def test_references_are_the_library_record(which: str, case: str, tmp_path: Path) -> None:
    """tests/reference (shipped) and tests/reference/paper_banshee are what the library gives
    with their configurations (checker tolerances)."""
    from airspeed_fdi.check import compare
    from airspeed_fdi.signals import BY_NAME

    config_file, folder = REFERENCES[which]
    ours = read_csv(library_reference(config_file, case, tmp_path / f"{case}_lib.csv"))
    theirs = read_csv(folder / f"{case}_ref.csv")
    kinds = {name: BY_NAME[name].kind for name in OUTPUT_NAMES}
    violations = compare(ours, theirs, kinds, OUTPUT_NAMES, rtol=1e-6, atol=1e-9,
                         time_tol=0.1)
    assert not violations, violations
