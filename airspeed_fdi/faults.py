"""Fault codes, their names, and the rising edges of event flags: one home for both.

The diagnoser's ``fault_code`` output, the FMU's variable of the same name, the demo, the log
replay, the co-simulation summary, the monitor and the campaigns all name a code from
:data:`FAULT_NAMES` (long form, as shown to an operator) or :data:`FAULT_SHORT` (one word,
as used in campaign tables), and find alarm onsets and returns to normal with
:func:`rising_edges`.
"""

from __future__ import annotations

import numpy as np

FAULT_NONE = 0
FAULT_PITOT = 1
FAULT_GPS_WIND = 2
FAULT_PROPULSION = 3
FAULT_UNDETERMINED = 9

#: fault code -> name shown to an operator
FAULT_NAMES: dict[int, str] = {
    FAULT_NONE: "none",
    FAULT_PITOT: "pitot",
    FAULT_GPS_WIND: "GPS/wind",
    FAULT_PROPULSION: "propulsion/thrust model",
    FAULT_UNDETERMINED: "undetermined",
}
#: fault code -> one-word class name of the campaign tables (confusion matrices)
FAULT_SHORT: dict[int, str] = {
    FAULT_NONE: "none",
    FAULT_PITOT: "pitot",
    FAULT_GPS_WIND: "gps",
    FAULT_PROPULSION: "propulsion",
    FAULT_UNDETERMINED: "undetermined",
}
#: the fault_code variable's description: "0 none, 1 pitot, 2 GPS/wind, ..."
FAULT_CODE_DESCRIPTION = ", ".join(f"{code} {name}" for code, name in FAULT_NAMES.items())


def fault_name(code: int) -> str:
    """The operator's name of a fault code (the code as text if it is not in the table)."""
    return FAULT_NAMES.get(int(code), str(int(code)))


def rising_edges(flag: np.ndarray) -> np.ndarray:
    """Indices where a Boolean series turns True (index 0 counts when it starts True)."""
    flag = np.asarray(flag, dtype=bool)
    return np.flatnonzero(flag & ~np.concatenate(([False], flag[:-1])))


def falling_edges(flag: np.ndarray) -> np.ndarray:
    """Indices of the first False sample after a run of True (the series turns False)."""
    flag = np.asarray(flag, dtype=bool)
    return np.flatnonzero(~flag & np.concatenate(([False], flag[:-1])))
