"""AirspeedDiagnoser: the slave class against the library, then the built FMU through fmpy.

Slave tier: the class in fmu_src/ called directly gives the library's records exactly.
Integration tier: the built .fmu (session fixture) through fmpy gives them exactly too, and
its FMU state, instances, reset and error paths behave as FMI 2.0 asks.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.cosim.fmu import Fmu, FmuError
from airspeed_fdi.cosim.trace import simulate_trace
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.synthetic import synthetic_flight

#: the FMU's start values: the calibrated Banshee configuration (build_fmu.py --config default)
SHIPPED = DiagnoserConfig.from_toml(Path(__file__).resolve().parents[1] / "models"
                                    / "diagnoser_banshee.toml")

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1


def _slave_module():
    sys.path.insert(0, str(ROOT / "fmu_src"))
    try:
        import airspeed_diagnoser_slave
    finally:
        sys.path.remove(str(ROOT / "fmu_src"))
    return airspeed_diagnoser_slave


@pytest.fixture(scope="module")
def trace() -> dict[str, np.ndarray]:
    """270 s with an 8 m/s pitot step at 170 s (20 s after settle_time, so that v2's
    persistent jump has its reference window): alarm, isolation, latches all exercised."""
    return synthetic_flight(duration=270, fault="step", onset=170, magnitude=8.0, seed=4)


@pytest.fixture(scope="module")
def library(trace: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return Diagnoser(SHIPPED).run(trace, dt=DT)


def _inputs(trace: dict[str, np.ndarray], n: int | None = None) -> dict[str, np.ndarray]:
    return {k: np.asarray(trace[k])[:n] for k in ("time", *INPUT_NAMES)}


def _assert_records_equal(fmu_out: dict[str, np.ndarray], lib: dict[str, np.ndarray],
                          n: int | None = None) -> None:
    for name in OUTPUT_NAMES:
        got, want = fmu_out[name][1:], lib[name][:n]
        assert np.array_equal(got, want), f"{name}: first difference at sample " \
            f"{int(np.flatnonzero(got != want)[0])}"


# ---------------------------------------------------------------- slave tier (no FMI)
def _slave_class():
    return _slave_module().AirspeedDiagnoser


def test_slave_class_equals_library_exactly(trace):
    library_default = Diagnoser(DiagnoserConfig()).run(trace, dt=DT)
    slave = _slave_class()(instance_name="direct")
    slave.exit_initialization_mode()
    assert slave.failure is None
    for k in range(len(trace["time"])):
        for name in INPUT_NAMES:
            setattr(slave, name, trace[name][k])
        assert slave.do_step(k * DT, DT)
        for name in OUTPUT_NAMES:  # outside an FMU the slave starts at the library default
            assert getattr(slave, name) == library_default[name][k], (name, k)


def test_slave_registers_every_config_field_with_its_default():
    slave = _slave_class()(instance_name="params")
    by_name = {v.name: v for v in slave.vars.values()}
    for f in dataclasses.fields(DiagnoserConfig):
        assert f.name in by_name, f.name
        assert by_name[f.name].causality.name == "parameter"
        assert getattr(slave, f.name) == f.default


def test_slave_refuses_a_bad_parameter_and_names_it():
    slave = _slave_class()(instance_name="bad")
    slave.glrt_window = 2
    slave.exit_initialization_mode()
    assert slave.failure is not None and "glrt_window" in slave.failure
    assert slave.do_step(0.0, DT) is False
    assert any("glrt_window" in m.msg and m.status.name == "error" for m in slave.log_queue)


def test_slave_refuses_a_value_reference_of_the_wrong_type():
    slave = _slave_class()(instance_name="types")
    vr_gps_valid = next(vr for vr, v in slave.vars.items() if v.name == "gps_valid")
    assert slave.get_real([vr_gps_valid]) == [0.0]  # logged, not raised into pythonfmu
    assert "fmi2GetReal" in slave.failure
    assert slave.do_step(0.0, DT) is False


# ---------------------------------------------------------------- built FMU through fmpy
def test_fmu_equals_library_exactly(diagnoser_fmu, trace, library):
    out = simulate_trace(diagnoser_fmu, _inputs(trace))
    assert out["time"].size == trace["time"].size + 1
    assert np.allclose(out["time"][1:], trace["time"] + DT, rtol=0, atol=1e-9)
    _assert_records_equal(out, library)
    assert library["alarm"].any() and set(library["fault_code"].tolist()) >= {0, 1}


def test_fmu_parameter_changes_the_diagnosis_as_in_the_library(diagnoser_fmu, trace):
    config = SHIPPED.replace(gamma1=1500.0, observer_gain=0.8, alarm_rule="paper")
    lib = Diagnoser(config).run(trace, dt=DT)
    out = simulate_trace(diagnoser_fmu, _inputs(trace),
                         parameters={"gamma1": 1500.0, "observer_gain": 0.8,
                                     "alarm_rule": "paper"})
    _assert_records_equal(out, lib)
    default = Diagnoser(SHIPPED).run(trace, dt=DT)
    assert not np.array_equal(lib["r2"], default["r2"])


@pytest.mark.parametrize("name, value, message", [
    ("mass", -70.0, r"mass: must be > 0"),
    ("hold_fraction", 1.5, r"hold_fraction: must be <= 1"),
    ("alarm_rule", "majority", r"alarm_rule: 'majority' is not one of"),
])
def test_fmu_refuses_invalid_parameters_at_initialisation(diagnoser_fmu, name, value,
                                                          message):
    with Fmu(diagnoser_fmu) as fmu:
        fmu.instantiate()
        fmu.setup_experiment(0.0)
        fmu.set({name: value})
        fmu.enter_initialization_mode()
        with pytest.raises(FmuError, match=message) as info:
            fmu.exit_initialization_mode()
        assert info.value.call == "fmi2ExitInitializationMode"
        with pytest.raises(FmuError, match="refused"):  # and it will not step
            fmu.do_step(0.0, DT)


def test_fmu_state_rollback_replays_identically(diagnoser_fmu, trace):
    """get state at the fault onset, run on, restore, replay: identical outputs, also from
    a serialised state in a second instance."""
    n0, n1 = 1600, 1900  # onset at 170 s: the window spans hold, alarm and isolation
    cols = {k: trace[k] for k in INPUT_NAMES}
    with Fmu(diagnoser_fmu, "a") as a, Fmu(diagnoser_fmu, "b") as b:
        a.initialize()
        b.initialize()
        write, read, step = a.writer(list(INPUT_NAMES)), a.reader(list(OUTPUT_NAMES)), \
            a.stepper()

        def run(lo, hi, w=write, r=read, s=step):
            rows = []
            for k in range(lo, hi):
                w([cols[n][k] for n in INPUT_NAMES])
                s(k * DT, DT)
                rows.append(r())
            return rows

        run(0, n0)
        state = a.get_state()
        blob = a.serialize_state(state)
        first = run(n0, n1)
        a.set_state(state)
        assert run(n0, n1) == first
        a.set_state(state)  # a saved state can be restored again
        assert run(n0, n1) == first
        a.free_state(state)
        b.set_state(b.deserialize_state(blob))
        assert run(n0, n1, b.writer(list(INPUT_NAMES)), b.reader(list(OUTPUT_NAMES)),
                   b.stepper()) == first
    alarm = OUTPUT_NAMES.index("alarm")
    assert not first[0][alarm] and first[-1][alarm]  # the window did cross the alarm


def test_two_instances_are_independent(diagnoser_fmu, trace):
    other = synthetic_flight(duration=120, fault="none", seed=9)
    n = other["time"].size
    lib_a = Diagnoser(SHIPPED).run(_inputs(trace, n), dt=DT)
    lib_b = Diagnoser(SHIPPED.replace(gamma2=50.0)).run(other, dt=DT)
    with Fmu(diagnoser_fmu, "a") as a, Fmu(diagnoser_fmu, "b") as b:
        a.initialize()
        b.initialize({"gamma2": 50.0})
        wa, ra, sa = a.writer(list(INPUT_NAMES)), a.reader(list(OUTPUT_NAMES)), a.stepper()
        wb, rb, sb = b.writer(list(INPUT_NAMES)), b.reader(list(OUTPUT_NAMES)), b.stepper()
        rows_a, rows_b = [], []
        for k in range(n):  # interleaved calls
            wa([trace[name][k] for name in INPUT_NAMES])
            wb([other[name][k] for name in INPUT_NAMES])
            sb(k * DT, DT)
            sa(k * DT, DT)
            rows_a.append(ra())
            rows_b.append(rb())
    for j, name in enumerate(OUTPUT_NAMES):
        assert [r[j] for r in rows_a] == lib_a[name].tolist(), name
        assert [r[j] for r in rows_b] == lib_b[name].tolist(), name


def test_reset_returns_to_the_instantiated_state(diagnoser_fmu, trace, library):
    n = 600
    with Fmu(diagnoser_fmu) as fmu:
        fmu.initialize({"gamma1": 10.0})
        write, step = fmu.writer(list(INPUT_NAMES)), fmu.stepper()
        for k in range(n):
            write([trace[name][k] for name in INPUT_NAMES])
            step(k * DT, DT)
        fmu.reset()
        assert fmu.get(["gamma1", "r1", "g1", "alarm"]) == {
            "gamma1": SHIPPED.gamma1, "r1": 0.0,
            "g1": 0.0 if SHIPPED.detection == "v2" else 1.0, "alarm": False}
        fmu.setup_experiment(0.0)
        fmu.enter_initialization_mode()
        fmu.exit_initialization_mode()
        read = fmu.reader(list(OUTPUT_NAMES))
        rows = []
        for k in range(n):
            write([trace[name][k] for name in INPUT_NAMES])
            step(k * DT, DT)
            rows.append(read())
    for j, name in enumerate(OUTPUT_NAMES):
        assert [r[j] for r in rows] == library[name][:n].tolist(), name


def test_exception_in_a_step_is_an_fmi_error_with_the_python_message(diagnoser_fmu, trace):
    """doStep with h = 0: refused with fmi2Error and the message; the instance stays usable
    (the next valid step proceeds) and frees cleanly."""
    with Fmu(diagnoser_fmu) as fmu:
        fmu.initialize()
        fmu.set({n: trace[n][0] for n in INPUT_NAMES})
        state = fmu.get_state()
        with pytest.raises(FmuError, match=r"(?s)error.*refused: the communication step "
                                           r"must be a positive number") as info:
            fmu.do_step(0.0, 0.0)
        assert info.value.status == 3
        fmu.do_step(0.0, DT)  # one refused step does not poison the next valid one
        fmu.set_state(state)
        fmu.do_step(0.0, DT)
        assert fmu.get(["input_ok"]) == {"input_ok": True}


def test_nan_input_is_flagged_not_fatal(diagnoser_fmu, trace):
    inputs = _inputs(trace, 200)
    inputs["v_pitot"] = inputs["v_pitot"].copy()
    inputs["v_pitot"][100] = math.nan
    out = simulate_trace(diagnoser_fmu, inputs, outputs=["input_ok", "r1"])
    assert out["input_ok"][1:].tolist() == [k != 100 for k in range(200)]
    assert np.all(np.isfinite(out["r1"]))
