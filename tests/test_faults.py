"""The one table of fault codes and the one edge function."""

import numpy as np

from airspeed_fdi import decision, signals
from airspeed_fdi.campaign import evaluate
from airspeed_fdi.cosim import summary
from airspeed_fdi.faults import (
    FAULT_NAMES,
    FAULT_SHORT,
    falling_edges,
    fault_name,
    rising_edges,
)


def test_edges():
    flag = np.array([True, True, False, True, False, False, True])
    assert rising_edges(flag).tolist() == [0, 3, 6]
    assert falling_edges(flag).tolist() == [2, 4]
    assert rising_edges(np.zeros(0, bool)).size == 0 and falling_edges([False]).size == 0


def test_every_user_of_fault_names_takes_them_from_the_table():
    assert set(FAULT_NAMES) == set(FAULT_SHORT) == {0, 1, 2, 3, 9}
    assert fault_name(2) == "GPS/wind" and fault_name(7) == "7"
    assert summary.FAULT_CODES is FAULT_NAMES
    assert evaluate.FAULT_CODES == {**FAULT_SHORT, 0: "missed"}
    assert set(decision.DIRECTIONS) | {decision.FAULT_NONE, decision.FAULT_UNDETERMINED} \
        == set(FAULT_NAMES)
    desc = signals.BY_NAME["fault_code"].description
    assert all(f"{code} {name}" in desc for code, name in FAULT_NAMES.items())
