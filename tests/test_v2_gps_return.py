"""A fault isolated as GPS returns to normal only once its normal period spans
``v2_gps_return_turn_rad`` of GPS course (RayDecisionLogic, the numba kernel, the C core).

R1 and R3 see a GPS velocity error only through the held wind estimate; a stale wind can
cancel the error on one course (a held-out moderate flight restored 545 s after its alarm with
the bias still on), never over half a turn.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROOT, gps_fault_episode

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.decision import RayDecisionLogic, signature_rays
from airspeed_fdi.faults import FAULT_GPS_WIND, FAULT_NONE, FAULT_PITOT
from airspeed_fdi.signals import OUTPUT_NAMES

DT = 0.1
SHIPPED = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")


def _logic(turn: float) -> RayDecisionLogic:
    return RayDecisionLogic(gammas=(1.0, 1.0, 1.0, 1.0), hold_fraction=0.5,
                            alarm_rule="any", r_axis=2.0, rdot_axis=1.0, confirm_time=1.0,
                            rays=signature_rays(0.2, 0.05), isolation_time=0.0,
                            gps_return_turn=turn)


def _alarm(logic: RayDecisionLogic, residuals: tuple[float, float, float]) -> None:
    d = logic.update((0.0, 0.0, 2.0, 0.0), 0.0, 0.0, 0.0, 0.0, DT, residuals, (0, 0, 0), 0.0)
    assert d.alarm


def _normal(logic: RayDecisionLogic, courses: np.ndarray) -> list[bool]:
    """Samples with every channel quiet and R4 inside its ellipse, at these courses."""
    return [logic.update((0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, DT, (0.0, 0.0, 0.0),
                         (0, 0, 0), float(c)).alarm for c in courses]


def test_a_gps_fault_returns_only_after_half_a_turn_of_normal_residuals():
    logic = _logic(math.pi)
    _alarm(logic, (-5.0, 0.0, 5.0))  # on the GPS ray of Table II
    assert logic.fault_code == FAULT_GPS_WIND
    # 30 s of normal residuals on a straight leg: confirm_time (1 s) is long past
    assert all(_normal(logic, np.zeros(300)))
    # then a turn at 3 deg/s: the return comes once the period spans pi rad
    turn = np.radians(3.0) * DT * np.arange(1, 1000)
    still = _normal(logic, turn)
    k = still.index(False)
    assert turn[k] >= math.pi > turn[k - 1] and logic.fault_code == FAULT_NONE


def test_a_broken_normal_period_starts_its_turn_again():
    logic = _logic(math.pi)
    _alarm(logic, (-5.0, 0.0, 5.0))
    half = np.linspace(0.0, 2.0, 100)  # 2 rad of the turn, normal
    assert all(_normal(logic, half))
    d = logic.update((0.0, 0.0, 0.0, 0.0), 3.0, 0.0, 0.0, 0.0, DT)  # R1 off the ellipse
    assert d.alarm and math.isnan(logic.normal_course_lo)
    # the next normal period needs its own pi: 2 more rad are not enough
    assert all(_normal(logic, 2.0 + np.linspace(0.0, 2.0, 100)))
    assert not all(_normal(logic, 4.0 + np.linspace(0.0, 1.5, 100)))


@pytest.mark.parametrize("turn, residuals", [(0.0, (-5.0, 0.0, 5.0)),
                                             (math.pi, (5.0, 5.0, 0.0))])
def test_other_faults_and_the_rule_switched_off_return_after_confirm_time(turn, residuals):
    logic = _logic(turn)
    _alarm(logic, residuals)
    assert logic.fault_code == (FAULT_GPS_WIND if turn == 0.0 else FAULT_PITOT)
    still = _normal(logic, np.zeros(30))
    elapsed, k = 0.0, 0
    while True:  # the normal time accumulated sample by sample reaches confirm_time (1 s)
        elapsed += DT
        if elapsed >= 1.0:
            break
        k += 1
    assert still.index(False) == k


def test_without_a_course_a_gps_fault_stays_latched():
    logic = _logic(math.pi)
    _alarm(logic, (-5.0, 0.0, 5.0))
    assert all(_normal(logic, np.full(200, math.nan)))


def test_the_turn_field_is_checked_and_appended_last():
    import dataclasses

    names = [f.name for f in dataclasses.fields(DiagnoserConfig)]
    # appended after the jumps' fields: the earlier fields keep their FMU value references
    assert names.index("v2_gps_return_turn_rad") == names.index("threshold_r3_gps_jump") + 1
    assert SHIPPED.v2_gps_return_turn_rad == pytest.approx(math.pi)
    with pytest.raises(ValueError, match="v2_gps_return_turn_rad"):
        DiagnoserConfig(v2_gps_return_turn_rad=-0.1)


@pytest.fixture(scope="module")
def gps_episode() -> dict[str, np.ndarray]:
    return gps_fault_episode()


def _edges(out: dict[str, np.ndarray]) -> list[float]:
    a = out["alarm"].astype(int)
    return [round(float(out["time"][k]), 1) for k in np.flatnonzero(np.diff(a)) + 1]


@pytest.mark.parametrize("turn", [math.pi, 0.0])
def test_the_kernel_equals_the_objects_through_a_gps_fault_and_its_return(gps_episode, turn):
    cfg = SHIPPED.replace(v2_gps_return_turn_rad=turn)
    fast = Diagnoser(cfg).run(gps_episode, DT)
    ref = Diagnoser(cfg, engine="reference").run(gps_episode, DT)
    for name in OUTPUT_NAMES:
        np.testing.assert_allclose(np.asarray(fast[name], float), np.asarray(ref[name], float),
                                   rtol=1e-9, atol=1e-12, err_msg=name)
    on, off = _edges(ref)
    assert 300.0 < on < 301.0 and set(ref["fault_code"][ref["alarm"]].tolist()) == {2}
    t = gps_episode["time"]
    psi = np.unwrap(gps_episode["psi_gps"])
    if turn == 0.0:
        assert 500.0 < off < 560.0  # confirm_time after the residuals settle
    else:  # a later return, once a normal stretch spans half a turn
        assert off > 560.0
        assert np.ptp(psi[(t > off - 200.0) & (t <= off)]) >= math.pi
