"""PersistentJump (airspeed_fdi.detectors.persistent_jump) against its closed form: a step
passes once it has held for ``persist`` samples, a one-sample spike never does, and the
v2 channel R2 carries it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.check import read_csv
from airspeed_fdi.detectors import DETECTORS, PersistentJump, PersistentJumpParams
from airspeed_fdi.faults import FAULT_GPS_WIND, FAULT_PITOT
from airspeed_fdi.v2_channels import (
    V2Channels,
    check_v2_config,
    threshold_field,
    v2_detector_names,
)


def closed_form(x: np.ndarray, p: int, n: int, sigma: float) -> tuple[float, float]:
    """(statistic, estimate) after the last sample of ``x`` by the module's formula."""
    if x.size < p + n:
        return 0.0, 0.0
    w = x[-(p + n):]
    up = float(np.min(w[n:]) - np.max(w[:n]))
    down = float(np.min(w[:n]) - np.max(w[n:]))
    j = max(up, down) / sigma
    if j <= 0.0:
        return 0.0, 0.0
    return 0.5 * j * j, (up if up >= down else -down)


def test_a_step_passes_after_persist_samples_with_its_size():
    det = PersistentJump(PersistentJumpParams(persist=3, reference=3, sigma=0.5))
    for _ in range(10):
        assert det.update(1.0) == 0.0  # a constant level: no jump
    stats = [det.update(1.0 + 4.0) for _ in range(3)]
    # the step at sample 0 is beyond the reference in all 3 newest samples at sample 2:
    # J = 4 / 0.5 = 8 sigma, 32 nats, size +4, onset 2 samples ago
    assert stats[0] == 0.0 and stats[1] == 0.0
    assert stats[2] == pytest.approx(32.0, rel=1e-15)
    assert det.estimate == pytest.approx(4.0, rel=1e-15) and det.onset == 2
    assert det.update(5.0) == 0.0  # the reference now holds the new level in part: no gap


def test_a_negative_step_has_a_negative_size():
    det = PersistentJump(PersistentJumpParams(persist=2, reference=4, sigma=1.0))
    for v in (0.0, 0.0, 0.0, 0.0, -3.0, -3.5):
        det.update(v)
    assert det.statistic == pytest.approx(0.5 * 3.0 ** 2)
    assert det.estimate == pytest.approx(-3.0) and det.onset == 1


@pytest.mark.parametrize("spike", [50.0, -50.0])
def test_a_one_sample_spike_never_passes(spike):
    """Neither while it is among the newest samples nor while it is in the reference."""
    det = PersistentJump(PersistentJumpParams(persist=3, reference=3, sigma=0.3))
    trace = np.zeros(40)
    trace[20] = spike  # a 160-sigma noise spike
    assert max(det.update(v) for v in trace) == 0.0


def test_a_gust_like_ramp_gives_only_its_rise_within_the_window():
    """A residual rising 0.3 m/s per sample (a gust front) clears its reference by one
    sample's rise: min of the newest 3 minus max of the 3 before = 0.3 m/s = 1 sigma."""
    det = PersistentJump(PersistentJumpParams(persist=3, reference=3, sigma=0.3))
    for k in range(30):
        det.update(0.3 * k)
    assert det.statistic == pytest.approx(0.5 * 1.0 ** 2, rel=1e-12)
    assert det.estimate == pytest.approx(0.3, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-50.0, 50.0, allow_nan=False), min_size=1, max_size=40),
       st.integers(1, 5), st.integers(1, 5), st.floats(0.05, 5.0))
def test_every_sample_equals_the_closed_form(xs, p, n, sigma):
    det = PersistentJump(PersistentJumpParams(persist=p, reference=n, sigma=sigma))
    for k, x in enumerate(xs):
        det.update(x)
        stat, est = closed_form(np.asarray(xs[:k + 1]), p, n, sigma)
        assert det.statistic == stat and det.estimate == est
        assert det.onset == (p - 1 if k + 1 >= p + n else 0)


def test_bad_samples_and_parameters_raise_naming_the_cause():
    det = PersistentJump()
    for v in (0.0, 1.0, 2.0):
        det.update(v)
    state = det.window.copy(), det.count, det.statistic
    with pytest.raises(ValueError, match="PersistentJump: sample must be a finite number"):
        det.update(math.nan)
    assert (det.window == state[0]).all() and (det.count, det.statistic) == state[1:]
    with pytest.raises(ValueError, match="PersistentJumpParams.persist"):
        PersistentJumpParams(persist=0)
    with pytest.raises(ValueError, match="PersistentJumpParams.sigma"):
        PersistentJumpParams(sigma=-1.0)


def test_registered_on_r2_and_r3_with_their_threshold_fields():
    assert DETECTORS["jump"] is PersistentJump
    cfg = DiagnoserConfig(detection="v2")
    names = v2_detector_names(cfg)
    assert "r2.jump" in names and "r3.gps_jump" in names
    ch = V2Channels(cfg)
    jumps = [d for dets in ch.detectors for d in dets if isinstance(d, PersistentJump)]
    assert jumps == [ch.detectors[1][-1], ch.detectors[2][-1]]
    assert [ch.inputs[1][-1], ch.inputs[2][-1]] == ["raw", "gps_speed"]
    for det, sigma in zip(jumps, (cfg.r2_sigma, cfg.r3_sigma), strict=True):
        assert det.params.persist == 3 and det.params.reference == 3
        assert det.params.sigma == sigma
    assert ch.thresholds[names.index("r2.jump")] == cfg.threshold_r2_jump
    assert ch.thresholds[names.index("r3.gps_jump")] == cfg.threshold_r3_gps_jump
    # R2 fed a raw step: the jump sees the raw residual, the GLRs the whitened one
    for _ in range(10):
        ch.feed_residual(1, 0.0, 0.0, 25.0)
    for _ in range(3):
        ch.feed_residual(1, 0.0, 5.0, 25.0)
    assert jumps[0].statistic == pytest.approx(0.5 * (5.0 / cfg.r2_sigma) ** 2)
    g, size, onset = ch.channel(1, 3)
    assert size == pytest.approx(5.0) and onset == 2
    assert g == pytest.approx(jumps[0].statistic / ch.factor / cfg.threshold_r2_jump)


def test_the_gps_speed_jump_sees_the_ground_speed_and_forgets_it_without_a_fix():
    cfg = DiagnoserConfig(detection="v2")
    ch = V2Channels(cfg)
    det = ch.detectors[2][-1]
    for _ in range(10):  # R3 steady at 0.1 m/s, the ground speed at 25 m/s
        ch.feed_residual(2, 0.0, 0.1, 25.0)
    for _ in range(3):  # a 5 m/s GPS speed error: R3's residual itself barely moves here
        ch.feed_residual(2, 0.0, 0.1, 30.0)
    assert det.statistic == pytest.approx(0.5 * (5.0 / cfg.r3_sigma) ** 2)
    assert det.estimate == pytest.approx(5.0) and det.onset == 2
    g, size, onset = ch.channel(2, v2_detector_names(cfg).index("r3.step_huber"))
    assert size == pytest.approx(5.0) and onset == 2
    for _ in range(4):
        ch.feed_residual(1, 0.0, 0.0, 30.0)
    ch.gps_lost()  # only the GPS-speed detector forgets
    assert det.count == 0 and det.statistic == 0.0 and ch.detectors[1][-1].count == 4
    for _ in range(5):  # back with the fix at another speed: no jump until 6 samples
        ch.feed_residual(2, 0.0, 0.1, 32.0)
        assert det.statistic == 0.0


@pytest.mark.parametrize("field", ["v2_jump_persist_s", "v2_jump_reference_s"])
def test_jump_spans_outside_one_to_64_samples_raise(field):
    with pytest.raises(ValueError, match=f"DiagnoserConfig.{field}"):
        check_v2_config(DiagnoserConfig(detection="v2", **{field: 0.01}))
    with pytest.raises(ValueError, match=f"DiagnoserConfig.{field}"):
        check_v2_config(DiagnoserConfig(detection="v2", **{field: 6.5}))


def test_channel_table_sets_the_jump_threshold():
    from airspeed_fdi.channels import flat_from_tables

    flat, extras = flat_from_tables({"r2": {"detectors": {"jump": {"threshold": 12.5}}}},
                                    "test.toml")
    assert flat == {"threshold_r2_jump": 12.5} and extras == ()
    with pytest.raises(ValueError, match="r1.detectors.jump: unknown v2 detector"):
        flat_from_tables({"r1": {"detectors": {"jump": {"threshold": 12.5}}}}, "test.toml")


# ------------------------------------------------------------------ at the shipped preset
REFERENCE = Path(__file__).resolve().parent / "reference"
PRESET = Path(__file__).resolve().parents[1] / "models" / "diagnoser_banshee.toml"


@pytest.mark.parametrize(("case", "detector", "code"), [
    ("pitot_step", "r2.jump", FAULT_PITOT), ("gps_bias", "r3.gps_jump", FAULT_GPS_WIND)])
def test_the_preset_finds_the_reference_faults_at_their_onset(case, detector, code):
    """The 8 m/s pitot step and the 5 m/s GPS speed bias of the reference flights (onset
    200 s, turbulence factor 3-4 there) raise the alarm by their jump within 0.5 s and are
    isolated at once; the fault-free flight raises none."""
    data = read_csv(REFERENCE / f"{case}_in.csv")
    cfg = DiagnoserConfig.from_toml(PRESET)
    out, stats = Diagnoser(cfg).run_with_statistics(data, 0.1)
    t = out["time"]
    k = int(np.argmax(out["alarm"]))
    assert out["alarm"][k] and 200.0 <= t[k] <= 200.5
    assert stats[detector][k] >= getattr(cfg, threshold_field(*detector.split(".")))
    assert out["fault_code"][k] == code and out["fault_code"][-1] == code
    free = Diagnoser(cfg).run(read_csv(REFERENCE / "fault_free_in.csv"), 0.1)
    assert not free["alarm"].any()
