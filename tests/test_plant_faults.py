"""Fault profiles (45)/(46), icing, clogging physics, GPS and propulsion faults in flight."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from airspeed_fdi.plant import AircraftSim, isa, load_scenario, simulate_flight
from airspeed_fdi.plant.faults import icing_profile, ramp_profile, step_profile
from airspeed_fdi.plant.scenario import SCENARIOS_DIR

BASE = load_scenario(SCENARIOS_DIR / "fault_free_light.toml")


def test_step_profile_is_45():
    assert step_profile(9.9, 10.0, 6.5) == 0.0
    assert step_profile(10.0, 10.0, 6.5) == 6.5
    assert step_profile(1e6, 10.0, -3.0) == -3.0


def test_ramp_profile_is_46():
    a_r, s_r, t_f = 7.5, 0.5, 100.0
    assert ramp_profile(99.99, t_f, a_r, s_r) == 0.0
    assert ramp_profile(100.0, t_f, a_r, s_r) == 0.0
    assert ramp_profile(104.0, t_f, a_r, s_r) == pytest.approx(2.0, abs=1e-12)
    assert ramp_profile(t_f + a_r / s_r, t_f, a_r, s_r) == pytest.approx(a_r)
    assert ramp_profile(500.0, t_f, a_r, s_r) == a_r
    assert ramp_profile(104.0, t_f, -a_r, s_r) == pytest.approx(-2.0, abs=1e-12)


def test_icing_grows_holds_and_recovers():
    f = [icing_profile(t, 100.0, 10.0, 0.05, 300.0, 100.0) for t in (99, 200, 400, 450, 500)]
    assert f == pytest.approx([0.0, -5.0, -10.0, -5.0, 0.0])


@pytest.mark.parametrize("kind, extra, profile", [
    ("pitot_step", {}, lambda t: step_profile(t, 60.0, 8.0)),
    ("pitot_ramp", {"fault.rate": 0.5}, lambda t: ramp_profile(t, 60.0, 8.0, 0.5)),
])
def test_pitot_fault_in_flight_is_exactly_the_profile(kind, extra, profile):
    sc = BASE.with_overrides({"duration_s": 120.0, "fault.type": kind, "fault.onset_s": 60.0,
                              "fault.magnitude": 8.0, **extra})
    f = simulate_flight(sc)
    t = f.truth["time"]
    expected = np.array([profile(x) for x in t])
    np.testing.assert_allclose(f.truth["fault_value"], expected, atol=1e-9)
    np.testing.assert_allclose(f.telemetry["v_pitot"] - f.truth["v_pitot_healthy"], expected,
                               atol=1e-9)
    assert np.array_equal(f.truth["fault_active"], t >= 60.0)
    # identical to the fault-free flight of the same seed until the onset
    ref = simulate_flight(sc.with_overrides({"fault.type": "none"}))
    before = t < 60.0
    assert np.array_equal(f.telemetry["v_pitot"][before], ref.telemetry["v_pitot"][before])
    # and the autopilot, holding the pitot airspeed, makes the true airspeed fall after it
    late = t > 110.0
    assert f.truth["v_air_true"][late].mean() < ref.truth["v_air_true"][late].mean() - 4.0


def test_clogged_pitot_follows_altitude_not_airspeed():
    sc = BASE.with_overrides({"duration_s": 400.0, "wind.turbulence": "none",
                              "fault.type": "pitot_clog", "fault.onset_s": 60.0,
                              "fault.duration_s": 10.0, "fault.time_constant_s": 0.0})
    sim = AircraftSim(sc)
    rows = [sim.sample]
    while sim.time < 100.0:
        rows.append(sim.step())
    # sealed: command a 40 m climb; the trapped total pressure now reads higher airspeed
    sim.autopilot.spec = dataclasses.replace(sim.autopilot.spec, altitude_cmd=340.0)
    while not sim.done:
        rows.append(sim.step(speed_hold_enable=False))  # fixed throttle: no loop reaction
    t = np.array([r["time"] for r in rows])
    vp = np.array([r["v_pitot"] for r in rows])
    h = np.array([r["altitude"] for r in rows])
    v_true = np.array([r["v_air_true"] for r in rows])
    sealed = t > 75.0
    # the reading predicted from the trapped pressure and the static pressure at altitude
    p_s = np.array([isa.pressure(x) for x in h])
    rho = np.array([isa.density_at_pressure(x) for x in p_s])
    i0 = np.argmax(sealed)
    p_trapped = p_s[i0] + 0.5 * rho[i0] * np.mean(vp[i0:i0 + 50]) ** 2
    predicted = np.sqrt(2 * (p_trapped - p_s) / rho)
    assert np.sqrt(np.mean((vp[sealed] - predicted[sealed]) ** 2)) < 1.0
    assert h[-1] > 330.0
    assert vp[-1] - vp[i0] > 4.0  # climbing raised the reading ...
    assert v_true[-1] < v_true[i0]  # ... while the aircraft, climbing, slowed down


def test_clog_with_leak_under_reads_and_the_speed_hold_overspeeds():
    sc = BASE.with_overrides({"duration_s": 300.0, "fault.type": "pitot_clog",
                              "fault.onset_s": 60.0, "fault.time_constant_s": 150.0})
    f = simulate_flight(sc)
    late = f.truth["time"] > 200.0
    assert np.all(f.truth["fault_value"][late] < -10.0)
    assert f.truth["v_air_true"][late].mean() > 60.0  # throttle opened on the false reading
    assert f.telemetry["throttle"][late].mean() > 0.95


def test_gps_and_propulsion_faults():
    g = simulate_flight(BASE.with_overrides({"duration_s": 100.0, "fault.type": "gps_bias",
                                             "fault.onset_s": 50.0, "fault.magnitude": 5.0}))
    ref = simulate_flight(BASE.with_overrides({"duration_s": 100.0}))
    after = g.telemetry["time"] > 51.0
    diff = g.telemetry["v_gps"][after] - ref.telemetry["v_gps"][after]
    assert np.median(diff) == pytest.approx(5.0, abs=0.3)
    c = simulate_flight(BASE.with_overrides({"duration_s": 100.0, "fault.type": "gps_course",
                                             "fault.onset_s": 50.0, "fault.magnitude": 0.3}))
    err = (c.telemetry["psi_gps"] - c.truth["course"] + math.pi) % (2 * math.pi) - math.pi
    assert np.median(err[c.telemetry["time"] > 51.0]) == pytest.approx(0.3, abs=0.05)
    # thrust loss: same airspeed held (pitot healthy), so more rpm and throttle
    th = simulate_flight(BASE.with_overrides({"duration_s": 200.0, "fault.type": "thrust_loss",
                                              "fault.onset_s": 50.0, "fault.magnitude": 0.3}))
    late = th.telemetry["time"] > 150.0
    assert th.telemetry["n_prop"][late].mean() > ref.telemetry["n_prop"].mean() + 3.0
    assert th.truth["v_air_true"][late].mean() == pytest.approx(50.0, abs=1.0)


def test_spikes_and_dropouts_are_intermittent():
    sc = BASE.with_overrides({"duration_s": 200.0, "fault.type": "pitot_spikes",
                              "fault.onset_s": 50.0, "fault.duration_s": 100.0,
                              "fault.magnitude": 15.0, "fault.probability": 0.05})
    f = simulate_flight(sc)
    fv, t = f.truth["fault_value"], f.truth["time"]
    hit = fv != 0.0
    assert not hit[(t < 50.0) | (t >= 150.0)].any()
    frac = hit[(t >= 50.0) & (t < 150.0)].mean()
    assert 0.03 < frac < 0.07
    assert np.any(f.telemetry["v_pitot"][hit] == 0.0)  # dropouts
    assert np.any(np.isclose(np.abs(fv[hit]), 15.0))  # spikes
