"""The decision layer piece by piece: every Table II signature (set and signed direction),
the innovation gates, settling, the hold, the alarm rule and each term of the
return-to-normal condition (Sections VIII, IX)."""

import numpy as np
import pytest

from airspeed_fdi.decision import (
    ALARM_RULES,
    DIRECTIONS,
    FAULT_GPS_WIND,
    FAULT_NONE,
    FAULT_PITOT,
    FAULT_PROPULSION,
    FAULT_UNDETERMINED,
    DecisionLogic,
    InnovationGates,
    alarm_due,
    channel_decisions,
    combined_score,
    detecting,
    isolate_direction,
)

GAMMAS = (3000.0, 100.0, 100.0)
QUIET = (1.0, 1.0, 1.0)


def logic(rule="two_of_three", isolation="table", confirm=1.0):
    return DecisionLogic(GAMMAS, 0.5, rule, r_axis=2.0, rdot_axis=1.0, confirm_time=confirm,
                         isolation=isolation)


# ------------------------------------------------------------------ signatures (Table II)
@pytest.mark.parametrize(("offsets", "code"), [
    ((4.0, 4.0, 0.0), FAULT_PITOT),  # pitot error f: R1, R2 move by +f
    ((-4.0, -4.0, 0.0), FAULT_PITOT),  # a negative pitot error, same line
    ((-3.0, 0.0, 3.0), FAULT_GPS_WIND),  # GPS/wind error e: R1 by -e, R3 by +e
    ((3.0, 0.0, -3.0), FAULT_GPS_WIND),
    ((0.0, -2.5, -2.5), FAULT_PROPULSION),  # thrust-model error e: R2, R3 by -e
    ((0.0, 2.5, 2.5), FAULT_PROPULSION),
])
def test_direction_isolation_of_each_signature(offsets, code):
    assert isolate_direction(offsets) == code


@pytest.mark.parametrize("offsets", [
    (3.0, 0.0, 3.0),  # R1 and R3 with the same sign: not a GPS/wind error on v_gps2air
    (0.0, 2.5, -2.5),  # R2 and R3 opposite: not a thrust-model error
    (4.0, -4.0, 0.0),  # R1 and R2 opposite: not a pitot error
    (1.0, 1.0, 1.0),  # all three alike: nothing of Table II
])
def test_direction_isolation_rejects_the_sign_flipped_signatures(offsets):
    """A flipped sign in :data:`DIRECTIONS` would isolate one of these: the sign matters."""
    assert isolate_direction(offsets) == FAULT_UNDETERMINED


def test_directions_follow_from_the_residual_definitions():
    """(17), (37), (38): R1 = v_pitot - v_gps2air, R2 = v_pitot - v_thrust,
    R3 = v_gps2air - v_thrust; an error added to one airspeed moves them as DIRECTIONS says."""
    def residuals(pitot, gps2air, thrust):
        return np.array([pitot - gps2air, pitot - thrust, gps2air - thrust])

    base = residuals(50.0, 50.0, 50.0)
    for code, error in ((FAULT_PITOT, (1.0, 0.0, 0.0)), (FAULT_GPS_WIND, (0.0, 1.0, 0.0)),
                        (FAULT_PROPULSION, (0.0, 0.0, 1.0))):
        moved = residuals(*(50.0 + e for e in error)) - base
        assert tuple(moved) == DIRECTIONS[code]


@pytest.mark.parametrize(("g", "code"), [
    ((5000.0, 200.0, 1.0), FAULT_PITOT),
    ((5000.0, 1.0, 200.0), FAULT_GPS_WIND),
    ((1.0, 200.0, 200.0), FAULT_PROPULSION),
    ((5000.0, 200.0, 200.0), FAULT_UNDETERMINED),
])
def test_table_isolation_at_the_alarm_for_each_signature(g, code):
    d = logic().update(g, 0.0, 0.0, 0.0, 0.0, 0.1)
    assert d.alarm and d.fault_code == code


# ------------------------------------------------------------------ alarm rule
@pytest.mark.parametrize(("fired", "paper", "two"), [
    ({1, 2}, True, True), ({1, 3}, False, True), ({2, 3}, False, True),
    ({1}, False, False), ({3}, False, False), (set(), False, False),
    ({1, 2, 3}, True, True),
])
def test_alarm_rule(fired, paper, two):
    assert alarm_due(fired, "paper") is paper
    assert alarm_due(fired, "two_of_three") is two


def test_unknown_alarm_rule_is_a_value_error_naming_the_field():
    # ("any" became a rule with the v2 design; "anyone" is still unknown)
    with pytest.raises(ValueError,
                       match="alarm_rule: 'anyone' is not one of paper, two_of_three, any"):
        alarm_due({1, 2}, "anyone")
    with pytest.raises(ValueError, match="alarm_rule"):
        logic(rule="anyone")
    with pytest.raises(ValueError, match="alarm_rule"):
        combined_score(np.ones((3, 4)), "anyone")


@pytest.mark.parametrize("rule", ALARM_RULES)
def test_combined_score_reaches_one_exactly_when_the_rule_fires(rule):
    """The campaign's normalised score and the streaming rule agree on every fired set."""
    for fired in ({1}, {2}, {3}, {1, 2}, {1, 3}, {2, 3}, {1, 2, 3}):
        n = np.array([[2.0 if i in fired else 0.3] for i in (1, 2, 3)])
        assert bool(combined_score(n, rule)[0] >= 1.0) is alarm_due(fired, rule)


def test_channel_decisions_are_each_statistic_against_its_threshold():
    assert channel_decisions((3000.0, 99.9, 1e9), GAMMAS) == (True, False, True)


# ------------------------------------------------------------------ gates and settling
def test_settling_mutes_the_detectors_until_settle_time():
    assert not detecting(150.0, 150.0) and detecting(150.1, 150.0) and detecting(0.1, 0.0)


def test_gates_open_after_the_timeout_and_close_when_innovations_are_back():
    gates = InnovationGates(timeout=0.3)
    assert gates.gating
    for _ in range(2):
        gates.update(True, False, holding=False, dt=0.1)
        assert gates.gating  # 0.2 s of rejection: still gating
    gates.update(False, True, holding=False, dt=0.1)  # the EKF's gate rejects too: 0.3 s
    assert not gates.gating and gates.released
    gates.update(True, False, holding=False, dt=0.1)  # stays open while outside
    assert not gates.gating
    gates.update(False, False, holding=False, dt=0.1)  # both inside: gates close again
    assert gates.gating and gates.gated_time == 0.0


def test_gates_do_not_time_out_while_an_estimator_is_held():
    gates = InnovationGates(timeout=0.2)
    for _ in range(10):
        gates.update(True, True, holding=True, dt=0.1)
    assert gates.gating and gates.gated_time == 0.0


def test_observer_gate_holds_the_observer_only_while_gating():
    gates = InnovationGates(timeout=0.1)
    assert gates.hold_observer(False, outside=True)
    assert not gates.hold_observer(False, outside=False)
    gates.update(True, False, holding=False, dt=0.1)  # released
    assert not gates.hold_observer(False, outside=True)
    assert gates.hold_observer(True, outside=False)  # the logic's hold always wins


# ------------------------------------------------------------------ hold
@pytest.mark.parametrize(("g", "ekf", "obs"), [
    ((1499.0, 49.0, 1.0), False, False),  # just below gamma_i / 2
    ((1500.0, 49.0, 1.0), True, False),  # g1 at gamma1 / 2: the EKF is held
    ((1499.0, 50.0, 1.0), False, True),  # g2 at gamma2 / 2: the observer is held
    ((1.0, 1.0, 99.0), False, False),  # g3 only starts a suspicion episode, holds nothing
])
def test_hold_levels(g, ekf, obs):
    d = logic().update(g, 0.0, 0.0, 0.0, 0.0, 0.1)
    assert (d.hold_ekf, d.hold_observer, d.alarm) == (ekf, obs, False)


def test_both_estimators_stay_held_while_the_alarm_is_latched():
    lg = logic()
    lg.update((5000.0, 200.0, 1.0), 0.0, 0.0, 0.0, 0.0, 0.1)
    d = lg.update((5000.0, 1.0, 1.0), 0.0, 0.0, 0.0, 0.0, 0.1)  # g2 low, r4 > 1 below
    d = lg.update(QUIET, 5.0, 0.0, 0.0, 0.0, 0.1)
    assert d.alarm and d.hold_ekf and d.hold_observer


# ------------------------------------------------------------------ return to normal
def _latched():
    lg = logic(confirm=1.0)
    assert lg.update((5000.0, 200.0, 1.0), 0.0, 0.0, 0.0, 0.0, 0.1).alarm
    return lg


def _after(lg, g, r1=0.0, r1_dot=0.0, r2=0.0, r2_dot=0.0, seconds=3.0):
    d = None
    for _ in range(int(round(seconds / 0.1))):
        d = lg.update(g, r1, r1_dot, r2, r2_dot, 0.1)
    return d


def test_return_to_normal_when_r4_and_all_three_h0_hold_for_the_confirm_time():
    d = _after(_latched(), QUIET)
    assert not d.alarm and d.normal_restored and d.fault_code == FAULT_NONE
    assert not (d.hold_ekf or d.hold_observer)


@pytest.mark.parametrize(("g", "what"), [
    ((3000.0, 1.0, 1.0), "g1 >= gamma1"),
    ((1.0, 100.0, 1.0), "g2 >= gamma2"),
    ((1.0, 1.0, 100.0), "g3 >= gamma3"),
])
def test_no_return_to_normal_while_any_detector_decides_h1(g, what):
    """Each of g1 < gamma1, g2 < gamma2, g3 < gamma3 is needed in the condition."""
    d = _after(_latched(), g, seconds=5.0)
    assert d.alarm and not d.normal_restored, what


@pytest.mark.parametrize(("r1", "r1_dot", "r2", "r2_dot"), [
    (2.5, 0.0, 0.0, 0.0), (0.0, 1.5, 0.0, 0.0), (0.0, 0.0, 2.5, 0.0), (0.0, 0.0, 0.0, 1.5),
    (1.6, 0.7, 0.0, 0.0),  # inside each axis, outside the ellipse: 0.64 + 0.49 > 1
])
def test_no_return_to_normal_outside_the_r4_ellipse(r1, r1_dot, r2, r2_dot):
    d = _after(_latched(), QUIET, r1, r1_dot, r2, r2_dot, seconds=5.0)
    assert d.alarm and d.r4 > 1.0


def test_return_to_normal_needs_the_whole_confirm_time():
    lg = _latched()
    d = _after(lg, QUIET, seconds=0.9)
    assert d.alarm
    d = _after(lg, QUIET, seconds=0.2)  # (sums of 0.1 s fall a hair short of 1.0 at ten)
    assert not d.alarm and d.normal_restored
