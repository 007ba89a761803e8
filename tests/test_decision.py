"""Decision logic (Sections VIII, IX): hold, alarm rule, Table II isolation, return to normal."""

import pytest

from airspeed_fdi.decision import (
    FAULT_GPS_WIND,
    FAULT_NONE,
    FAULT_PITOT,
    FAULT_PROPULSION,
    FAULT_UNDETERMINED,
    DecisionLogic,
    isolate,
)

GAMMAS = (3000.0, 100.0, 100.0)


def logic(rule="paper", confirm=2.0):
    return DecisionLogic(GAMMAS, 0.5, rule, r_axis=2.0, rdot_axis=1.0, confirm_time=confirm)


@pytest.mark.parametrize(("fired", "code"), [
    (set(), FAULT_NONE), ({1, 2}, FAULT_PITOT), ({1, 3}, FAULT_GPS_WIND),
    ({2, 3}, FAULT_PROPULSION), ({1, 2, 3}, FAULT_UNDETERMINED), ({1}, FAULT_UNDETERMINED),
])
def test_table_ii_signatures(fired, code):
    assert isolate(fired) == code


def test_hold_at_half_threshold_without_alarm():
    d = logic().update((1600.0, 1.0, 1.0), 0, 0, 0, 0, 0.1)
    assert d.hold_ekf and not d.hold_observer and not d.alarm
    d = logic().update((1400.0, 60.0, 1.0), 0, 0, 0, 0, 0.1)
    assert not d.hold_ekf and d.hold_observer


def test_paper_rule_needs_r1_and_r2_within_one_episode():
    lg = logic()
    assert not lg.update((3500.0, 60.0, 1.0), 0, 0, 0, 0, 0.1).alarm  # g1 fires, g2 holds
    d = lg.update((1800.0, 120.0, 1.0), 0, 0, 0, 0, 0.1)  # g2 fires later, g1 still held
    assert d.alarm and d.fault_code == FAULT_PITOT


def test_episode_ends_without_alarm():
    lg = logic()
    lg.update((3500.0, 1.0, 1.0), 0, 0, 0, 0, 0.1)
    lg.update((10.0, 1.0, 1.0), 0, 0, 0, 0, 0.1)  # back below the hold level: episode over
    assert not lg.update((10.0, 200.0, 1.0), 0, 0, 0, 0, 0.1).alarm


def test_paper_rule_ignores_gps_and_propulsion_signatures_two_of_three_isolates_them():
    assert not logic().update((3500.0, 1.0, 500.0), 0, 0, 0, 0, 0.1).alarm
    d = logic("two_of_three").update((3500.0, 1.0, 500.0), 0, 0, 0, 0, 0.1)
    assert d.alarm and d.fault_code == FAULT_GPS_WIND
    d = logic("two_of_three").update((1.0, 500.0, 500.0), 0, 0, 0, 0, 0.1)
    assert d.alarm and d.fault_code == FAULT_PROPULSION


def _alarmed():
    lg = logic()
    assert lg.update((5000.0, 500.0, 1.0), 5.0, 0.0, 5.0, 0.0, 0.1).alarm
    return lg


def test_alarm_latches_and_holds_until_return_to_normal_is_confirmed():
    lg = _alarmed()
    for _ in range(19):  # 1.9 s of normal behaviour: not yet confirmed (2 s)
        d = lg.update((1.0, 1.0, 1.0), 0.1, 0.0, 0.1, 0.0, 0.1)
        assert d.alarm and d.hold_ekf and d.hold_observer and not d.normal_restored
    d = lg.update((1.0, 1.0, 1.0), 0.1, 0.0, 0.1, 0.0, 0.1)
    assert not d.alarm and d.normal_restored and d.fault_code == FAULT_NONE
    assert not d.hold_ekf and not d.hold_observer


def test_fast_zero_crossing_does_not_reset_the_alarm():
    """Section IX-A: R crosses zero with a large slope while the GLRTs briefly say H0."""
    lg = _alarmed()
    for k in range(200):
        r = 4.0 - 0.8 * (k % 10)  # saw-tooth crossing zero at -8 m/s^2
        d = lg.update((1.0, 1.0, 1.0), r, -8.0, r, -8.0, 0.1)
        assert d.r4 > 1.0 and d.alarm


def test_r4_is_the_ellipse_of_48():
    lg = logic()
    assert lg.r4(1.0, 0.5, 0.0, 0.0) == pytest.approx((1 / 2) ** 2 + 0.5**2)
    assert lg.r4(0.0, 0.0, 2.0, 1.0) == pytest.approx(2.0)


def test_interrupted_normal_stretch_restarts_the_confirmation_clock():
    lg = _alarmed()
    for _ in range(15):
        lg.update((1.0, 1.0, 1.0), 0.1, 0.0, 0.1, 0.0, 0.1)
    lg.update((4000.0, 1.0, 1.0), 0.1, 0.0, 0.1, 0.0, 0.1)  # H1 again on g1
    for _ in range(19):
        assert lg.update((1.0, 1.0, 1.0), 0.1, 0.0, 0.1, 0.0, 0.1).alarm


def test_isolation_is_refined_for_isolation_time_after_the_alarm_then_frozen():
    """A slow fault partly absorbed before the hold: at the onset the offsets look like a
    propulsion fault; as the held estimators let R1 and R2 grow, the pitot direction wins."""
    lg = DecisionLogic(GAMMAS, 0.5, "two_of_three", 2.0, 1.0, 2.0, isolation="direction",
                       isolation_time=0.95)
    d = lg.update((1.0, 500.0, 500.0), 0, 0, 0, 0, 0.1, offsets=(-1.0, -6.0, -5.0))
    assert d.alarm and d.fault_code == FAULT_PROPULSION
    for k in range(1, 10):
        d = lg.update((5000.0, 500.0, 500.0), 0, 0, 0, 0, 0.1,
                      offsets=(-1.0 - 3 * k, -6.0 - 3 * k, -5.0))
    assert d.fault_code == FAULT_PITOT
    for _ in range(20):  # past isolation_time: frozen whatever the offsets do
        d = lg.update((5000.0, 500.0, 500.0), 0, 0, 0, 0, 0.1, offsets=(0.0, -9.0, -9.0))
    assert d.fault_code == FAULT_PITOT
