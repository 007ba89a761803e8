"""The compiled Diagnoser kernel against the reference objects: whole traces, streaming,
state conversion, hand-back of samples, and the fallback without numba."""

import copy
import math
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from airspeed_fdi import Diagnoser, DiagnoserConfig, _diagnoser_state, diagnoser
from airspeed_fdi.glrt import CauchyGLRT
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.synthetic import pitot_fault, synthetic_flight
from airspeed_fdi.wind_ekf import wrap_angle

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
needs_kernel = pytest.mark.skipif(not diagnoser.kernel_available(),
                                  reason="numba kernel unavailable")
WHITE = dict(r1_ar1=0.0, r1_ar2=0.0, r2_ar1=0.0, r2_ar2=0.0, r3_ar1=0.0, r3_ar2=0.0)
CALIBRATED = DiagnoserConfig(gamma1=1e8, gamma2=2e9, gamma3=1e30, **WHITE)
ONSET = 300.0
DISCRETE = {n for n in OUTPUT_NAMES
            if _diagnoser_state.OUTPUT_KINDS[OUTPUT_NAMES.index(n)] != 0}


def _components(d: Diagnoser) -> bytes:
    return pickle.dumps((d.ekf, d.observer, d.whiteners, d.glrts, d.slopes, d.logic, d.time))


def _assert_same(got: dict, want: dict, rtol: float = 1e-9) -> None:
    for name in OUTPUT_NAMES:
        if name in DISCRETE:
            np.testing.assert_array_equal(got[name], want[name], err_msg=name)
        else:
            np.testing.assert_allclose(got[name], want[name], rtol=rtol, atol=1e-300,
                                       err_msg=name)


def _hostile_trace(seed: int) -> dict[str, np.ndarray]:
    """A faulty flight with every path of the diagnoser: settling, a pitot step that trips
    the gates, hold, alarm and return to normal, GPS dropouts, bad samples (NaN, negative,
    out of range) single and in runs long enough for the observer's catch-up."""
    trace = synthetic_flight(duration=720.0, onset=ONSET, fault="step", magnitude=9.0,
                             seed=seed)
    t = trace["time"]
    f = pitot_fault(t, "step", ONSET, 9.0)
    trace["v_pitot"] = trace["v_pitot"] - f + f * (t < ONSET + 60.0)  # temporary fault
    trace["gps_valid"][(t > 200.0) & (t < 215.0)] = False
    trace["gps_valid"][(t > 500.0) & (t < 500.6)] = False
    trace["v_pitot"][[1500, 2600, 4100]] = np.nan
    trace["n_prop"][1700] = -1.0
    trace["v_gps"][(t > 450.0) & (t < 451.2)] = np.inf  # 12 rejected samples: catch-up
    trace["h_p"][3000:3003] = 1e7
    trace["theta"][3300] = 2.0
    return trace


def _reference_run(config: DiagnoserConfig, trace: dict) -> dict:
    return Diagnoser(config, engine="reference").run(trace, dt=0.1)


# ------------------------------------------------------------------ small pieces
def test_kernel_constants_mirror_the_diagnoser():
    from airspeed_fdi import _diagnoser_kernel as k

    assert (k.H_P_MIN, k.H_P_MAX) == diagnoser.H_P_RANGE
    assert k.MAX_SUBSTEP == diagnoser.MAX_SUBSTEP
    assert _diagnoser_state.N_OUT == len(OUTPUT_NAMES)


def test_layout_segments_do_not_overlap():
    lay = _diagnoser_state.layout(25, 20, 2, (False, True, False))
    f = sorted(int(lay[k]) for k in (_diagnoser_state.L_FE, _diagnoser_state.L_FO,
                                      _diagnoser_state.L_FW, _diagnoser_state.L_FG,
                                      _diagnoser_state.L_FS, _diagnoser_state.L_FD))
    assert f[0] == _diagnoser_state.TOP_F and len(set(f)) == 6
    assert lay[_diagnoser_state.L_NF] == (_diagnoser_state.TOP_F + 12 + 5 + 3 * 2
                                          + 3 * (5 + 2 * 25) + 3 * (7 + 40) + 2)
    assert lay[_diagnoser_state.L_REFIT0 + 1] == 1


@needs_kernel
def test_round_ns_is_pythons_round_to_9_digits():
    from airspeed_fdi._diagnoser_kernel import round_ns

    rng = np.random.default_rng(0)
    clock, handed_back = 0.0, 0
    values = [*rng.uniform(0.0, 4e6, 3000), *rng.uniform(0.0, 1.0, 1000),
              5e-10, 1.5e-9, 2.5e-9, 0.1 + 0.2, 4.1e6]
    for _ in range(5000):
        clock = round(clock + 0.1, 9)
        values.append(clock + 0.1)
    for x in values:
        x = float(x)
        got, ok = round_ns(x)
        if ok:
            assert got == round(x, 9), x
        else:
            handed_back += 1
    assert handed_back <= 4  # the ties 5e-10, 1.5e-9, 2.5e-9 and the clock beyond 4e6 s


@needs_kernel
def test_wrap_angle_is_the_references():
    from airspeed_fdi._diagnoser_kernel import wrap_angle as kernel_wrap

    rng = np.random.default_rng(1)
    for x in [*rng.uniform(-50.0, 50.0, 2000), *(k * math.pi for k in range(-9, 10)),
              math.pi, -math.pi, 1e6, -1e6, 0.0, -0.0]:
        assert kernel_wrap(x) == wrap_angle(x), x


# ------------------------------------------------------------------ state conversion
def test_pack_unpack_round_trip_is_exact():
    trace = _hostile_trace(1)
    d = Diagnoser(CALIBRATED, engine="reference")
    d.run({k: v[:4000] for k, v in trace.items()}, dt=0.1)  # mid-flight, after an alarm
    before = _components(d)
    P, lay, F, S = _diagnoser_state.pack(d)
    d._objects_current = False
    d._arrays = (P, lay, F, S)
    _diagnoser_state.unpack(d, lay, F, S)
    d._objects_current = True
    assert _components(d) == before
    again = _diagnoser_state.pack(d)
    for a, b in zip((P, lay, F, S), again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_objects_the_kernel_does_not_implement_keep_the_reference_path():
    d = Diagnoser(CALIBRATED)
    c = d.config
    d.glrts = tuple(CauchyGLRT(c.glrt_window, backend="reference") for _ in range(3))
    trace = synthetic_flight(duration=20.0, seed=2)
    d.run(trace, dt=0.1)
    assert d._arrays is None and d._objects_current
    with pytest.raises(_diagnoser_state.Incompatible):
        _diagnoser_state.pack(d)


def test_engine_is_checked():
    with pytest.raises(ValueError, match="engine: 'fast' is not one of"):
        Diagnoser(engine="fast")


# ------------------------------------------------------------------ kernel == reference
CASES = {
    "calibrated": CALIBRATED,
    "defaults (AR whitening, paper gammas)": DiagnoserConfig(),
    "two_of_three, table, refit, model two": CALIBRATED.replace(
        alarm_rule="two_of_three", isolation="table", null_scale="refit",
        observer_model="two", isolation_time=0.0, adaptation_gain=1e-3),
    "paper scheme without gates": CALIBRATED.replace(ekf_gate=0.0, observer_gate=0.0,
                                                     settle_time=20.0),
    # an observer that diverges: its steps are refused (sample rejected), and the catch-up
    # over the rejected time is rolled back again and again
    "unstable observer": CALIBRATED.replace(adaptation_gain=1e6, observer_gate=0.0,
                                            settle_time=20.0),
}


@needs_kernel
@pytest.mark.filterwarnings("ignore::airspeed_fdi.thrust_observer.StabilityWarning")
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_run_equals_the_reference_objects(case):
    config = CASES[case]
    trace = _hostile_trace(3)
    want_d = Diagnoser(config, engine="reference")
    want = want_d.run(trace, dt=0.1)
    got_d = Diagnoser(config, engine="compiled")
    got = got_d.run(trace, dt=0.1)
    _assert_same(got, want)
    assert _components(got_d) == _components(want_d)  # the full state, bit for bit
    if case == "calibrated":  # the trace does reach every part of the logic
        assert want["alarm"].any() and want["normal_restored"].any()
        assert (~want["input_ok"]).sum() >= 18 and want["fault_code"].max() == 1
    if case == "unstable observer":
        assert (~want["input_ok"]).sum() > 1000


@needs_kernel
def test_run_step_run_continue_one_flight():
    trace = _hostile_trace(4)
    want = _reference_run(CALIBRATED, trace)
    d = Diagnoser(CALIBRATED, engine="compiled")
    parts = []
    parts.append(d.run({k: v[:2000] for k, v in trace.items()}, dt=0.1))
    steps = [d.step(*(trace[n][i] for n in INPUT_NAMES), 0.1) for i in range(2000, 3500)]
    parts.append({n: np.array([r[n] for r in steps]) for n in OUTPUT_NAMES})
    clone = pickle.loads(pickle.dumps(d))  # FMU state mid-flight
    values = [d.step_values(*(trace[n][i] for n in INPUT_NAMES), 0.1)
              for i in range(3500, 4000)]
    parts.append({n: np.array([v[j] for v in values]) for j, n in enumerate(OUTPUT_NAMES)})
    parts.append(d.run({k: v[4000:] for k, v in trace.items()}, dt=0.1))
    got = {n: np.concatenate([p[n] for p in parts]) for n in OUTPUT_NAMES}
    _assert_same(got, want)
    resumed = clone.run({k: v[3500:] for k, v in trace.items()}, dt=0.1)
    _assert_same(resumed, {n: want[n][3500:] for n in OUTPUT_NAMES})


@needs_kernel
def test_step_records_have_the_streaming_types():
    d = Diagnoser(engine="compiled")
    rec = d.step(50.0, 52.0, 0.3, 0.05, 80.0, 0.04, 500.0, True, 0.1)
    ref = Diagnoser(engine="reference").step(50.0, 52.0, 0.3, 0.05, 80.0, 0.04, 500.0,
                                             True, 0.1)
    assert rec == ref
    assert [type(v) for v in rec.values()] == [type(v) for v in ref.values()]
    assert d._arrays is not None and not d._objects_current  # the kernel did it


@needs_kernel
def test_changed_component_is_picked_up_by_the_next_compiled_step():
    trace = synthetic_flight(duration=200.0, seed=5)
    rows = [[trace[n][i] for n in INPUT_NAMES] for i in range(2000)]
    a, b = Diagnoser(CALIBRATED), Diagnoser(CALIBRATED, engine="reference")
    for d in (a, b):
        for row in rows[:1000]:
            d.step(*row, 0.1)
        d.ekf.v_w += 1.0  # a user's intervention goes through the object
        d.time = d.time + 0.05
    for row in rows[1000:]:
        assert a.step(*row, 0.1) == b.step(*row, 0.1)


@needs_kernel
def test_sample_the_kernel_hands_back_goes_through_the_objects():
    """dt = 0.5 ns puts the clock on a decimal rounding tie (round(5e-10, 9) = 0.0): the
    kernel hands the sample back and the objects do it, with the same result as streaming."""
    trace = synthetic_flight(duration=30.0, seed=6)
    trace = {k: v[:50] for k, v in trace.items()}
    for dt in (5e-10, 0.1):
        want = _reference_run(CALIBRATED, trace) if dt == 0.1 else \
            Diagnoser(CALIBRATED, engine="reference").run(trace, dt=dt)
        d = Diagnoser(CALIBRATED, engine="compiled")
        got = d.run(trace, dt=dt)
        _assert_same(got, want)
    d = Diagnoser(CALIBRATED, engine="compiled")
    rec = d.step(50.0, 52.0, 0.3, 0.05, 80.0, 0.04, 500.0, True, 5e-10)
    assert d._objects_current and rec["input_ok"] and d.time == round(5e-10, 9)


@needs_kernel
@pytest.mark.parametrize("v2", [False, True])
def test_sample_handed_back_mid_trace_replays_from_the_last_snapshot(v2):
    """The trace run saves its state every SNAPSHOT_EVERY samples: a sample handed back in
    the middle of a stretch (the clock passing 4e6 s after 100 samples, where the kernel's
    exact rounding ends) is re-run from the snapshot, and the records and state are the
    streaming objects'."""
    from airspeed_fdi import _diagnoser_kernel as k

    config = CALIBRATED.replace(settle_time=0.0)
    if v2:
        config = config.replace(detection="v2")
    trace = {key: v[:300] for key, v in synthetic_flight(duration=40.0, seed=6).items()}
    start = 4e6 - 10.05  # 100 samples before the kernel's clock limit
    assert 100 % k.SNAPSHOT_EVERY != 0
    fast = Diagnoser(config, engine="compiled")
    ref = Diagnoser(config, engine="reference")
    fast.time = ref.time = start
    got, want = fast.run(trace, dt=0.1), ref.run(trace, dt=0.1)
    _assert_same(got, want)
    assert _components(fast) == _components(ref)


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@pytest.fixture(scope="module")
def settled() -> Diagnoser:
    trace = synthetic_flight(duration=170.0, seed=10)
    d = Diagnoser(CALIBRATED.replace(settle_time=0.0), engine="reference")
    d.run(trace, dt=0.1)
    return d


@needs_kernel
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(finite, finite, finite, finite, finite, finite, finite, st.booleans()),
                min_size=1, max_size=30))
def test_hostile_streams_give_the_references_records(settled, rows):
    ref = copy.deepcopy(settled)
    fast = copy.deepcopy(settled)
    fast.engine = "compiled"
    for row in rows:
        a, b = fast.step(*row, dt=0.1), ref.step(*row, dt=0.1)
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k
    assert _components(fast) == _components(ref)


# ------------------------------------------------------------------ without numba
def test_without_numba_run_falls_back_to_the_streaming_loop():
    code = (
        "import numpy as np\n"
        "from airspeed_fdi import Diagnoser, diagnoser\n"
        "from airspeed_fdi.synthetic import synthetic_flight\n"
        "assert not diagnoser.kernel_available()\n"
        "tr = synthetic_flight(duration=20.0, seed=3)\n"
        "d = Diagnoser()\n"
        "out = d.run(tr, dt=0.1)\n"
        "assert d._arrays is None and out['input_ok'].all() and out['r2'].size == 200\n"
        "try:\n"
        "    Diagnoser(engine='compiled')\n"
        "except ValueError as exc:\n"
        "    assert 'numba is not importable' in str(exc)\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
        "print(repr(float(out['u_hat'][-1])))\n"
    )
    env = {**os.environ, "AIRSPEED_FDI_NO_NUMBA": "1", "PYTHONPATH": ROOT}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    here = Diagnoser(engine="reference").run(synthetic_flight(duration=20.0, seed=3), dt=0.1)
    assert float(proc.stdout.strip()) == here["u_hat"][-1]


@needs_kernel
def test_a_copy_of_the_package_elsewhere_loads_the_compiled_kernels(tmp_path):
    """An FMU unpacks its own copy of the package: the kernels' cache is keyed on their
    sources' content, so the copy loads the compiled code instead of compiling again."""
    import shutil

    from airspeed_fdi import _diagnoser_kernel

    Diagnoser(CALIBRATED.replace(settle_time=1.0)).run(synthetic_flight(duration=5.0), dt=0.1)
    assert "airspeed_fdi-" in _diagnoser_kernel.run_trace._cache._cache_path
    shutil.copytree(os.path.join(ROOT, "airspeed_fdi"), tmp_path / "airspeed_fdi",
                    ignore=shutil.ignore_patterns("__pycache__"))
    code = (
        "from airspeed_fdi import Diagnoser, DiagnoserConfig, _diagnoser_kernel as k\n"
        "from airspeed_fdi.synthetic import synthetic_flight\n"
        f"assert k.__file__.startswith({str(tmp_path)!r}), k.__file__\n"
        "Diagnoser(DiagnoserConfig(settle_time=1.0, gamma1=1e8, gamma2=2e9, gamma3=1e30,\n"
        "          r1_ar1=0.0, r1_ar2=0.0, r2_ar1=0.0, r2_ar2=0.0, r3_ar1=0.0, r3_ar2=0.0)\n"
        "          ).run(synthetic_flight(duration=5.0), dt=0.1)\n"
        "s = k.run_trace.stats\n"
        "print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("AIRSPEED_FDI_NO_NUMBA", None)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    hits, misses = (int(v) for v in proc.stdout.split())
    assert hits >= 1 and misses == 0
