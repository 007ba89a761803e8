"""Whole flights: every scenario runs, reproducibility, step loop == simulate_flight,
pickling, loss of control ends cleanly, fail-safe mode, nominal J."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from airspeed_fdi.plant import AircraftSim, load_scenario, scenario_paths, simulate_flight
from airspeed_fdi.plant.scenario import SCENARIOS_DIR
from airspeed_fdi.signals import TELEMETRY_NAMES

LIGHT = load_scenario(SCENARIOS_DIR / "fault_free_light.toml")
SHORT = LIGHT.with_overrides({"duration_s": 60.0})


def _assert_clean(flight) -> None:
    for table in (flight.telemetry, flight.truth):
        for key, arr in table.items():
            assert arr.dtype == bool or np.all(np.isfinite(arr)), key
            assert len(arr) == len(flight.telemetry["time"]), key


@pytest.fixture(scope="module")
def all_flights():
    return {p.stem: simulate_flight(load_scenario(p)) for p in scenario_paths()}


def test_every_scenario_runs_and_only_the_incidents_lose_control(all_flights):
    assert len(all_flights) >= 8
    lost = {name for name, f in all_flights.items() if f.loss_of_control_time is not None}
    assert lost == {"pitot_clog", "engine_failure"}
    for f in all_flights.values():
        _assert_clean(f)
        assert tuple(f.telemetry) == TELEMETRY_NAMES
        assert f.telemetry["gps_valid"].dtype == bool


def test_the_clog_incident_resembles_the_paper(all_flights):
    f = all_flights["pitot_clog"]
    onset = f.scenario.fault.onset_s
    assert f.loss_of_control_reason == "roll limit cycle"
    assert 150.0 < f.loss_of_control_time - onset < 400.0  # paper: ~200 s
    t = f.telemetry["time"]
    before, late = t < onset, t > f.loss_of_control_time - 60.0
    # Fig. 12: pitot held near the command, GPS speed rises against it after the fault
    gap = f.telemetry["v_gps"] - f.telemetry["v_pitot"]
    assert gap[late].mean() > gap[before].mean() + 15.0
    assert f.telemetry["time"][-1] == pytest.approx(f.loss_of_control_time)


def test_crash_ends_cleanly_at_loss_of_control(all_flights):
    f = all_flights["engine_failure"]
    assert f.loss_of_control_reason in ("stall", "ground impact")
    assert f.loss_of_control_time > f.scenario.fault.onset_s
    assert f.telemetry["time"][-1] == pytest.approx(f.loss_of_control_time)
    _assert_clean(f)


def test_nominal_flight_keeps_j_in_the_papers_band(all_flights):
    j = all_flights["fault_free_light"].truth["advance_ratio"]
    lo, hi = np.percentile(j, [5, 95])
    assert 0.9 <= lo and hi <= 1.1


def test_reproducible_from_seed():
    a, b = simulate_flight(SHORT), simulate_flight(SHORT)
    for k in a.telemetry:
        assert np.array_equal(a.telemetry[k], b.telemetry[k]), k
    c = simulate_flight(SHORT.with_overrides({"seed": 99}))
    assert not np.array_equal(a.telemetry["v_pitot"], c.telemetry["v_pitot"])


def test_step_loop_equals_simulate_flight_across_pickle_and_deepcopy():
    ref = simulate_flight(SHORT)
    sim = AircraftSim(SHORT)
    rows = [sim.sample]
    while not sim.done:
        rows.append(sim.step())
        if len(rows) == 200:
            sim = pickle.loads(pickle.dumps(sim))
        if len(rows) == 400:
            sim = copy.deepcopy(sim)
    for k in TELEMETRY_NAMES:
        assert np.array_equal(np.array([r[k] for r in rows]), ref.telemetry[k]), k
    for k in ("v_air_true", "wind_speed_true", "wind_dir_true", "fault_active"):
        assert np.array_equal(np.array([r[k] for r in rows]), ref.truth[k]), k
    assert sim.time == pytest.approx(60.0)


def test_a_done_sim_keeps_returning_its_last_sample_flagged():
    sim = AircraftSim(SHORT.with_overrides({"duration_s": 1.0}))
    while not sim.done:
        last = sim.step()
    again = sim.step()
    assert again["done"] and again["time"] == last["time"] == pytest.approx(1.0)
    assert again["v_pitot"] == last["v_pitot"]


def test_python_reference_backend_agrees_with_numba():
    pytest.importorskip("numba")
    sc = SHORT.with_overrides({"duration_s": 20.0})
    a = simulate_flight(sc.with_overrides({"flight.backend": "python"}))
    b = simulate_flight(sc.with_overrides({"flight.backend": "numba"}))
    assert a.info["backend"] == "python" and b.info["backend"] == "numba"
    np.testing.assert_allclose(a.truth["v_air_true"], b.truth["v_air_true"], atol=1e-6)
    np.testing.assert_allclose(a.truth["altitude"], b.truth["altitude"], atol=1e-6)


def test_fail_safe_mode_holds_a_fixed_throttle_and_saves_the_clogged_aircraft():
    clog = load_scenario(SCENARIOS_DIR / "pitot_clog.toml")
    onset = clog.fault.onset_s
    n = int(clog.flight.duration_s / clog.flight.sample_time_s)
    t = np.arange(1, n + 1) * clog.flight.sample_time_s
    enable = t < onset + 60.0  # the operator switches speed hold off 60 s after onset
    f = simulate_flight(clog, speed_hold_enable=enable)
    assert f.loss_of_control_time is None
    late = f.telemetry["time"] > onset + 120.0
    thr = f.telemetry["throttle"][late]
    assert np.ptp(thr) == 0.0
    assert f.truth["v_air_true"][late].mean() == pytest.approx(50.0, abs=3.0)
    assert np.all(f.truth["autopilot_mode"][late] == 0.0)


def test_csv_output(tmp_path):
    f = simulate_flight(SHORT.with_overrides({"duration_s": 5.0}))
    tel, tru = f.to_csv(tmp_path)
    header = tel.read_text().splitlines()[0].split(",")
    assert tuple(header) == TELEMETRY_NAMES
    data = np.loadtxt(tel, delimiter=",", skiprows=1)
    assert data.shape == (51, len(TELEMETRY_NAMES))
    assert tru.read_text().startswith("time,v_air_true,")
