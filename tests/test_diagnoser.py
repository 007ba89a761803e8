"""The whole Diagnoser: record contract, detection on synthetic faults, bad input, state."""

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.diagnoser import inputs_ok, residual_r3
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.synthetic import pitot_fault, synthetic_flight

# Thresholds ten times the largest statistic of three fault-free synthetic flight hours
# (seeds 21-23): a wide margin, so that no test here can flap on a false alarm.  The
# synthetic noise is white, so its fitted prewhitening coefficients are zero.
WHITE = dict(r1_ar1=0.0, r1_ar2=0.0, r2_ar1=0.0, r2_ar2=0.0, r3_ar1=0.0, r3_ar2=0.0)
CALIBRATED = DiagnoserConfig(gamma1=1e8, gamma2=2e9, gamma3=1e30, **WHITE)
ONSET = 400.0


def _run(config=CALIBRATED, **kw):
    trace = synthetic_flight(duration=kw.pop("duration", 700.0), onset=ONSET, **kw)
    return trace, Diagnoser(config).run(trace, dt=0.1)


def test_record_has_exactly_the_contract_names_and_types():
    rec = Diagnoser().step(50.0, 52.0, 0.3, 0.05, 80.0, 0.04, 500.0, True, 0.1)
    assert tuple(rec) == OUTPUT_NAMES
    assert isinstance(rec["alarm"], bool) and isinstance(rec["fault_code"], int)
    assert rec["input_ok"] is True
    assert all(math.isfinite(v) for v in rec.values())


def test_run_equals_step_loop():
    trace = synthetic_flight(duration=60.0, seed=4)
    out = Diagnoser(CALIBRATED).run(trace, dt=0.1)
    d = Diagnoser(CALIBRATED)
    recs = [d.step(*(trace[n][i] for n in INPUT_NAMES), 0.1) for i in range(600)]
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(out[name], [r[name] for r in recs], err_msg=name)
    assert out["time"][0] == pytest.approx(0.1)


def test_r3_is_the_difference_of_38():
    assert residual_r3(51.0, 49.5) == pytest.approx(1.5)
    _, out = _run(duration=200.0)
    np.testing.assert_allclose(out["r3"], out["v_gps2air"] - out["v_thrust"], atol=1e-12)


def test_fault_free_flight_settles_without_alarm_and_finds_the_wind():
    trace, out = _run(seed=5, duration=1200.0)
    assert not out["alarm"].any()
    assert out["wind_speed"][-1] == pytest.approx(6.8, abs=1.0)
    wind_dir_err = np.angle(np.exp(1j * (out["wind_dir"][-1] - math.radians(80.0))))
    assert abs(wind_dir_err) < math.radians(15.0)
    settled = out["time"] > 300.0
    assert abs(out["r1"][settled].mean()) < 0.1
    assert 0.4 < out["r2"][settled].std() < 0.8


@pytest.mark.parametrize("magnitude", [8.0, -8.0])
def test_pitot_step_is_detected_fast_and_isolated(magnitude):
    _, out = _run(fault="step", magnitude=magnitude, seed=1)
    t, alarm = out["time"], out["alarm"]
    assert not alarm[t < ONSET].any()
    first = t[np.argmax(alarm)]
    assert ONSET < first < ONSET + 5.0
    assert out["fault_code"][np.argmax(alarm)] == 1
    # each residual's own decision is exposed: g_i >= gamma_i
    np.testing.assert_array_equal(out["d1"], out["g1"] >= CALIBRATED.gamma1)
    assert out["d1"][t > first].any() and out["d2"][t > first].any()
    assert not out["d1"][t < ONSET].any()
    # latched while the fault persists, estimators on hold
    assert alarm[t > first].all() and out["adaptation_hold"][t > first].all()


def test_estimators_are_held_after_detection():
    _, out = _run(fault="step", magnitude=8.0, seed=1)
    after = out["alarm"]
    wind = out["wind_speed"][after]
    assert np.ptp(wind) == 0.0 and np.ptp(out["theta_uu"][after]) == 0.0


def test_pitot_ramp_is_detected():
    _, out = _run(fault="ramp", magnitude=8.0, rate=0.5, seed=2)
    t, alarm = out["time"], out["alarm"]
    assert alarm.any() and not alarm[t < ONSET].any()
    assert t[np.argmax(alarm)] < ONSET + 30.0


def test_return_to_normal_after_a_temporary_fault():
    trace = synthetic_flight(duration=900.0, onset=ONSET, fault="step", magnitude=8.0, seed=3)
    f = pitot_fault(trace["time"], "step", ONSET, 8.0) * (trace["time"] < ONSET + 60.0)
    trace["v_pitot"] = trace["v_pitot"] - pitot_fault(trace["time"], "step", ONSET, 8.0) + f
    out = Diagnoser(CALIBRATED).run(trace, dt=0.1)
    t = out["time"]
    assert out["alarm"][(t > ONSET + 5) & (t < ONSET + 60)].all()
    restored = t[np.argmax(out["normal_restored"])]
    assert out["normal_restored"].any()
    assert ONSET + 60.0 + CALIBRATED.reset_confirm_time <= restored < ONSET + 120.0
    assert not out["alarm"][t > restored].any()


def test_fast_zero_crossing_while_the_fault_persists_keeps_the_alarm():
    """Section IX-A: the pitot reading swings through the true value (a manoeuvre at the
    envelope boundary) while the fault persists: R crosses zero fast, R4 > 1 keeps the alarm."""
    trace = synthetic_flight(duration=700.0, onset=ONSET, fault="step", magnitude=8.0, seed=1)
    t = trace["time"]
    swing = (t > ONSET + 30.0) & (t < ONSET + 60.0)
    trace["v_pitot"][swing] += -8.0 + 12.0 * np.sin(2 * math.pi * (t[swing] - ONSET) / 3.0)
    out = Diagnoser(CALIBRATED).run(trace, dt=0.1)
    crossings = np.sum(np.diff(np.sign(out["r1"][swing])) != 0)
    assert crossings >= 10
    assert out["alarm"][t > ONSET + 5.0].all()
    assert not out["normal_restored"].any()


@pytest.mark.parametrize("field, bad", [
    ("v_pitot", float("nan")), ("v_gps", float("inf")), ("v_pitot", -3.0), ("n_prop", -1.0),
    ("theta", 2.0), ("alpha", -1e9), ("h_p", 1e7), ("psi_gps", float("-inf")),
    ("n_prop", 1e300),
])
def test_bad_sample_is_flagged_and_changes_no_state(field, bad):
    trace = synthetic_flight(duration=200.0, seed=6)
    d = Diagnoser(CALIBRATED)
    d.run({k: v[:1000] for k, v in trace.items()}, dt=0.1)
    before = pickle.dumps((d.ekf, d.observer, d.glrts, d.logic))
    sample = {n: trace[n][1000] for n in INPUT_NAMES}
    sample[field] = bad
    rec = d.step(**sample, dt=0.1)
    assert rec["input_ok"] is False and all(math.isfinite(v) for v in rec.values())
    assert pickle.dumps((d.ekf, d.observer, d.glrts, d.logic)) == before
    good = d.step(*(trace[n][1001] for n in INPUT_NAMES), 0.1)
    assert good["input_ok"] is True


def test_inputs_ok_limits():
    base = dict(v_pitot=50.0, v_gps=50.0, psi_gps=0.0, theta=0.0, n_prop=80.0, alpha=0.0,
                h_p=100.0, v_max=150.0, n_max=150.0)
    assert inputs_ok(**base)
    assert not inputs_ok(**{**base, "theta": math.pi / 2 + 1e-9})
    assert not inputs_ok(**{**base, "v_gps": 151.0})


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan")])
def test_bad_dt_raises_naming_dt(dt):
    with pytest.raises(ValueError, match="dt: "):
        Diagnoser().step(50.0, 50.0, 0.0, 0.0, 80.0, 0.0, 100.0, True, dt)


def test_missing_signal_and_length_mismatch_are_named():
    trace = synthetic_flight(duration=10.0)
    del trace["n_prop"]
    with pytest.raises(ValueError, match="'n_prop' is missing"):
        Diagnoser().run(trace, dt=0.1)
    trace = synthetic_flight(duration=10.0)
    trace["v_gps"] = trace["v_gps"][:-1]
    with pytest.raises(ValueError, match="different lengths"):
        Diagnoser().run(trace, dt=0.1)


def test_gps_invalid_keeps_r1_detector_and_wind():
    trace = synthetic_flight(duration=400.0, seed=7)
    trace["gps_valid"][2000:2300] = False
    out = Diagnoser(CALIBRATED).run(trace, dt=0.1)
    gap = slice(2001, 2300)
    assert np.all(out["r1"][gap] == 0.0) and np.ptp(out["g1"][gap]) == 0.0
    assert np.ptp(out["wind_speed"][gap]) == 0.0
    assert not out["alarm"].any()


def test_pickle_and_deepcopy_resume_identically():
    trace = synthetic_flight(duration=500.0, fault="step", magnitude=8.0, onset=300.0, seed=8)
    first = {k: v[:2900] for k, v in trace.items()}
    rest = {k: v[2900:] for k, v in trace.items()}
    d = Diagnoser(CALIBRATED)
    d.run(first, dt=0.1)
    clone, copied = pickle.loads(pickle.dumps(d)), copy.deepcopy(d)
    expected = d.run(rest, dt=0.1)
    for other in (clone, copied):
        got = other.run(rest, dt=0.1)
        for name in OUTPUT_NAMES:
            np.testing.assert_array_equal(got[name], expected[name], err_msg=name)


def test_reset_restarts_the_flight():
    trace = synthetic_flight(duration=300.0, seed=9)
    d = Diagnoser(CALIBRATED)
    a = d.run(trace, dt=0.1)
    d.reset()
    b = d.run(trace, dt=0.1)
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_paper_scheme_without_gates_still_runs():
    cfg = CALIBRATED.replace(ekf_gate=0.0, observer_gate=0.0)
    _, out = _run(cfg, fault="step", magnitude=8.0, seed=1)
    assert out["alarm"].any()


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(finite, finite, finite, finite, finite, finite, finite, st.booleans()),
                min_size=1, max_size=40))
def test_hostile_streams_never_raise_and_outputs_stay_finite(rows):
    trace = synthetic_flight(duration=170.0, seed=10)
    d = Diagnoser(CALIBRATED.replace(settle_time=0.0))
    d.run(trace, dt=0.1)
    for row in rows:
        rec = d.step(*row, dt=0.1)
        assert all(math.isfinite(v) for v in rec.values())
    rec = d.step(*(trace[n][-1] for n in INPUT_NAMES), 0.1)
    assert rec["input_ok"] and all(math.isfinite(v) for v in rec.values())


def test_first_sample_without_gps_gives_finite_outputs():
    rec = Diagnoser().step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0.1)
    assert rec["input_ok"] and all(math.isfinite(v) for v in rec.values())
    assert rec["r3"] == 0.0
