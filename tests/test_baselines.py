"""The autopilot baselines against their documented behaviour on constructed innovations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspeed_fdi.campaign.baselines import (
    ArduPilotHealth,
    ArduPilotParams,
    NEWindEstimator,
    PX4Params,
    PX4Validator,
    run_baselines,
)

DT = 0.1


def _px4_fail_time(innovations: np.ndarray, params: PX4Params | None = None) -> float | None:
    v = PX4Validator(params)
    for i, x in enumerate(innovations):
        if v.update(float(x), DT):
            return (i + 1) * DT
    return None


def test_px4_constant_innovation_fails_after_integral_plus_stop_delay():
    # |innov| = 10 m/s: excess 5 m/s reaches ASPD_FS_INTEG = 10 m after 2 s, then the
    # check must not pass for ASPD_FS_T_STOP = 1 s more.
    p = PX4Params()
    t_fail = _px4_fail_time(np.full(100, 10.0))
    t_integ = p.fs_integ_m / (10.0 - p.fs_innov_m_s)
    assert t_fail == pytest.approx(t_integ + p.fs_t_stop_s, abs=2 * DT + 1e-9)


def test_px4_negative_innovation_counts_by_magnitude():
    assert _px4_fail_time(np.full(100, -10.0)) == _px4_fail_time(np.full(100, 10.0))


def test_px4_below_threshold_never_fails():
    assert _px4_fail_time(np.full(2000, 4.99)) is None


def test_px4_integrator_resets_on_a_passing_sample():
    # 1.5 s at 10 m/s (7.5 m integrated), one good sample, repeated: never reaches 10 m.
    block = np.concatenate([np.full(15, 10.0), [0.0]])
    assert _px4_fail_time(np.tile(block, 50)) is None
    v = PX4Validator()
    for x in np.full(15, 10.0):
        v.update(float(x), DT)
    assert v.integ_m == pytest.approx(15 * DT * 5.0)
    v.update(0.0, DT)
    assert v.integ_m == 0.0


def test_px4_never_reenables_by_default_and_does_with_t_start():
    seq = np.concatenate([np.full(50, 10.0), np.zeros(200)])
    v = PX4Validator()
    flags = [v.update(float(x), DT) for x in seq]
    assert flags[-1] is True
    v = PX4Validator(PX4Params(fs_t_start_s=5.0))
    flags = np.array([v.update(float(x), DT) for x in seq])
    assert flags.any() and not flags[-1]
    back = np.flatnonzero(flags)[-1] + 1  # first sample re-enabled
    assert (back - 50) * DT == pytest.approx(5.0, abs=2 * DT)


def _ap_disable_time(ratio: float, params: ArduPilotParams | None = None) -> float | None:
    h = ArduPilotHealth(params)
    for i in range(2000):
        if h.update(ratio, 1.0, DT):  # innov_var = 1: innovation in SD
            return i * DT
    return None


def test_ardupilot_disables_after_decay_below_threshold_at_5hz():
    p = ArduPilotParams()
    # the first check runs at t = 0; each bad check multiplies health by 0.90
    n_bad = math.ceil(math.log(p.disable_below) / math.log(p.decay))
    expected = (n_bad - 1) * p.check_period_s
    assert _ap_disable_time(6.0) == pytest.approx(expected, abs=1e-6)


def test_ardupilot_gate_is_five_sd():
    assert _ap_disable_time(4.99) is None
    assert _ap_disable_time(5.01) is not None


def test_ardupilot_recovers_two_percent_per_good_check_and_reenables():
    p = ArduPilotParams()
    h = ArduPilotHealth(p)
    t = 0
    while not h.update(10.0, 1.0, DT):
        t += 1
    h_low = h.health
    checks = 0
    while h.disabled:
        before_check = h._since_check_s + DT >= p.check_period_s - 1e-9
        h.update(0.0, 1.0, DT)
        checks += before_check
    # (1 - h_n) = (1 - h_0) * 0.98^n must fall below 1 - 0.95
    n_expected = math.ceil(math.log((1 - p.enable_above) / (1 - h_low)) / math.log(p.grow))
    assert checks == n_expected


def test_ardupilot_reenable_gate_is_tighter_while_disabled():
    h = ArduPilotHealth()
    while not h.update(10.0, 1.0, DT):
        pass
    health = h.health
    for _ in range(10):  # 4 SD: inside 5 SD but outside 0.7 * 5 = 3.5 SD
        h.update(4.0, 1.0, DT)
    assert h.health < health


def test_wind_estimator_converges_to_the_true_wind():
    rng = np.random.default_rng(3)
    est = NEWindEstimator()
    wn, we, tas = 3.0, -4.0, 25.0
    for i in range(6000):
        heading = 2 * math.pi * i / 600.0  # circles: the wind is observable
        vn = tas * math.cos(heading) + wn
        ve = tas * math.sin(heading) + we
        est.update(tas + rng.normal(0, 0.3), math.hypot(vn, ve), math.atan2(ve, vn), DT)
    assert est.x[0] == pytest.approx(wn, abs=0.3)
    assert est.x[1] == pytest.approx(we, abs=0.3)
    assert est.x[2] == pytest.approx(1.0, abs=0.02)


def test_run_baselines_flags_a_large_step_and_not_a_clean_flight():
    from airspeed_fdi.synthetic import synthetic_flight

    clean = run_baselines(synthetic_flight(duration=300, seed=2), DT)
    assert not clean["px4_failed"].any() and not clean["ardupilot_failed"].any()
    tr = synthetic_flight(duration=300, seed=2, fault="step", magnitude=12.0, onset=200)
    out = run_baselines(tr, DT)
    for name in ("px4", "ardupilot"):
        t_fail = tr["time"][np.argmax(out[f"{name}_failed"])]
        assert out[f"{name}_failed"].any() and 200.0 <= t_fail <= 215.0


def _baseline_cases():
    from airspeed_fdi.synthetic import synthetic_flight

    clean = synthetic_flight(duration=300, seed=4)
    step = synthetic_flight(duration=300, seed=4, fault="step", magnitude=12.0, onset=100)
    ramp = synthetic_flight(duration=400, seed=5, fault="ramp", magnitude=-15.0, onset=80,
                            rate=0.2)
    gaps = {k: np.array(v, copy=True) for k, v in step.items()}
    gaps["gps_valid"] = np.ones(len(gaps["v_pitot"]), bool)
    gaps["gps_valid"][500:540] = False  # a GPS outage
    gaps["v_pitot"][700] = np.nan  # a lost sample
    gaps["v_gps"][800] = np.inf
    return {"clean": clean, "step": step, "ramp": ramp, "gaps": gaps}


@pytest.mark.parametrize("px4_params, ap_params", [
    (None, None),
    (PX4Params(fs_t_start_s=5.0), ArduPilotParams(reenable=False)),
    (PX4Params(fs_innov_m_s=2.0, fs_integ_m=3.0), ArduPilotParams(wind_gate_sd=2.0)),
])
def test_compiled_baselines_equal_the_reference(px4_params, ap_params):
    pytest.importorskip("numba")
    from airspeed_fdi.campaign.baselines import kernel, run_baselines_reference
    from airspeed_fdi.campaign.baselines.run import _wind_estimators

    tripped = 0
    for name, tr in _baseline_cases().items():
        ref = run_baselines_reference(tr, DT, px4_params, ap_params)
        valid = np.asarray(tr.get("gps_valid", np.ones(len(tr["v_pitot"]), bool)), bool)
        out = kernel.run_compiled(np.asarray(tr["v_pitot"], float),
                                  np.asarray(tr["v_gps"], float),
                                  np.asarray(tr["psi_gps"], float), valid, DT,
                                  *_wind_estimators(), px4_params or PX4Params(),
                                  ap_params or ArduPilotParams())
        if px4_params is None:  # the public function is the compiled one
            public = run_baselines(tr, DT)
            for k in ref:
                assert np.array_equal(public[k], out[k]), (name, k)
        assert set(out) == set(ref)
        for k, r in ref.items():
            assert out[k].dtype == r.dtype and out[k].shape == r.shape, (name, k)
            if r.dtype == bool:
                assert np.array_equal(out[k], r), (name, k)  # flags exactly
                tripped += int(r.any())
            else:
                np.testing.assert_allclose(out[k], r, rtol=1e-9, atol=0.0,
                                           err_msg=f"{name} {k}")
    assert tripped >= 2  # the comparison covers tripped checks, not only quiet ones
