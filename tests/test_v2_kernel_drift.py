"""The adaptation drift ``r2.theta_drift`` in the compiled v2 kernel (airspeed_fdi/_v2_kernel.py,
docs/v2-design.md section 9.4): with the drift on (the spans 60/60/10 s of section 9.3) the
kernel gives the objects' outputs and statistics on a fault-free flight, a closed-loop thrust
loss and a pitot ramp (the drift's alarm and its two resets: Theta_uu to the reference mean,
u_hat to the rolled-back EKF's airspeed); a trace in chunks, mixed with streaming steps, and a
state packed after the drift's ring wrapped continue identically; the window means are
numpy's pairwise sums bit for bit."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi import Diagnoser, DiagnoserConfig, _diagnoser_state, detector_statistics
from airspeed_fdi.campaign.backend import make_flight
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.diagnoser import kernel_available
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

pytestmark = pytest.mark.skipif(not kernel_available(), reason="needs numba")

DT = 0.1
PRESET = Path(__file__).resolve().parents[1] / "models" / "diagnoser_banshee.toml"
#: docs/v2-design.md section 9.3 (as tests/test_detectors_adaptation_drift.py)
DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}
CONFIG = DiagnoserConfig.from_toml(PRESET).replace(**DRIFT)
RING = 1200  #: horizon + reference samples at 10 Hz
#: the outputs compared exactly (Boolean and Integer); the others to the kernel tests' 1e-9
DISCRETE = ("alarm", "fault_code", "adaptation_hold", "normal_restored", "d1", "d2", "d3",
            "input_ok", "d_clog")


def _flight(kind: str, **kw: float) -> dict[str, np.ndarray]:
    defaults = {"seed": 7572, "duration_s": 450.0, "turbulence": "light", "onset_s": 300.0,
                "settle_s": 150.0}
    return make_flight(FlightTask(kind=kind, **{**defaults, **kw})).telemetry


@pytest.fixture(scope="module")
def flights() -> dict[str, dict[str, np.ndarray]]:
    """(a) fault free 450 s (the ring fills at 270 s, wraps ~1.5 times), (b) a closed-loop
    30 % thrust loss reached in 60 s from 300 s, (c) a 4 m/s pitot ramp at 0.35 m/s^2 from
    300 s (the flights of tests/test_detectors_adaptation_drift.py), (d) that ramp without
    GPS over its alarm (the reset leaves u_hat)."""
    ramp = _flight("ramp", seed=7524, duration_s=372.0, magnitude=4.0, rate=0.35)
    gps_out = dict(ramp)  # (d) the ramp with no GPS fix over its alarm (326-334 s)
    t = np.asarray(ramp["time"])
    gps_out["gps_valid"] = np.asarray(ramp["gps_valid"], bool) & ~((t > 326.0) & (t < 334.0))
    return {"h0": _flight("h0", seed=7001),
            "thrust_loss": _flight("thrust_loss", magnitude=0.3, rate=0.005),
            "ramp": ramp, "ramp_gps_out": gps_out}


def _assert_same(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for name in want:
        g, w = np.asarray(got[name]), np.asarray(want[name])
        if name in DISCRETE:
            assert np.array_equal(g, w), name
        else:
            np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-300, equal_nan=True,
                                       err_msg=name)


@pytest.fixture(scope="module")
def reference(flights) -> dict[str, tuple[dict, dict]]:
    """The objects' outputs and statistics of each flight (the tested reference)."""
    return {name: Diagnoser(CONFIG, engine="reference").run_with_statistics(tel, DT)
            for name, tel in flights.items()}


@pytest.mark.parametrize("name", ["h0", "thrust_loss", "ramp", "ramp_gps_out"])
def test_kernel_equals_the_objects_with_the_drift_on(flights, reference, name):
    fast = Diagnoser(CONFIG, engine="compiled")
    out, stats = fast.run_with_statistics(flights[name], DT)
    assert fast._arrays is not None and not fast._kernel_blocked  # the kernel ran
    want_out, want_stats = reference[name]
    assert set(OUTPUT_NAMES) <= set(out)
    _assert_same(out, want_out)
    _assert_same(stats, want_stats)
    drift = stats["r2.theta_drift"]
    settled = ~np.isnan(drift)
    assert np.count_nonzero(drift[settled] > 0.0) > 900  # the window filled and ran
    if name == "h0":
        assert not np.asarray(out["alarm"]).any()
    else:  # the drift raised the alarm (today's v2 misses these: issue 13)
        k = int(np.argmax(np.asarray(out["alarm"], bool)))
        assert out["alarm"][k] and drift[k] >= 24.4 * (1 - 1e-12)
        assert out["theta_uu"][k] != out["theta_uu"][k - 1]  # Theta_uu was put back
        assert bool(flights[name]["gps_valid"][k]) == (name != "ramp_gps_out")


def test_drift_alarm_resets_theta_uu_and_u_hat_as_the_objects(flights, reference):
    """At the ramp's drift alarm: Theta_uu := the mean of the reference span (the samples
    120-60 s before), u_hat := the rolled-back EKF's airspeed, in the kernel as in the
    objects (exactly: the same pairwise sum)."""
    out = Diagnoser(CONFIG, engine="compiled").run(flights["ramp"], DT)
    want = reference["ramp"][0]
    k = int(np.argmax(np.asarray(out["alarm"], bool)))
    assert out["alarm"][k] and out["time"][k] > 300.0
    theta, u_hat = np.asarray(out["theta_uu"]), np.asarray(out["u_hat"])
    assert theta[k] == np.add.reduce(theta[k - 1199:k - 599]) / 600  # the reference mean
    assert theta[k] < theta[k - 1] - 5e-3  # the absorbed part is taken back
    assert theta[k] == want["theta_uu"][k] and u_hat[k] == want["u_hat"][k]
    assert abs(u_hat[k] - u_hat[k - 1]) > 0.1  # u_hat was put on the EKF's airspeed


def test_detector_statistics_give_the_drift_column_of_the_objects(flights, reference):
    stats = detector_statistics(CONFIG, flights["thrust_loss"], DT)
    assert list(stats)[-1] == "r2.theta_drift"
    np.testing.assert_allclose(stats["r2.theta_drift"],
                               reference["thrust_loss"][1]["r2.theta_drift"], rtol=1e-9,
                               atol=1e-300, equal_nan=True)


def _part(tel: dict, lo: int, hi: int) -> dict:
    return {k: np.asarray(v)[lo:hi] for k, v in tel.items()}


def test_chunks_streaming_steps_and_a_state_after_the_ring_wrapped_continue(flights):
    """One call == chunks cut inside the ring, with a stretch of streaming steps between
    them (the kernel's step_record, the state once through the objects and back in the
    middle), and a diagnoser pickled at 3,050 samples (the ring wrapped, its head mid-ring)
    continuing the rest; the drift's state packs from the objects and unpacks exactly."""
    tel = flights["ramp"]
    n = len(tel["v_pitot"])
    whole = Diagnoser(CONFIG).run(tel, DT)
    d = Diagnoser(CONFIG)
    parts = [d.run(_part(tel, 0, 1777), DT)]
    rows = [{k: float(v[i]) if k != "gps_valid" else bool(v[i])
             for k, v in _part(tel, 1777, 1900).items() if k in INPUT_NAMES}
            for i in range(123)]
    steps = [d.step(**row, dt=DT) for row in rows[:61]]  # streaming: the kernel
    assert d.observer is not None and d._arrays is None  # the objects read: unpacked
    steps += [d.step(**row, dt=DT) for row in rows[61:]]  # packed again at head 0
    parts.append({k: np.array([s[k] for s in steps]) for k in steps[0]})
    parts.append(d.run(_part(tel, 1900, 3050), DT))
    assert d._arrays is not None  # the kernel's state, its drift ring wrapped
    _, lay, F, S = d._arrays
    fx, sx, _, r = (int(v) for v in lay[_diagnoser_state.L_V2D:_diagnoser_state.L_V2D + 4])
    head = int(S[sx + _diagnoser_state.XS_HEAD])
    assert r == RING and S[sx + _diagnoser_state.XS_COUNT] == RING and 0 < head < RING
    ring = F[fx + _diagnoser_state.XF_RING:fx + _diagnoser_state.XF_RING + 2 * r]
    assert np.array_equal(ring[:r], ring[r:])  # the mirror
    twin = pickle.loads(pickle.dumps(d))  # through the objects
    drift = twin._v2.drift
    assert np.array_equal(drift.window, np.roll(ring[:r], -head))
    assert (drift.count, drift.onset, drift.statistic) == (
        RING, 600, float(F[fx + _diagnoser_state.XF_STAT]))
    _, lay2, F2, S2 = _diagnoser_state.pack(twin)  # objects -> arrays: the ring at head 0
    ring2 = F2[fx + _diagnoser_state.XF_RING:fx + _diagnoser_state.XF_RING + 2 * r]
    assert np.array_equal(lay2, lay) and S2[sx + _diagnoser_state.XS_HEAD] == 0
    assert np.array_equal(ring2[:r], drift.window) and np.array_equal(ring2[r:], drift.window)
    parts.append(d.run(_part(tel, 3050, n), DT))
    rest = twin.run(_part(tel, 3050, n), DT)
    for name in OUTPUT_NAMES:
        joined = np.concatenate([np.asarray(p[name]) for p in parts])
        assert np.array_equal(joined, np.asarray(whole[name]), equal_nan=True), name
        assert np.array_equal(np.asarray(rest[name]), np.asarray(whole[name])[3050:],
                              equal_nan=True), name


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 100, 127, 128, 129, 135, 240, 241, 600, 601,
                               912, 913, 1000, 1200, 6000, 30728])
def test_window_sums_are_numpys_pairwise_sums(n):
    from airspeed_fdi import _v2_kernel
    a = -0.022 + np.random.default_rng(n).normal(0.0, 1e-3, n + 13) * 50.0
    depth = _diagnoser_state.pairwise_depth(n)
    assert depth <= _diagnoser_state.PAIRWISE_LEVELS
    assert _v2_kernel.pairwise_sum(a, 5, n, depth) == np.add.reduce(a[5:5 + n])


def test_spans_beyond_the_pairwise_levels_run_on_the_objects():
    long = CONFIG.replace(v2_drift_horizon_s=4000.0, v2_drift_reference_s=4000.0)
    assert _diagnoser_state.pairwise_depth(40000) > _diagnoser_state.PAIRWISE_LEVELS
    with pytest.raises(_diagnoser_state.Incompatible, match="adaptation drift"):
        _diagnoser_state.pack(Diagnoser(long))


def test_drift_off_layout_has_no_drift_segment():
    """The default (drift off): no drift segment, 11 statistics; the EKF history and the
    course ring of the ramp window (the layout as before the drift)."""
    d = Diagnoser(DiagnoserConfig.from_toml(PRESET))
    P, lay, F, S = _diagnoser_state.pack(d)
    assert np.all(lay[_diagnoser_state.L_V2D:_diagnoser_state.L_V2D + 4] == 0)
    ramp = int(lay[_diagnoser_state.L_V2M + 4 + 3])  # r1.ramp_huber's window
    assert lay[_diagnoser_state.L_V2C] == ramp and lay[_diagnoser_state.L_V2H] == ramp + 2
    on = _diagnoser_state.pack(Diagnoser(CONFIG))[1]
    assert on[_diagnoser_state.L_V2H] == 600 + 2 and on[_diagnoser_state.L_V2C] == ramp
    assert on[_diagnoser_state.L_V2D + 3] == RING


def test_fmu_slave_state_get_set_after_the_ring_wrapped_replays_identically(flights):
    """The diagnoser FMU's slave (fmu_src/, no FMI) with the drift on: its FMU state taken
    after the ring wrapped, restored, replays the same records, which are the library's."""
    import sys
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "fmu_src"))
    try:
        import airspeed_diagnoser_slave
    finally:
        sys.path.remove(str(root / "fmu_src"))
    tel = flights["ramp"]
    want = Diagnoser(CONFIG).run(tel, DT)
    slave = airspeed_diagnoser_slave.AirspeedDiagnoser(instance_name="drift")
    for name in CONFIG.__dataclass_fields__:
        setattr(slave, name, getattr(CONFIG, name))
    slave.exit_initialization_mode()
    assert slave.failure is None and slave.diagnoser.config == CONFIG

    def run(lo: int, hi: int) -> list[tuple]:
        rows = []
        for k in range(lo, hi):
            for name in INPUT_NAMES:
                setattr(slave, name, tel[name][k])
            assert slave.do_step(k * DT, DT)
            rows.append(tuple(getattr(slave, name) for name in OUTPUT_NAMES))
        return rows

    n0, n1 = 2900, 3400  # the ring wrapped at 2,700 samples; the drift alarm comes in the span
    head = run(0, n0)
    state = slave._get_fmu_state()
    first = run(n0, n1)
    slave._set_fmu_state(state)
    assert run(n0, n1) == first
    assert slave.diagnoser._arrays is not None  # the kernel stepped it
    for j, name in enumerate(OUTPUT_NAMES):
        assert [r[j] for r in head + first] == np.asarray(want[name])[:n1].tolist(), name
    alarm = OUTPUT_NAMES.index("alarm")
    assert not first[0][alarm] and first[-1][alarm]  # the replayed span crossed the alarm
