"""The patch truth of simulated flights and the inside/outside-patch masks (plant/conditions.py).

The disturbance truth is read from the very arrays the dynamics integrate, so it is checked
against an independent draw of the scenario's turbulence generator; the telemetry and the
older truth signals are pinned to a digest taken before the patch truth existed.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from airspeed_fdi.plant import load_scenario
from airspeed_fdi.plant.conditions import (
    DISTURBANCE_TRUTH_KEYS,
    PATCH_ENVELOPE,
    envelope_exceedance,
    patch_durations,
    patch_intervals,
    patch_masks,
)
from airspeed_fdi.plant.flight import (
    TELEMETRY_KEYS,
    AircraftSim,
    simulate_flight,
    simulate_flight_steps,
)
from airspeed_fdi.plant.scenario import SCENARIOS_DIR

#: sha1 of fault_free.toml, seed 5000, 90 s: the telemetry then the 30 truth signals that
#: existed before the disturbance truth, computed on the code before it was added
DIGEST_BEFORE = "6d8cff2e3d49fc8302e49fed7260c0cd53eb1042"


def _scenario(name: str, duration: float, **overrides):
    return load_scenario(SCENARIOS_DIR / f"{name}.toml").with_overrides(
        {"duration_s": duration, **overrides})


@pytest.fixture(scope="module")
def moderate_flight():
    return simulate_flight(_scenario("fault_free", 90.0, seed=5000))


def test_telemetry_and_old_truth_unchanged_bit_for_bit(moderate_flight):
    f = moderate_flight
    h = hashlib.sha1()
    for k in TELEMETRY_KEYS:
        h.update(np.ascontiguousarray(f.telemetry[k]).tobytes())
    for k in f.truth:
        if k not in DISTURBANCE_TRUTH_KEYS:
            h.update(np.ascontiguousarray(f.truth[k]).tobytes())
    assert h.hexdigest() == DIGEST_BEFORE


def test_disturbance_truth_is_the_generators_turbulence_at_each_sample(moderate_flight):
    f = moderate_flight
    sim = AircraftSim.__new__(AircraftSim)
    sim._init_models(f.scenario)  # a fresh generator with the flight's seed
    n = len(f.truth["time"])
    # drawn in the flight's blocks of 600 samples (the draws depend on the block size)
    blocks = [sim.turbulence.block_with_envelope(600 * sim.nsub) for _ in range(n // 600 + 1)]
    u, v, w, env = (np.concatenate(x) for x in zip(*blocks, strict=True))
    idx = np.maximum(np.arange(n) * sim.nsub - 1, 0)
    assert np.array_equal(f.truth["turbulence_u"], u[idx])
    assert np.array_equal(f.truth["turbulence_v"], v[idx])
    assert np.array_equal(f.truth["turbulence_w"], w[idx])
    assert np.array_equal(f.truth["turbulence_envelope"], env[idx])
    sigma_u = sim.turbulence.sigmas[0]
    assert 1.5 < sigma_u < 1.6  # MIL-HDBK-1797 moderate at 300 m: 0.1 W20 / 0.987^0.4
    assert np.array_equal(f.truth["turbulence_sigma_u"], env[idx] * sigma_u)
    assert f.truth["in_patch"].dtype == bool
    assert np.array_equal(f.truth["in_patch"], env[idx] > PATCH_ENVELOPE)
    # the envelope is exp(lambda z - lambda^2) of a unit Gauss-Markov z: z is recovered
    lam = f.scenario.wind.turbulence_intermittency
    z = (np.log(f.truth["turbulence_envelope"]) + lam * lam) / lam
    assert np.all(np.abs(z) < 6.0) and np.std(np.diff(z)) < 0.2  # smooth at 10 Hz


def test_step_loop_and_compiled_step_carry_the_same_disturbance_truth(moderate_flight):
    ref = simulate_flight_steps(moderate_flight.scenario.with_overrides({"duration_s": 70.0}))
    for k in DISTURBANCE_TRUTH_KEYS:
        n = len(ref.truth[k])
        assert np.array_equal(ref.truth[k], moderate_flight.truth[k][:n]), k


def test_python_backend_carries_the_same_disturbance_truth(moderate_flight):
    py = simulate_flight(moderate_flight.scenario.with_overrides({"duration_s": 8.0,
                                                                 "flight.backend": "python"}))
    assert py.info["backend"] == "python"
    n = len(py.truth["time"])
    for k in DISTURBANCE_TRUTH_KEYS:  # the disturbances do not depend on the dynamics backend
        assert np.array_equal(py.truth[k], moderate_flight.truth[k][:n]), k


def test_no_patches_and_no_turbulence_give_unit_envelope():
    plain = simulate_flight(_scenario("fault_free", 30.0,
                                      **{"wind.turbulence_intermittency": 0.0}))
    assert np.all(plain.truth["turbulence_envelope"] == 1.0)
    assert not plain.truth["in_patch"].any()
    assert np.std(plain.truth["turbulence_u"]) > 0.3
    calm = simulate_flight(_scenario("fault_free", 20.0, **{"wind.turbulence": "none"}))
    assert np.all(calm.truth["turbulence_envelope"] == 1.0)
    assert np.all(calm.truth["turbulence_sigma_u"] == 0.0)
    assert np.all(calm.truth["turbulence_u"] == 0.0)


def _truth(env, dt=0.1):
    env = np.asarray(env, dtype=float)
    return {"time": np.arange(env.size) * dt, "turbulence_envelope": env}


def test_patch_masks_inside_outside_and_guard():
    env = np.ones(100)
    env[40:50] = 2.5  # one patch, 4.0 .. 4.9 s
    env[70] = 2.0  # at the threshold: not inside (strictly above)
    m = patch_masks(_truth(env))
    assert np.flatnonzero(m.inside).tolist() == list(range(40, 50))
    assert np.array_equal(m.outside, ~m.inside) and not m.guard.any()
    assert m.inside_fraction == pytest.approx(0.10)
    g = patch_masks(_truth(env), guard_s=1.0)
    assert np.array_equal(g.inside, m.inside)
    assert np.flatnonzero(g.guard).tolist() == list(range(30, 40)) + list(range(50, 60))
    assert not (g.inside & g.outside).any() and not (g.guard & g.outside).any()
    assert np.all(g.inside | g.outside | g.guard)
    lower = patch_masks(_truth(env), threshold=1.5)
    assert lower.inside.sum() == 11


def test_patch_masks_reject_bad_input_naming_it():
    with pytest.raises(ValueError, match="turbulence_envelope"):
        patch_masks({"time": np.arange(3.0)})
    with pytest.raises(ValueError, match="threshold"):
        patch_masks(_truth([1.0, 2.0]), threshold=0.0)
    with pytest.raises(ValueError, match="guard_s"):
        patch_masks(_truth([1.0, 2.0]), guard_s=-1.0)
    with pytest.raises(ValueError, match="differ in length"):
        patch_masks({"time": np.arange(3.0), "turbulence_envelope": np.ones(2)})
    with pytest.raises(ValueError, match="merge_gap_s"):
        patch_intervals(np.arange(3.0), np.zeros(3, bool), merge_gap_s=-1.0)


def test_patch_intervals_merge_short_gaps_and_durations():
    t = np.arange(20) * 0.5
    inside = np.zeros(20, bool)
    inside[[2, 3, 5, 6, 15]] = True  # gap of one sample (1.0 s start to start) then far
    assert patch_intervals(t, inside) == [(1.0, 1.5), (2.5, 3.0), (7.5, 7.5)]
    merged = patch_intervals(t, inside, merge_gap_s=1.5)
    assert merged == [(1.0, 3.0), (7.5, 7.5)]
    assert patch_durations(merged, 0.5).tolist() == [2.5, 0.5]
    assert patch_intervals(t, np.zeros(20, bool)) == []


def test_patch_fraction_of_an_hour_matches_the_lognormal_envelope():
    """Long-run fraction inside = P(z > (ln 2 + lambda^2) / lambda) for unit Gaussian z."""
    sc = _scenario("fault_free", 3600.0, seed=5000)
    sim = AircraftSim.__new__(AircraftSim)
    sim._init_models(sc)
    lam = sc.wind.turbulence_intermittency
    # 20 h of the envelope (50 Hz) at the internal rate; z has a 40 s correlation time
    env = np.concatenate([sim.turbulence.block_with_envelope(180_000)[3] for _ in range(20)])
    expected = 0.5 * math.erfc((math.log(PATCH_ENVELOPE) + lam * lam) / lam / math.sqrt(2))
    assert expected == pytest.approx(0.048, abs=0.001)
    assert envelope_exceedance(PATCH_ENVELOPE, lam) == expected
    assert np.mean(env > 1.5) == pytest.approx(envelope_exceedance(1.5, lam), abs=0.03)
    # 20 h / (2 x 40 s) ~ 900 independent stretches: sd of the fraction ~ 0.005
    assert np.mean(env > PATCH_ENVELOPE) == pytest.approx(expected, abs=0.02)
    assert np.mean(env**2) == pytest.approx(1.0, abs=0.25)


def test_envelope_exceedance_closed_form():
    # median of exp(lambda z - lambda^2) is exp(-lambda^2): half the time below it
    assert envelope_exceedance(math.exp(-0.64), 0.8) == pytest.approx(0.5, abs=1e-12)
    assert envelope_exceedance(1.5, 0.8) == pytest.approx(0.0957, abs=5e-4)
    assert envelope_exceedance(0.5, 0.0) == 1.0 and envelope_exceedance(2.0, 0.0) == 0.0
    with pytest.raises(ValueError, match="ratio"):
        envelope_exceedance(0.0, 0.8)
