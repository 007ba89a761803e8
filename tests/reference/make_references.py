"""Regenerate the reference traces of the diagnoser FMU (deliberately; CI never does).

    python tests/reference/make_references.py            # inputs from the plant + references
    python tests/reference/make_references.py --refs-only   # keep the inputs, redo *_ref.csv
    python tests/reference/make_references.py --refs-only \
        --config models/presets/paper_banshee.toml \
        --dest tests/reference/paper_banshee   # the paper's scheme, on the same inputs

Per case, ``Name_in.csv`` (time + the diagnoser's inputs) comes from the aircraft simulator
(five minutes at 10 Hz: the estimators settle for 150 s, the fault starts at 200 s) and
``Name_ref.csv`` (every output of AirspeedDiagnoser.fmu) from ``airspeed-fdi check --update``
on a freshly built FMU, in a subprocess (FMI_NOTES trap 2).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))

DURATION_S = 300.0
ONSET_S = 200.0
#: case -> (scenario file, overrides)
CASES: dict[str, tuple[str, dict[str, object]]] = {
    "fault_free": ("fault_free.toml", {}),
    "pitot_step": ("fault_free.toml", {"fault.type": "pitot_step", "fault.onset_s": ONSET_S,
                                       "fault.magnitude": 8.0}),
    "pitot_clog": ("pitot_clog.toml", {"fault.onset_s": ONSET_S}),
    "gps_bias": ("fault_free.toml", {"fault.type": "gps_bias", "fault.onset_s": ONSET_S,
                                     "fault.magnitude": 5.0}),
    "thrust_loss": ("fault_free.toml", {"fault.type": "thrust_loss", "fault.onset_s": ONSET_S,
                                        "fault.magnitude": 0.5}),
}


def write_inputs(case: str) -> Path:
    """Simulate the case's flight and write ``case_in.csv``."""
    import numpy as np

    from airspeed_fdi.plant.flight import simulate_flight
    from airspeed_fdi.plant.scenario import SCENARIOS_DIR, load_scenario
    from airspeed_fdi.signals import INPUT_NAMES

    file, overrides = CASES[case]
    scenario = load_scenario(SCENARIOS_DIR / file).with_overrides(
        {"flight.duration_s": DURATION_S, **overrides})
    flight = simulate_flight(scenario)
    if flight.loss_of_control_time is not None:
        raise SystemExit(f"{case}: control lost at {flight.loss_of_control_time} s; shorten "
                         f"the case")
    tel = flight.telemetry
    path = HERE / f"{case}_in.csv"
    with path.open("w") as fh:
        fh.write(",".join(("time", *INPUT_NAMES)) + "\n")
        cols = [np.round(np.asarray(tel["time"], dtype=float), 6)]
        cols += [np.asarray(tel[n], dtype=float) for n in INPUT_NAMES]
        for row in zip(*cols, strict=True):
            fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--refs-only", action="store_true", help="keep the *_in.csv files")
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=sorted(CASES))
    parser.add_argument("--config", type=Path, default=ROOT / "models" / "diagnoser_banshee.toml",
                        help="the FMU's start values (default: the shipped configuration)")
    parser.add_argument("--dest", type=Path, default=HERE,
                        help="folder of the *_ref.csv files (the inputs stay in tests/reference)")
    args = parser.parse_args()
    args.dest.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--dest", tmp, "--only",
                        "AirspeedDiagnoser", "--config", str(args.config)],
                       check=True, env=env, cwd=ROOT)
        fmu = Path(tmp) / "AirspeedDiagnoser.fmu"
        for case in args.cases:
            inp = HERE / f"{case}_in.csv" if args.refs_only else write_inputs(case)
            subprocess.run([sys.executable, "-m", "airspeed_fdi", "check", str(fmu),
                            "--input", str(inp), "--reference", str(args.dest / f"{case}_ref.csv"),
                            "--update"], check=True, env=env, cwd=ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
