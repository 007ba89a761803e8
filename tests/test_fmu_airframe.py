"""AirframeSim.fmu against the library's simulate_flight, and its FMI behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from airspeed_fdi.cosim.fmu import Fmu, FmuError
from airspeed_fdi.cosim.scenario import airframe_values
from airspeed_fdi.cosim.trace import simulate_trace
from airspeed_fdi.fmi.variables import airframe_io
from airspeed_fdi.plant.flight import simulate_flight
from airspeed_fdi.plant.scenario import SCENARIOS_DIR, load_scenario

N = 400
OUTPUTS = [v.name for v in airframe_io() if v.causality == "output"]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIOS_DIR / "fault_free.toml").with_overrides(
        {"flight.duration_s": 120.0, "fault.type": "pitot_step", "fault.onset_s": 20.0,
         "fault.magnitude": 6.0, "flight.seed": 11})


def _drive(fmu_path, scenario, hold: bool) -> dict[str, np.ndarray]:
    inputs = {"time": 0.1 * np.arange(N), "speed_hold_enable": np.full(N, hold)}
    return simulate_trace(fmu_path, inputs, airframe_values(scenario))


@pytest.mark.parametrize("hold", [True, False])
def test_fmu_reproduces_simulate_flight_exactly(airframe_fmu, scenario, hold):
    out = _drive(airframe_fmu, scenario, hold)
    flight = simulate_flight(scenario, speed_hold_enable=hold)
    tables = {**flight.truth, **flight.telemetry}
    for name in OUTPUTS:
        if name == "loss_of_control":
            assert not out[name].any()
            continue
        assert np.array_equal(out[name], np.asarray(tables[name])[:N + 1]), name
    assert out["fault_active"][201:].all() and not out["fault_active"][:200].any()
    if not hold:  # fail-safe: fixed throttle, no airspeed feedback
        assert np.ptp(out["throttle"][1:]) == 0.0


def test_fmu_refuses_a_step_other_than_the_sample_time(airframe_fmu):
    with Fmu(airframe_fmu) as fmu:
        fmu.initialize()
        with pytest.raises(FmuError, match=r"communication step 0.05 s: AirframeSim advances "
                                           r"one telemetry sample per step"):
            fmu.do_step(0.0, 0.05)


@pytest.mark.parametrize("values, message", [
    ({"fault.type": 42}, r"fault.type: 42 is not one of 0=none, 1=pitot_step"),
    ({"fault.type": 1, "fault.onset_s": 900.0}, r"\[fault\] onset_s: 900.0 s is beyond"),
    ({"wind.speed": 55.0}, r"\[wind\] speed: must be <= 40"),
    ({"aircraft": "cessna"}, r"models/cessna.toml: file not found"),
])
def test_fmu_refuses_invalid_parameters_naming_them(airframe_fmu, values, message):
    with Fmu(airframe_fmu) as fmu:
        fmu.instantiate()
        fmu.setup_experiment(0.0)
        fmu.set(values)
        fmu.enter_initialization_mode()
        with pytest.raises(FmuError, match=message):
            fmu.exit_initialization_mode()


def test_fmu_state_rollback_replays_identically(airframe_fmu, scenario):
    with Fmu(airframe_fmu) as fmu:
        fmu.initialize(airframe_values(scenario))
        read, step = fmu.reader(OUTPUTS), fmu.stepper()
        for k in range(150):
            step(0.1 * k, 0.1)
        state = fmu.get_state()
        first = []
        for k in range(150, 300):
            step(0.1 * k, 0.1)
            first.append(read())
        fmu.set_state(fmu.deserialize_state(fmu.serialize_state(state)))
        again = []
        for k in range(150, 300):
            step(0.1 * k, 0.1)
            again.append(read())
    assert again == first
