"""End to end through the whole v2 pipeline (the v2 preset models/diagnoser_banshee.toml
with the provisional thresholds of examples/calibrate_v2.py, 1.25 x the largest floated
statistic of 9.4 fault-free hours: a sensitive operating point at which every family is
detectable, so the decision logic is what is tested), one test per fault family on simulated
Banshee flights in light turbulence: the fault is detected after its onset and not before,
isolated with the right code, the alarm does not return to normal while the fault persists,
and once it is gone the alarm resets and every channel (R1, R2, R3 and the clog channel) is
back below its threshold.  The compiled kernel and the streaming reference agree on each
(discrete outputs exactly, reals to 1e-9 relative).

Flights: models/scenarios/fault_free_light.toml with seed 4242 (not a calibration seed),
420 s; faults injected open loop from 200 s (the estimators see the faulty telemetry, the
aircraft does not), except the clog, which is the closed-loop scenario pitot_clog.toml with
its onset at 200 s (it ends in loss of control about 290 s later, so it never clears).
"""

import math
import pickle

import numpy as np
import pytest
from conftest import V2_SENSITIVE_THRESHOLDS

from airspeed_fdi import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser, kernel_available
from airspeed_fdi.faults import (
    FAULT_GPS_WIND,
    FAULT_PITOT,
    FAULT_PROPULSION,
    falling_edges,
    rising_edges,
)
from airspeed_fdi.plant import load_scenario, simulate_flight
from airspeed_fdi.plant.scenario import MODELS_DIR
from airspeed_fdi.signals import BY_NAME, OUTPUT_NAMES

DT = 0.1
SEED = 4242
DURATION_S = 420.0
ONSET_S = 200.0
#: the v2 preset at the provisional thresholds (nats) of examples/calibrate_v2.py; the
#: preset's own thresholds (tail fit for 0.001 false alarms/h) miss the 5 m/s GPS bias
SHIPPED = DiagnoserConfig.from_toml(MODELS_DIR / "diagnoser_banshee.toml").replace(
    **V2_SENSITIVE_THRESHOLDS)
#: fault family -> (end of the fault [s], detected within [s] of the onset, code)
FAMILIES = {
    "pitot_step": (260.0, 10.0, FAULT_PITOT),  # +5 m/s
    "pitot_ramp": (235.0, 17.0 + 60.0, FAULT_PITOT),  # 0.35 m/s^2 to 6 m/s (at 217 s)
    "gps_velocity_bias": (260.0, 30.0, FAULT_GPS_WIND),  # +5 m/s on the ground speed
    "thrust_loss": (260.0, 30.0, FAULT_PROPULSION),  # 30 %: n / sqrt(0.7) for the thrust
}
QUIET_S = 30.0  #: every channel below its threshold over the last this many seconds


@pytest.fixture(scope="module")
def light_flight() -> dict[str, np.ndarray]:
    sc = load_scenario(MODELS_DIR / "scenarios" / "fault_free_light.toml")
    f = simulate_flight(sc.with_overrides({"flight.seed": SEED,
                                           "flight.duration_s": DURATION_S}))
    return dict(f.telemetry)


def _inject(tel: dict[str, np.ndarray], family: str, end: float) -> dict[str, np.ndarray]:
    t = tel["time"]
    on = (t >= ONSET_S) & (t < end)
    tel = dict(tel)
    if family == "pitot_step":  # (45)
        tel["v_pitot"] = tel["v_pitot"] + np.where(on, 5.0, 0.0)
    elif family == "pitot_ramp":  # (46)
        tel["v_pitot"] = tel["v_pitot"] + np.where(on, np.minimum(0.35 * (t - ONSET_S), 6.0),
                                                   0.0)
    elif family == "gps_velocity_bias":
        tel["v_gps"] = tel["v_gps"] + np.where(on, 5.0, 0.0)
    else:  # thrust loss seen by the thrust model: the shaft speed for the same thrust
        tel["n_prop"] = tel["n_prop"] * np.where(on, 1.0 / math.sqrt(0.7), 1.0)
    return tel


def _assert_engines_agree(telemetry: dict[str, np.ndarray], config: DiagnoserConfig
                          ) -> dict[str, np.ndarray]:
    out = Diagnoser(config).run(telemetry, DT)
    ref = Diagnoser(config, engine="reference").run(telemetry, DT)
    for name in OUTPUT_NAMES:
        if BY_NAME[name].kind == "Real":
            np.testing.assert_allclose(out[name], ref[name], rtol=1e-9, atol=0.0,
                                       err_msg=name)
        else:
            np.testing.assert_array_equal(out[name], ref[name], err_msg=name)
    return out


def test_shipped_configuration_is_quiet_on_the_fault_free_flight(light_flight):
    out = _assert_engines_agree(light_flight, SHIPPED)
    assert not out["alarm"].any()
    assert out["turbulence_factor"].min() >= 1.0


def test_turn_gate_closes_in_turns_and_the_engines_agree(light_flight):
    """The preset as calibrated (turn gate 0.3 rad): the long-window GLRs of R1 and R3 read
    0 while their window holds a turn, R2's and the step_kf ones never; both engines give
    the same statistics."""
    preset = DiagnoserConfig.from_toml(MODELS_DIR / "diagnoser_banshee.toml")
    out, st = Diagnoser(preset).run_with_statistics(light_flight, DT)
    ref_out, ref_st = Diagnoser(preset, engine="reference").run_with_statistics(
        light_flight, DT)
    for name in st:
        np.testing.assert_allclose(st[name], ref_st[name], rtol=1e-9, atol=0.0,
                                   err_msg=name)
    np.testing.assert_array_equal(out["alarm"], ref_out["alarm"])
    t = light_flight["time"]
    after = t > preset.settle_time + preset.v2_ramp_window_s
    course = np.unwrap(light_flight["psi_gps"])
    for name in ("r1.step_huber", "r1.ramp_huber", "r3.step_huber", "r3.ramp_huber"):
        zero = st[name][after] == 0.0
        assert 0.2 < zero.mean() < 0.95, name  # closed in the turns, open on the legs
    for name in ("r2.step_huber", "r2.ramp_huber", "r1.step_kf", "r2.step_kf"):
        assert not (st[name][after] == 0.0).any(), name
    # closed exactly where the course spans more than the gate over the step window
    m = int(round(preset.v2_step_window_s / DT))
    k = np.flatnonzero(after)
    span = np.array([np.ptp(course[i - m + 1:i + 1]) for i in k])
    np.testing.assert_array_equal(st["r1.step_huber"][k] == 0.0,
                                  span > preset.v2_turn_gate_rad)


@pytest.fixture(scope="module")
def runs(light_flight) -> dict[str, dict[str, np.ndarray]]:
    """Each family's faulty flight through both engines (checked to agree).  The GPS family
    without the half-turn rule of its return (v2_gps_return_turn_rad, tested on its own in
    tests/test_v2_gps_return.py): at these sensitive thresholds the channels sit above 1 a
    third of the time after the fault, and no normal stretch of this 420-s flight spans half
    a turn, so the alarm would stay on."""
    return {family: _assert_engines_agree(
        _inject(light_flight, family, FAMILIES[family][0]),
        SHIPPED.replace(v2_gps_return_turn_rad=0.0) if family == "gps_velocity_bias"
        else SHIPPED) for family in FAMILIES}


@pytest.mark.parametrize("family", list(FAMILIES))
def test_fault_family_is_detected_and_isolated_without_false_return(runs, family):
    end, horizon, code = FAMILIES[family]
    out = runs[family]
    t = out["time"]
    onsets = rising_edges(out["alarm"])
    assert len(onsets) == 1, f"{family}: alarms at {t[onsets]}"
    k = int(onsets[0])
    # detected while the fault persists (not at its removal), within the horizon
    assert ONSET_S <= t[k] <= min(ONSET_S + horizon, end), f"{family}: alarm at {t[k]}"
    # isolation: the code once re-evaluation ends (isolation_time after the onset)
    frozen = k + int(round(SHIPPED.isolation_time / DT)) + 1
    assert out["fault_code"][frozen] == code, f"{family}: code {out['fault_code'][frozen]}"
    assert 0.0 < out["isolation_confidence"][frozen] <= 1.0
    # no false return to normal while the fault persists
    assert out["alarm"][k:int(np.searchsorted(t, end))].all()


RAMP_RETURN = pytest.mark.xfail(strict=True, reason=(
    "measured: after the ramp the thrust observer has run open loop (held) for 60 s and "
    "more; its model error drifts R2 and R3 to -1.8 and -2.5 m/s (g2, g3 up to 3.5), so the "
    "channels stay above threshold and the alarm never resets (docs/v2-design.md 6)"))


@pytest.mark.parametrize("family", [pytest.param(f, marks=RAMP_RETURN) if f == "pitot_ramp"
                                    else f for f in FAMILIES])
def test_fault_family_returns_to_normal_on_every_channel(runs, family):
    end = FAMILIES[family][0]
    out = runs[family]
    t = out["time"]
    restored = falling_edges(out["alarm"])  # the alarm resets after the fault ends, once
    assert len(restored) == 1 and t[restored[0]] > end, f"{family}: {t[restored]}"
    assert out["normal_restored"][-1] and not out["alarm"][-1]
    quiet = t > t[-1] - QUIET_S
    for name in ("d1", "d2", "d3", "d_clog"):
        assert not out[name][quiet].any(), f"{family}: {name} after the fault"
    assert out["isolation_confidence"][-1] == 0.0 and out["fault_code"][-1] == 0


def test_pitot_clog_closed_loop_is_detected_as_pitot_long_before_loss_of_control():
    sc = load_scenario(MODELS_DIR / "scenarios" / "pitot_clog.toml")
    f = simulate_flight(sc.with_overrides({"flight.seed": SEED, "flight.duration_s": 400.0,
                                           "fault.onset_s": ONSET_S}))
    out = _assert_engines_agree(dict(f.telemetry), SHIPPED)
    t = out["time"]
    onsets = rising_edges(out["alarm"])
    assert len(onsets) == 1
    k = int(onsets[0])
    assert ONSET_S < t[k] < ONSET_S + 60.0
    frozen = k + int(round(SHIPPED.isolation_time / DT)) + 1
    assert out["fault_code"][frozen] == FAULT_PITOT
    assert out["alarm"][k:].all()  # the clog persists: no return to normal
    # loss of control about 290 s after the onset (beyond this flight), >= 120 s after it
    full = simulate_flight(sc.with_overrides({"flight.seed": SEED,
                                              "fault.onset_s": ONSET_S,
                                              "flight.duration_s": 700.0}))
    assert full.loss_of_control_time is not None
    assert full.loss_of_control_time - t[k] >= 120.0


@pytest.mark.skipif(not kernel_available(), reason="needs numba")
def test_the_shipped_v2_configuration_runs_compiled(light_flight):
    d = Diagnoser(SHIPPED)
    d.run({k: v[:100] for k, v in light_flight.items()}, DT)
    assert d._arrays is not None


@pytest.mark.skipif(not kernel_available(), reason="needs numba")
def test_kernel_agrees_through_bad_samples_gps_loss_and_state_round_trips(light_flight):
    """The compiled v2 path against the objects on a ramp flight with rejected samples and
    a GPS outage; a run split in two with the objects read (pickled) between the halves
    gives the same records as one run (the state arrays and the objects convert exactly)."""
    tel = _inject(light_flight, "pitot_ramp", FAMILIES["pitot_ramp"][0])
    tel["v_pitot"] = tel["v_pitot"].copy()
    tel["v_pitot"][[1700, 2300, 2301]] = np.nan  # rejected samples
    tel["n_prop"] = tel["n_prop"].copy()
    tel["n_prop"][2600] = -1.0
    tel["gps_valid"] = tel["gps_valid"].copy()
    tel["gps_valid"][2050:2090] = False  # a 4-s GPS outage during the fault
    whole = _assert_engines_agree(tel, SHIPPED)
    assert not whole["input_ok"][[1700, 2300, 2301, 2600]].any()
    d = Diagnoser(SHIPPED)
    first = d.run({k: v[:2200] for k, v in tel.items()}, DT)
    d = pickle.loads(pickle.dumps(d))  # the objects, brought up to date from the arrays
    second = d.run({k: v[2200:] for k, v in tel.items()}, DT)
    assert d._arrays is not None
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(np.concatenate([first[name], second[name]]),
                                      whole[name], err_msg=name)


def test_detector_statistics_agree_between_engines(light_flight):
    tel = _inject(light_flight, "pitot_step", FAMILIES["pitot_step"][0])
    a = Diagnoser(SHIPPED).run_with_statistics(tel, DT)[1]
    b = Diagnoser(SHIPPED, engine="reference").run_with_statistics(tel, DT)[1]
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-9, atol=0.0, err_msg=name)
    assert np.isnan(a["r1.step_huber"][0]) and np.nanmax(a["r2.step_huber"]) > \
        SHIPPED.threshold_r2_step_huber
