"""The v2 kernel's histories without shifts (airspeed_fdi/_v2_kernel.py): the matched GLRs'
sums aged in place in a buffer of 2 M with a base index that moves down and relocates once
every M + 1 samples, the EKF and course histories as rings.  Over a trace of several windows
the kernel's detector state is the objects' bit for bit, and a state packed at any phase of
the relocation (the objects read, pickled, packed again at base M) continues identically."""

import pickle

import numpy as np
import pytest

from airspeed_fdi import Diagnoser, DiagnoserConfig, _diagnoser_state
from airspeed_fdi.diagnoser import kernel_available
from airspeed_fdi.plant.scenario import MODELS_DIR
from airspeed_fdi.signals import OUTPUT_NAMES
from airspeed_fdi.synthetic import synthetic_flight

pytestmark = pytest.mark.skipif(not kernel_available(), reason="needs numba")

DT = 0.1
#: the shipped v2 configuration, every sample fed to the detectors (no settling) and
#: lower step and ramp thresholds, so that an alarm and its roll-back (EKF history) happen;
#: the pattern's turns close the turn gate
CONFIG = DiagnoserConfig.from_toml(MODELS_DIR / "diagnoser_banshee.toml").replace(
    settle_time=0.0, threshold_r1_step_huber=8.0, threshold_r1_ramp_huber=10.0,
    threshold_r2_step_huber=8.0, threshold_r3_step_huber=8.0)


def _trace(duration: float) -> dict[str, np.ndarray]:
    """A square-pattern flight (a turn every 60 s) with a 9 m/s pitot step from 120 s to
    180 s and a 3-s GPS outage."""
    tr = synthetic_flight(duration=duration, onset=120.0, fault="step", magnitude=9.0,
                          seed=11)
    t = tr["time"]
    tr["v_pitot"] = np.where(t >= 180.0, tr["v_pitot"] - 9.0 * (t >= 120.0), tr["v_pitot"])
    tr["gps_valid"] = tr["gps_valid"].copy()
    tr["gps_valid"][(t > 250.0) & (t < 253.0)] = False
    return tr


def _matched_state(d: Diagnoser) -> list[tuple]:
    """Every matched GLR's state from the objects, exact values."""
    d._objects()
    return [(det._num.tobytes(), det._ls.tobytes(), det._count, det.onset,
             det.statistic, det.estimate) for det, _ in _diagnoser_state._matched(d._v2)]


def _histories(d: Diagnoser) -> tuple:
    d._objects()
    v2 = d._v2
    return (v2.history.tobytes(), v2.history_count, v2.courses.tobytes(), v2.course_count,
            v2.course_unwrapped)


def test_aged_sums_and_rings_equal_the_objects_across_relocations():
    trace = _trace(360.0)  # 3,600 samples: 12 relocations of the ramp GLRs (M = 300)
    fast = Diagnoser(CONFIG, engine="compiled")
    ref = Diagnoser(CONFIG, engine="reference")
    got, got_stats = fast.run_with_statistics(trace, DT)
    want, want_stats = ref.run_with_statistics(trace, DT)
    _, lay, _, S = fast._arrays
    windows = [int(lay[_diagnoser_state.L_V2M + 4 * k + 3])
               for k in range(_diagnoser_state.N_MATCHED)]
    bases = [int(S[lay[_diagnoser_state.L_V2M + 4 * k + 1] + _diagnoser_state.MS_BASE])
             for k in range(_diagnoser_state.N_MATCHED)]
    assert trace["time"].size > 10 * max(windows)
    assert any(b != m for b, m in zip(bases, windows, strict=True))  # mid-cycle
    assert want["alarm"].any()  # the alarm's roll-back reads the EKF history
    assert (want_stats["r1.ramp_huber"][10:] == 0.0).sum() > 100  # the turn gate closes
    for name in got_stats:  # the matched GLRs' statistics exactly (same operations)
        if "variance" not in name:
            np.testing.assert_array_equal(got_stats[name], want_stats[name], err_msg=name)
    for name in OUTPUT_NAMES:
        np.testing.assert_allclose(got[name], want[name], rtol=1e-9, atol=0.0, err_msg=name)
    assert _matched_state(fast) == _matched_state(ref)
    assert _histories(fast) == _histories(ref)


@pytest.mark.parametrize("split", [1234, 1300, 1501])
def test_state_packed_mid_relocation_continues_identically(split):
    """Stopped at three phases of the bases' cycle, read as objects (the FMU state),
    pickled and resumed, the run gives the uninterrupted run's records bit for bit; a
    pack of the unpacked objects holds the same logical sums (at base M)."""
    trace = _trace(220.0)
    whole = Diagnoser(CONFIG, engine="compiled").run(trace, DT)
    d = Diagnoser(CONFIG, engine="compiled")
    first = d.run({k: v[:split] for k, v in trace.items()}, DT)
    P, lay, F, S = d._arrays
    F, S = F.copy(), S.copy()
    resumed = pickle.loads(pickle.dumps(d))  # the objects, unpacked from the arrays
    P2, lay2, F2, S2 = _diagnoser_state.pack(resumed)
    np.testing.assert_array_equal(lay2, lay)
    for k in range(_diagnoser_state.N_MATCHED):
        fm, sm, _, m = (int(v) for v in lay[_diagnoser_state.L_V2M + 4 * k:
                                            _diagnoser_state.L_V2M + 4 * k + 4])
        b = fm + _diagnoser_state.MF_NUM + S[sm + _diagnoser_state.MS_BASE]
        b2 = fm + _diagnoser_state.MF_NUM + S2[sm + _diagnoser_state.MS_BASE]
        assert S2[sm + _diagnoser_state.MS_BASE] == m
        np.testing.assert_array_equal(F2[b2:b2 + m], F[b:b + m])  # num, ages 0..M-1
        np.testing.assert_array_equal(F2[b2 + 2 * m:b2 + 3 * m], F[b + 2 * m:b + 3 * m])
    second = resumed.run({k: v[split:] for k, v in trace.items()}, DT)
    assert resumed._arrays is not None  # the kernel ran the second half
    for name in OUTPUT_NAMES:
        np.testing.assert_array_equal(np.concatenate([first[name], second[name]]),
                                      whole[name], err_msg=name)
