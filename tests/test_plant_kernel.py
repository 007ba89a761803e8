"""The whole-flight compiled kernel gives the step loop's flights bit for bit.

simulate_flight (one compiled loop) against simulate_flight_steps (AircraftSim.step per
sample, the reference and what the AirframeSim FMU runs) on scenarios that exercise every
code path of the kernel: turbulence with patches and a wind profile, gusts across block
boundaries, GPS outages, every fault family (spikes draw from the fault generator),
loss of control (roll limit cycle, stall), the fail-safe mode switched mid-flight, other
sample and internal rates, other seeds. Tolerance: none (array_equal).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.plant import load_scenario
from airspeed_fdi.plant.flight import simulate_flight, simulate_flight_steps
from airspeed_fdi.plant.scenario import SCENARIOS_DIR

numba = pytest.importorskip("numba")
kernel = pytest.importorskip("airspeed_fdi.plant.kernel")


def _scenario(name: str, duration: float, **overrides):
    sc = load_scenario(SCENARIOS_DIR / f"{name}.toml")
    return sc.with_overrides({"duration_s": duration, **overrides})


CASES = {
    "fault_free_patches_profile": _scenario("fault_free", 130.0),
    "light_seed7_gusts_outages": _scenario(
        "fault_free_light", 125.0, seed=7, **{"wind.gust_rate_per_hour": 300.0,
                                             "sensors.gps_outage_per_hour": 120.0,
                                             "sensors.gps_outage_s": 2.0}),
    "calm_explicit_gusts_100hz": _scenario(
        "fault_free_calm", 70.0, **{"wind.gusts": [
            {"time_s": 57.0, "amplitude": 4.0, "duration_s": 6.0, "direction": 1.0,
             "vertical": 1.5}], "flight.internal_rate_hz": 100.0}),
    "spikes": _scenario("pitot_spikes", 90.0, **{"fault.onset_s": 20.0,
                                                 "fault.probability": 0.05}),
    "step_20hz": _scenario("pitot_step", 80.0, **{"fault.onset_s": 30.0,
                                                  "flight.sample_time_s": 0.05,
                                                  "flight.internal_rate_hz": 60.0}),
    "ramp": _scenario("pitot_ramp", 80.0, **{"fault.onset_s": 20.0}),
    "icing": _scenario("icing_recovery", 90.0, **{"fault.onset_s": 10.0,
                                                  "fault.duration_s": 30.0,
                                                  "fault.recovery_s": 20.0}),
    "gps_bias": _scenario("gps_bias", 70.0, **{"fault.onset_s": 20.0}),
    "gps_course": _scenario("gps_course", 70.0, **{"fault.onset_s": 20.0}),
    "thrust_loss": _scenario("thrust_loss", 70.0, **{"fault.onset_s": 20.0}),
    "prop_damage": _scenario("prop_damage", 70.0, **{"fault.onset_s": 20.0}),
    "engine_failure_stall": _scenario("engine_failure", 200.0, **{"fault.onset_s": 30.0}),
    "clog_roll_limit_cycle": _scenario("pitot_clog", 520.0, **{"fault.onset_s": 60.0}),
}


def _assert_same(a, b) -> None:
    assert (a.loss_of_control_time, a.loss_of_control_reason) == \
        (b.loss_of_control_time, b.loss_of_control_reason)
    for table in ("telemetry", "truth"):
        ta, tb = getattr(a, table), getattr(b, table)
        assert tuple(ta) == tuple(tb)
        for k in tb:
            assert ta[k].dtype == tb[k].dtype, k
            assert np.array_equal(ta[k], tb[k]), (table, k)


@pytest.mark.parametrize("name", list(CASES))
def test_kernel_equals_step_loop_bit_for_bit(name):
    sc = CASES[name]
    a, b = simulate_flight(sc), simulate_flight_steps(sc)
    assert a.info["engine"] == "compiled" and b.info["engine"] == "steps"
    assert a.info["samples"] == b.info["samples"] == len(b.telemetry["time"])
    _assert_same(a, b)


def test_loss_of_control_cases_do_lose_control():
    lost = {n: simulate_flight(CASES[n]).loss_of_control_reason
            for n in ("engine_failure_stall", "clog_roll_limit_cycle")}
    assert lost["clog_roll_limit_cycle"] == "roll limit cycle"
    assert lost["engine_failure_stall"] in ("stall", "ground impact")


def test_kernel_equals_step_loop_with_fail_safe_switched_mid_flight():
    sc = CASES["clog_roll_limit_cycle"]
    n = int(round(sc.flight.duration_s / sc.flight.sample_time_s))
    enable = np.arange(1, n + 1) * sc.flight.sample_time_s < 150.0
    enable[400:420] = True  # a short return to speed hold before the switch
    a = simulate_flight(sc, speed_hold_enable=enable)
    _assert_same(a, simulate_flight_steps(sc, speed_hold_enable=enable))
    assert a.loss_of_control_time is None
    _assert_same(simulate_flight(sc, speed_hold_enable=False),
                 simulate_flight_steps(sc, speed_hold_enable=False))
    short = enable[:100]  # shorter than the flight: the rest holds speed
    _assert_same(simulate_flight(sc, speed_hold_enable=short),
                 simulate_flight_steps(sc, speed_hold_enable=short))


def test_python_backend_runs_the_step_loop():
    sc = CASES["fault_free_patches_profile"].with_overrides({"duration_s": 5.0,
                                                            "flight.backend": "python"})
    f = simulate_flight(sc)
    assert f.info["engine"] == "steps" and f.info["backend"] == "python"


def test_py_hypot_is_cpythons_math_hypot():
    rng = np.random.default_rng(11)
    xs = np.concatenate([rng.normal(0.0, s, 20000) for s in (1e-3, 1.0, 50.0, 1e6)])
    ys = np.concatenate([rng.normal(0.0, s, 20000) for s in (1.0, 50.0, 1e-3, 1e-6)])
    special = [(0.0, 0.0), (0.0, -3.0), (3.0, 4.0), (1e-310, 2e-310), (1e300, 1e300),
               (math.inf, 1.0), (1.0, -math.inf)]
    for x, y in [*zip(xs.tolist(), ys.tolist(), strict=True), *special]:
        assert kernel.py_hypot(x, y) == math.hypot(x, y), (x, y)
    assert math.isnan(kernel.py_hypot(math.nan, 1.0))


def test_config_array_names_every_entry_once():
    assert len(set(kernel.CFG_KEYS)) == len(kernel.CFG_KEYS)
    assert len(set(kernel.OUT_KEYS)) == len(kernel.OUT_KEYS)
    from airspeed_fdi.plant.conditions import DISTURBANCE_TRUTH_KEYS
    from airspeed_fdi.plant.flight import TELEMETRY_KEYS, TRUTH_KEYS

    # the disturbance truth is read from the kernel's inputs, not computed in the kernel
    assert set(kernel.OUT_KEYS) | set(DISTURBANCE_TRUTH_KEYS) == \
        set(TELEMETRY_KEYS) | set(TRUTH_KEYS)
    assert not set(kernel.OUT_KEYS) & set(DISTURBANCE_TRUTH_KEYS)


@pytest.mark.parametrize("name", ["spikes", "clog_roll_limit_cycle", "engine_failure_stall",
                                  "light_seed7_gusts_outages", "step_20hz"])
def test_compiled_step_equals_the_flight_across_pickle_and_deepcopy(name):
    import copy
    import pickle

    from airspeed_fdi.plant.compiled_sim import CompiledAircraftSim

    sc = CASES[name]
    n = int(round(sc.flight.duration_s / sc.flight.sample_time_s))
    enable = np.ones(n, bool)
    enable[300:900] = False  # the fail-safe mode for a minute
    ref = simulate_flight(sc, speed_hold_enable=enable)
    sim = CompiledAircraftSim(sc)
    rows = [sim.sample]
    for i in range(n):
        if sim.done:
            break
        s = sim.step(bool(enable[i]))
        if s["done"] and sim.loss_of_control_reason == "non-finite state":
            break
        rows.append(s)
        if len(rows) == 250:
            sim = pickle.loads(pickle.dumps(sim))
        if len(rows) == 650:  # across a noise/turbulence block boundary
            sim = copy.deepcopy(sim)
    assert (sim.loss_of_control_time, sim.loss_of_control_reason) == \
        (ref.loss_of_control_time, ref.loss_of_control_reason)
    for table in (ref.telemetry, ref.truth):
        for k, arr in table.items():
            got = np.array([r[k] for r in rows])
            assert got.dtype == arr.dtype and np.array_equal(got, arr), k
    again = sim.step()
    assert again["done"] is True and again["time"] == rows[-1]["time"]


@pytest.mark.parametrize("name", ["spikes", "engine_failure_stall", "step_20hz"])
def test_advance_sample_builds_the_same_samples_on_use(name):
    """advance_sample (what the AirframeSim FMU steps) with the sample read only now and
    then (also after a pickle and across noise/turbulence blocks, which replace the arrays
    the truth is read from): every sample read, and sample_values of every step, equal the
    flight's; a finished flight keeps the last sample."""
    import pickle

    from airspeed_fdi.plant.compiled_sim import CompiledAircraftSim

    sc = CASES[name]
    n = int(round(sc.flight.duration_s / sc.flight.sample_time_s))
    ref = simulate_flight(sc)
    sim = CompiledAircraftSim(sc)
    keys = CompiledAircraftSim.SAMPLE_VALUE_KEYS
    columns = {**ref.telemetry, **ref.truth}
    measured = 0
    for i in range(n):
        if not sim.advance_sample(True):
            break
        measured += 1
        values = sim.sample_values()
        assert values == [float(columns[k][measured]) for k in keys]
        if i % 97 == 0:  # unpickled with the sample not built yet
            sim = pickle.loads(pickle.dumps(sim))
        if i % 131 == 0 or sim.done:
            sample = sim.sample
            for k, arr in columns.items():
                assert sample[k] == arr[measured], (i, k)
            assert sample["done"] is sim.done
    assert measured + 1 == ref.telemetry["time"].size
    assert not sim.advance_sample(True) and sim.done
    last = sim.step()
    assert last["done"] is True and last["time"] == ref.telemetry["time"][-1]


def test_compiled_step_needs_the_numba_backend():
    from airspeed_fdi.plant.compiled_sim import CompiledAircraftSim

    sc = CASES["gps_bias"].with_overrides({"flight.backend": "python"})
    with pytest.raises(ValueError, match=r"\[flight\] backend: CompiledAircraftSim needs"):
        CompiledAircraftSim(sc)


def _plus_one(x):
    return x + 1


def test_keyed_jit_names_the_cache_entry_after_the_dependencies(tmp_path):
    import types

    dep = tmp_path / "dependency.py"
    mod = types.ModuleType("dependency")
    mod.__file__ = str(dep)
    dep.write_text("X = 1\n")
    a = kernel.keyed_jit(_plus_one, (mod,))
    same = kernel.keyed_jit(_plus_one, (mod,))
    dep.write_text("X = 2\n")
    b = kernel.keyed_jit(_plus_one, (mod,))
    assert a.py_func.__qualname__ == same.py_func.__qualname__
    assert a.py_func.__qualname__ != b.py_func.__qualname__  # an edit: a new cache entry
    assert a(1) == b(1) == 2
