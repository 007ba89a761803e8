"""Regression case on real flight data: the Cyclone2 tailsitter trace in tests/data (10 Hz,
derived by examples/cyclone2_trace.py --update-trace from TU Delft MAVLab's data set,
CC BY 4.0), read and replayed fault free and with injected pitot faults."""

from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.inject import FaultSpec
from airspeed_fdi.logs.replay import replay
from airspeed_fdi.thresholds import design_threshold

TRACE = Path(__file__).parent / "data" / "cyclone2_telemetry.csv"
#: a Cyclone2 configuration (hover k_T0, k_T1 from the cruise propulsive power, Theta_uu by
#: least squares on (18)), as an earlier examples/replay_cyclone2.py fitted it
CYCLONE2 = DiagnoserConfig().replace(
    mass=1.0, wing_area=0.2, prop_diameter=0.2032, k_t0=0.2998, k_t1=-0.4047,
    theta_uu0=0.04812, n_max=200.0, u_max=30.0, ekf_r=0.01, settle_time=15.0, v_max=60.0,
    ekf_p0_wind_speed=4.0, observer_gain=1.5)


@pytest.fixture(scope="module")
def log():
    return read_log(TRACE)


@pytest.fixture(scope="module")
def config(log):
    """Thresholds from the fault-free forward flight, (43)-(44), 0.01 false alarms/h."""
    flight = log.window(None, 85.0)
    free = CYCLONE2.replace(gamma1=1e300, gamma2=1e300, gamma3=1e300)
    out = replay(flight, free).outputs
    t = flight.telemetry["time"]
    settled = (t > 15.0 + 2.5) & out["input_ok"]
    gammas = {f"gamma{i}": design_threshold([out[f"g{i}"][settled]], 0.01, 0.1).gamma
              for i in (1, 2, 3)}
    return CYCLONE2.replace(**gammas)


def test_trace_is_small_credited_and_read_as_logged(log):
    assert TRACE.stat().st_size < 200_000
    head = TRACE.read_text().splitlines()[:8]
    assert any("TU Delft MAVLab" in line for line in head)
    assert any("CC BY 4.0" in line for line in head)
    assert len(log) == 870 and log.dt == pytest.approx(0.1)
    report = log.report
    assert not report.alpha_logged  # the data set has no angle of attack
    assert report.signals["throttle"].source is None
    # forward flight: airspeed 10-20 m/s, equivalent fixed-wing pitch -6..37 deg (median 18)
    fwd = (log.telemetry["time"] > 8.0) & (log.telemetry["time"] < 84.0)
    assert np.all((log.telemetry["v_pitot"][fwd] > 10) & (log.telemetry["v_pitot"][fwd] < 21))
    pitch = np.degrees(log.telemetry["theta"][fwd])
    assert np.all((pitch > -10.0) & (pitch < 45.0)) and 15.0 < np.median(pitch) < 25.0
    # hover pitch (theta_fw near 90 deg) is outside the fixed-wing range and was dropped
    assert np.isnan(log.telemetry["theta"][:20]).all()


def test_fault_free_flight_raises_no_alarm(log, config):
    res = replay(log.window(None, 85.0), config)
    assert res.summary["alarms"] == []
    t = res.inputs["time"]
    settled = t > 20.0
    assert np.std(res.outputs["r1"][settled]) < 1.0  # m/s
    assert np.std(res.outputs["r2"][settled]) < 1.5


@pytest.mark.parametrize("fault", [FaultSpec("step", 35.0, amplitude=8.0),
                                   FaultSpec("step", 35.0, amplitude=-8.0),
                                   FaultSpec("step", 65.0, amplitude=5.0)])
def test_injected_steps_are_detected_as_pitot_faults(log, config, fault):
    s = replay(log.window(None, 85.0), config, fault).summary
    f = s["fault"]
    assert s["false_alarms_before_onset"] == 0
    assert f["detected"] and f["delay_s"] < 10.0
    assert f["isolated_as"] == "pitot"
