"""The composed system: AirframeSim feeding AirspeedDiagnoser, wired by name.

The same connection table is what ``build_fmu.py`` writes into ``models/AirspeedFDI.ssp``
(open loop); the optional feedback (the alarm releases the autopilot's speed hold) needs a
Boolean negation, which the SSP masters used here do not apply, so it is only offered by
:mod:`airspeed_fdi.cosim.master`.
"""

from __future__ import annotations

from pathlib import Path

from airspeed_fdi.cosim.master import Connection, Master, connect_by_name
from airspeed_fdi.signals import INPUT_NAMES

AIRFRAME, DIAGNOSER = "airframe", "diagnoser"
FMU_FILES = {AIRFRAME: "AirframeSim.fmu", DIAGNOSER: "AirspeedDiagnoser.fmu"}
#: the native C diagnoser (``build_fmu.py --only AirspeedDiagnoserNative``): the same
#: variables as AirspeedDiagnoser.fmu, detection "v2" only
NATIVE_DIAGNOSER_FILE = "AirspeedDiagnoserNative.fmu"
FEEDBACK = Connection(f"{DIAGNOSER}.alarm", f"{AIRFRAME}.speed_hold_enable", negate=True)


def system_connections(feedback: bool = False) -> list[Connection]:
    """Every telemetry output of the airframe -> the diagnoser input of the same name."""
    connections = connect_by_name(AIRFRAME, DIAGNOSER, INPUT_NAMES)
    return connections + [FEEDBACK] if feedback else connections


def system_master(fmu_dir: str | Path, feedback: bool = False,
                  step_size: float = 0.1, native_diagnoser: bool = False) -> Master:
    """A master over the two FMUs in ``fmu_dir``; ``native_diagnoser``: the native C
    diagnoser (:data:`NATIVE_DIAGNOSER_FILE`, detection "v2" only) in place of the
    pythonfmu one."""
    fmu_dir = Path(fmu_dir)
    files = dict(FMU_FILES)
    if native_diagnoser:
        files[DIAGNOSER] = NATIVE_DIAGNOSER_FILE
    return Master({name: fmu_dir / file for name, file in files.items()},
                  system_connections(feedback), step_size)
