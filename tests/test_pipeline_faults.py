"""End to end through the whole pipeline, one test per fault family: the fault is detected
after its onset and not before, isolated with the right code of Table II, and once the
fault is gone every channel returns to H0 and the alarm resets (Section IX).

Telemetry from :func:`airspeed_fdi.synthetic.synthetic_flight` (seeded), a fault added to
the one sensor or model it concerns from 300 s to 420 s.  Thresholds are calibrated as a
user would: three times the largest statistic of two fault-free flights of other seeds
(after settling), with the ``two_of_three`` alarm rule so that GPS and propulsion faults can
raise the alarm.  The ramp and the clog are the fast ones of their families (1 m/s^2, a
5 s blockage time constant): slower ones are partly absorbed by the estimators before the
hold and are isolated as undetermined by this design (issue 13, section 2).
"""

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.faults import (
    FAULT_GPS_WIND,
    FAULT_PITOT,
    FAULT_PROPULSION,
    rising_edges,
)
from airspeed_fdi.synthetic import synthetic_flight

DT = 0.1
DURATION_S = 700.0
ONSET_S, END_S = 300.0, 420.0
SETTLE_S = 100.0
MARGIN = 3.0  #: thresholds at this many times the fault-free maxima


def _faulty(kind: str, tel: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    t = tel["time"]
    on = (t >= ONSET_S) & (t < END_S)
    age = t - ONSET_S
    tel = dict(tel)
    if kind == "pitot_step":  # (45): +8 m/s on the pitot
        tel["v_pitot"] = tel["v_pitot"] + np.where(on, 8.0, 0.0)
    elif kind == "pitot_ramp":  # (46): 1 m/s^2 up to 10 m/s
        tel["v_pitot"] = tel["v_pitot"] + np.where(on, np.minimum(1.0 * age, 10.0), 0.0)
    elif kind == "pitot_clog":  # the reading sinks to half the airspeed, time constant 5 s
        tel["v_pitot"] = tel["v_pitot"] * np.where(on, 1.0 - 0.5 * (1.0 - np.exp(-age / 5.0)),
                                                   1.0)
    elif kind == "gps_velocity_bias":  # +8 m/s on the GPS ground speed
        tel["v_gps"] = tel["v_gps"] + np.where(on, 8.0, 0.0)
    elif kind == "thrust_loss":  # the propeller gives less thrust: the autopilot spins it
        tel["n_prop"] = tel["n_prop"] * np.where(on, 1.15, 1.0)  # 15 % faster to hold speed
    else:
        raise AssertionError(kind)
    return tel


@pytest.fixture(scope="module")
def config() -> DiagnoserConfig:
    base = DiagnoserConfig(alarm_rule="two_of_three", settle_time=SETTLE_S)
    never = base.replace(gamma1=1e300, gamma2=1e300, gamma3=1e300)
    peak = np.zeros(3)
    for seed in (11, 12):  # calibration flights: other seeds than the test flights
        out = Diagnoser(never).run(synthetic_flight(DURATION_S, DT, seed=seed, config=base), DT)
        after = out["time"] > SETTLE_S
        peak = np.maximum(peak, [out[f"g{i}"][after].max() for i in (1, 2, 3)])
    g1, g2, g3 = np.maximum(MARGIN * peak, 10.0)
    return base.replace(gamma1=float(g1), gamma2=float(g2), gamma3=float(g3))


def test_fault_free_flight_raises_no_alarm(config):
    out = Diagnoser(config).run(synthetic_flight(DURATION_S, DT, seed=3, config=config), DT)
    assert not out["alarm"].any() and not out["fault_code"].any()


@pytest.mark.parametrize("engine", ["auto", "reference"])
@pytest.mark.parametrize(("kind", "code"), [
    ("pitot_step", FAULT_PITOT),
    ("pitot_ramp", FAULT_PITOT),
    ("pitot_clog", FAULT_PITOT),
    ("gps_velocity_bias", FAULT_GPS_WIND),
    ("thrust_loss", FAULT_PROPULSION),
])
def test_fault_is_detected_isolated_and_every_channel_returns_to_normal(config, kind, code,
                                                                       engine):
    """Through the compiled kernel and through the reference objects (the decision layer)."""
    tel = _faulty(kind, synthetic_flight(DURATION_S, DT, seed=3, config=config))
    out = Diagnoser(config, engine=engine).run(tel, DT)
    t = out["time"]
    alarms = rising_edges(out["alarm"])
    assert alarms.size == 1, f"{kind}: alarms at {t[alarms]} s"
    k = int(alarms[0])
    assert ONSET_S <= t[k] <= ONSET_S + 20.0, f"{kind}: alarm at {t[k]} s"
    # the code once the isolation is frozen (isolation_time after the onset), while latched
    restored = rising_edges(out["normal_restored"])
    assert restored.size == 1, f"{kind}: no return to normal"
    j = int(restored[0])
    assert END_S < t[j] <= END_S + 30.0, f"{kind}: normal restored at {t[j]} s"
    frozen = (t > t[k] + config.isolation_time) & (np.arange(t.size) < j)
    assert frozen.any() and np.all(out["fault_code"][frozen] == code), \
        f"{kind}: fault codes {np.unique(out['fault_code'][frozen])}, expected {code}"
    assert out["alarm"][k:j].all()  # latched from the alarm to the reset
    # back to normal on every channel: each statistic below its threshold, no decision H1
    rest = np.arange(t.size) >= j
    assert not out["alarm"][rest].any() and np.all(out["fault_code"][rest] == 0)
    gammas = (config.gamma1, config.gamma2, config.gamma3)
    for i in (1, 2, 3):
        assert not out[f"d{i}"][rest].any(), f"{kind}: d{i} after the reset"
        assert np.all(out[f"g{i}"][rest] < gammas[i - 1])
