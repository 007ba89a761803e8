"""The native C core (fmu_src/native/adf_core.c) against the numpy library, component by
component, through ctypes: the same inputs, the same outputs.

Tolerances: the C code follows the library's floating-point order, so most quantities agree
to the last bit; the tests allow rel 1e-12 (abs 1e-12 in the residual's unit) for the
transcendental functions (libm against Python's math, which here are the same libm).
Discrete quantities (onsets, counts, sub-steps, flags) must be equal.
"""

from __future__ import annotations

import ctypes as C
import math
import sys

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import core as nc  # noqa: E402

from airspeed_fdi.atmosphere import isa_density  # noqa: E402
from airspeed_fdi.detectors import (  # noqa: E402
    AdaptationDrift,
    AdaptationDriftParams,
    GustIntensity,
    GustIntensityParams,
    MatchedGLRParams,
    PersistentJump,
    PersistentJumpParams,
    RampGLR,
    StepGLR,
    VarianceDrop,
    VarianceDropParams,
    kalman_innovation_signature,
    whiten_signature,
)
from airspeed_fdi.detectors.matched_glr import huber_information  # noqa: E402
from airspeed_fdi.diagnoser import inputs_ok  # noqa: E402
from airspeed_fdi.propeller import PropellerModel  # noqa: E402
from airspeed_fdi.reset import SlopeEstimator  # noqa: E402
from airspeed_fdi.thrust_observer import ThrustObserver  # noqa: E402
from airspeed_fdi.whitening import ARWhitener  # noqa: E402
from airspeed_fdi.wind_ekf import WindEKF, wrap_angle  # noqa: E402

REL = 1e-12
ABS = 1e-12


@pytest.fixture(scope="module")
def core(tmp_path_factory: pytest.TempPathFactory) -> nc.NativeCore:
    try:
        lib = nc.compile_core(tmp_path_factory.mktemp("native_core"))
    except RuntimeError as exc:
        pytest.skip(str(exc))
    return nc.NativeCore(lib)


def close(a: float, b: float, rel: float = REL, abs_: float = ABS) -> bool:
    return nc.is_close(float(a), float(b), rel, abs_)


def arr(*values: float) -> C.Array:
    return (C.c_double * len(values))(*values)


def test_struct_layouts_match_the_library(core: nc.NativeCore) -> None:
    """The ctypes mirrors have the C sizes (a changed header fails here, not silently)."""
    lib = core.lib
    glr = nc.Glr()
    assert lib.adf_glr_init(C.byref(glr), 5, 1.0, arr(0.0, 0.0), 0, 1.345, 0, None) == 0
    assert glr.window == 5 and list(glr.sig[:5]) == [1.0] * 5
    obs = nc.Observer()
    lib.adf_observer_init(C.byref(obs), 70.0, 2.0, 0.66, 0.37, -0.28, 0.5, 0, -0.035, 0.0,
                          1e-5)
    assert obs.mass == 70.0 and obs.theta_uu == -0.035 and math.isnan(obs.u_hat)
    assert set(core.config_fields()) >= {"mass", "gamma1", "r1_sigma", "clog_ratio"}


@given(st.floats(-1000.0, 20000.0))
def test_isa_density(core: nc.NativeCore, h: float) -> None:
    assert close(core.lib.adf_isa_density(h), isa_density(h))


@given(st.floats(-100.0, 100.0, allow_nan=False))
def test_wrap_angle(core: nc.NativeCore, a: float) -> None:
    assert core.lib.adf_wrap_angle(a) == wrap_angle(a)


finite_or_not = st.one_of(st.floats(-200.0, 25000.0), st.just(math.nan), st.just(math.inf))


@given(st.lists(finite_or_not, min_size=7, max_size=7))
def test_inputs_ok(core: nc.NativeCore, v: list[float]) -> None:
    i = nc.Inputs(*v, 1)
    assert bool(core.lib.adf_inputs_ok(C.byref(i), 150.0, 150.0)) == inputs_ok(*v, 150.0,
                                                                               150.0)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_wind_ekf_trace(core: nc.NativeCore, seed: int, gated: bool) -> None:
    """WindEKF.update (5)-(17) over a random flight with holds, GPS gaps and gate hits."""
    rng = np.random.default_rng(seed)
    q, r, x0, p0 = (1e-2, 1e-5, 1e-9), 0.25, (0.0, 0.3, 1.0), (25.0, 3.0, 1e-5)
    py = WindEKF(q=q, r=r, x0=x0, p0=p0)
    c = nc.Ekf()
    core.lib.adf_ekf_init(C.byref(c), arr(*q), r, arr(*x0), arr(*p0))
    psi = 0.0
    for _ in range(300):
        psi += rng.normal(0.0, 0.1)
        vp, vg = 25.0 + rng.normal(0.0, 3.0), 22.0 + rng.normal(0.0, 3.0)
        hold, gps = bool(rng.random() < 0.1), bool(rng.random() > 0.05)
        gate = 2.0 if gated else 0.0
        a = py.update(vp, vg, psi, hold=hold, gps_valid=gps, gate=gate)
        b = core.lib.adf_ekf_update(C.byref(c), vp, vg, psi, hold, gps, gate)
        assert close(a, b)
        assert bool(c.gated) == py.gated
    for name, value in zip(("v_w", "psi_w", "a"), py.x, strict=True):
        assert close(getattr(c, name), value), name
    P = py.P
    for (i, j) in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        assert close(getattr(c, f"p{i}{j}"), P[i, j], abs_=1e-15)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.sampled_from(("one", "two")),
       st.sampled_from((1e-5, 1e-2, 1.0)))
def test_thrust_observer_trace(core: nc.NativeCore, seed: int, model: str, ga: float) -> None:
    """ThrustObserver.update (32)-(37), RK4 with sub-steps, holds, two models; with
    gamma_a = 1 the state diverges and both refuse the same step."""
    rng = np.random.default_rng(seed)
    prop = PropellerModel()
    py = ThrustObserver(70.0, 2.0, prop, 0.5, model=model, theta_uu0=-0.035,
                        theta_uualpha0=0.01, adaptation_gain=ga)
    c = nc.Observer()
    core.lib.adf_observer_init(C.byref(c), 70.0, 2.0, prop.diameter, prop.k_t0, prop.k_t1,
                               0.5, 0 if model == "one" else 1, -0.035, 0.01, ga)
    out = C.c_double()
    for _ in range(200):
        vp, th = 30.0 + rng.normal(0.0, 2.0), rng.normal(0.0, 0.05)
        n, dt = 80.0 + rng.normal(0.0, 5.0), float(rng.choice([0.1, 0.1, 0.35]))
        rho, al, hold = isa_density(float(rng.uniform(0, 3000))), rng.normal(0.05, 0.02), \
            bool(rng.random() < 0.1)
        rc = core.lib.adf_observer_update(C.byref(c), vp, th, n, dt, rho, al, hold,
                                          C.byref(out))
        try:
            a = py.update(vp, th, n, dt, rho, al, hold=hold)
        except ValueError:  # the state would become non-finite: both refuse
            assert rc == -1
            break
        assert rc == 0
        assert close(a, out.value)
        assert c.last_substeps == py.last_substeps
    for name in ("u_hat", "theta_uu", "theta_uualpha", "v_thrust"):
        assert close(getattr(c, name), getattr(py, name), rel=1e-11), name


@given(st.lists(st.floats(-50.0, 50.0), min_size=1, max_size=60),
       st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_whitener(core: nc.NativeCore, xs: list[float], a1: float, a2: float) -> None:
    py = ARWhitener((a1, a2))
    c = nc.Whitener()
    core.lib.adf_whitener_init(C.byref(c), a1, a2)
    for x in xs:
        assert core.lib.adf_whitener_update(C.byref(c), x) == py.update(x)


@given(st.integers(3, 40), st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=120),
       st.floats(0.01, 1.0))
def test_slope(core: nc.NativeCore, window: int, rs: list[float], dt: float) -> None:
    """SlopeEstimator (47): slope and level, with the periodic re-anchoring."""
    py = SlopeEstimator(window)
    c = nc.Slope()
    core.lib.adf_slope_init(C.byref(c), window)
    t = 0.0
    for r in rs:
        t = round(t + dt, 9)
        a = py.update(t, r)
        b = core.lib.adf_slope_update(C.byref(c), t, r)
        assert close(a, b, abs_=1e-9) and close(c.level, py.level, abs_=1e-9)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.sampled_from(("step", "ramp", "kf")),
       st.sampled_from(("gauss", "huber", "cauchy")), st.integers(3, 120))
def test_matched_glr(core: nc.NativeCore, seed: int, shape: str, robust: str,
                     window: int) -> None:
    """StepGLR / RampGLR / innovation-signature GLR: statistic, estimate, onset."""
    rng = np.random.default_rng(seed)
    ar = (0.4, 0.3)
    if shape == "kf":
        sig = whiten_signature(kalman_innovation_signature(0.18, window), ar)
        params = MatchedGLRParams(window=window, sigma=0.3, ar=ar, robust=robust,
                                  signature=tuple(sig))
        py = StepGLR(params)
        code, c_sig = 2, (C.c_double * window)(*sig)
    else:
        params = MatchedGLRParams(window=window, sigma=0.3, ar=ar, robust=robust)
        py = (StepGLR if shape == "step" else RampGLR)(params)
        code, c_sig = (0 if shape == "step" else 1), None
    c = nc.Glr()
    assert core.lib.adf_glr_init(C.byref(c), window, 0.3, arr(*ar),
                                 ("gauss", "huber", "cauchy").index(robust), 1.345, code,
                                 c_sig) == 0
    xs = rng.normal(0.0, 0.3, 250) + np.where(np.arange(250) > 120, 1.0, 0.0)
    for x in xs:
        a = py.update(float(x))
        b = core.lib.adf_glr_update(C.byref(c), float(x))
        assert close(a, b, rel=1e-11)
        assert c.onset == py.onset
        assert close(c.estimate, py.estimate, rel=1e-11, abs_=1e-12)


def glr_pair(core: nc.NativeCore, shape: str, window: int, ar: tuple[float, float],
             gain: float = 0.18) -> tuple[StepGLR | RampGLR, nc.Glr]:
    """The library's GLR and a fresh native one (Huber, sigma 0.3): step, ramp, the
    innovation signature of ``gain`` ("kf") or an explicit non-geometric one ("explicit")."""
    sig = None
    if shape == "kf":
        sig = whiten_signature(kalman_innovation_signature(gain, window), ar)
    elif shape == "explicit":
        sig = whiten_signature(1.0 / (1.0 + np.arange(window, dtype=float)), ar)
    params = MatchedGLRParams(window=window, sigma=0.3, ar=ar, robust="huber",
                              signature=() if sig is None else tuple(sig))
    py = RampGLR(params) if shape == "ramp" else StepGLR(params)
    c = nc.Glr()
    code = {"step": 0, "ramp": 1}.get(shape, 2)
    c_sig = None if sig is None else (C.c_double * window)(*sig)
    assert core.lib.adf_glr_init(C.byref(c), window, 0.3, arr(*ar), 1, 1.345, code,
                                 c_sig) == 0
    return py, c


@pytest.mark.parametrize(("shape", "gain", "tail", "rebase"),
                         [("step", 0.18, 1, 64), ("ramp", 0.18, 1, 64), ("kf", 0.18, 2, 20),
                          ("kf", 0.05, 2, 64), ("kf", 1.0, 0, 0), ("kf", 0.6, 0, 0),
                          ("explicit", 0.18, 0, 0)])
def test_glr_tail_kinds(core: nc.NativeCore, shape: str, gain: float, tail: int,
                        rebase: int) -> None:
    """adf_glr_init's choice of loop: the step and ramp signatures are affine from age 2 on
    (tail 1, prefix sums restarted every ADF_GLR_REBASE = 64 samples), the innovation
    signatures geometric (tail 2: restarted where (1 - K)^-rebase <= 64, K = 0.18: 20
    samples) unless 1 - K <= 0.59; any other explicit signature keeps the running sums."""
    _, c = glr_pair(core, shape, 100, (0.5438, 0.3057), gain)
    assert (c.tail, c.rebase) == (tail, rebase)


@pytest.mark.parametrize("shape", ["step", "ramp", "kf", "explicit"])
def test_matched_glr_long_trace(core: nc.NativeCore, shape: str) -> None:
    """4 000 samples at the v2 preset's windows (100 / 300 samples) and R1's whitening: a
    step fault held for 1 000 samples (psi clipped: the prefix sums at their largest), a
    ramp, and a run of exact zeros longer than the window after data, where the library's l
    is 0 at every onset (the statistic must be exactly 0 and the onset 0 there, not round-
    off at some other onset).  Statistic and estimate rel 1e-11, onsets equal."""
    window = 300 if shape == "ramp" else 100
    py, c = glr_pair(core, shape, window, (0.5438, 0.3057))
    rng = np.random.default_rng(11)
    k = np.arange(4000)
    xs = (rng.normal(0.0, 0.3, k.size) + np.where((k > 500) & (k < 1500), 3.0, 0.0)
          + np.clip((k - 2000) * 0.004, 0.0, 2.0) * (k < 2600))
    xs[2800:3200] = 0.0
    for j, x in enumerate(xs):
        a = py.update(float(x))
        b = core.lib.adf_glr_update(C.byref(c), float(x))
        assert close(a, b, rel=1e-11), j
        assert c.onset == py.onset, j
        assert close(c.estimate, py.estimate, rel=1e-11, abs_=1e-12), j
        if a == 0.0:
            assert b == 0.0, j


def jump_trace(rng: np.random.Generator, span: int, sigma: float) -> np.ndarray:
    """Gaussian noise of std sigma with heavy-tailed spikes (one sample each, none within
    ``span`` samples of the first step: that one must pass), a slow drift and three steps
    of 10-15 sigma of either sign, ``span + 50`` samples apart (each step alone in the
    detector's window of ``span`` samples)."""
    gap = span + 50
    n = 4 * gap
    x = sigma * (rng.normal(0.0, 1.0, n) + np.cumsum(rng.normal(0.0, 0.02, n)))
    spikes = rng.integers(0, n, n // 20)
    spikes = spikes[np.abs(spikes - gap) > span]
    x[spikes] += 3.0 * sigma * rng.standard_cauchy(spikes.size)
    for k in (1, 2, 3):
        x[k * gap:] += rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 15.0) * sigma
    return x


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1), st.integers(1, nc.MAX_JUMP), st.integers(1, nc.MAX_JUMP),
       st.floats(0.05, 2.0))
def test_persistent_jump(core: nc.NativeCore, seed: int, persist: int, reference: int,
                         sigma: float) -> None:
    """PersistentJump: statistic, estimate and onset at every sample, through spikes and
    steps, for every persist / reference span the core takes; reset forgets every sample."""
    rng = np.random.default_rng(seed)
    py = PersistentJump(PersistentJumpParams(persist=persist, reference=reference,
                                             sigma=sigma))
    c = nc.Jump()
    assert core.lib.adf_jump_init(C.byref(c), persist, reference, sigma) == 0
    assert (c.persist, c.reference, c.sigma) == (persist, reference, sigma)
    xs = jump_trace(rng, persist + reference, sigma)
    for _ in range(2):  # fresh, then after reset
        fired = 0
        for x in xs:
            a = py.update(float(x))
            b = core.lib.adf_jump_update(C.byref(c), float(x))
            assert close(a, b) and close(c.statistic, py.statistic)
            assert close(c.estimate, py.estimate)
            assert (c.onset, c.count) == (py.onset, py.count)
            fired += a > 4.5  # a gap of 3 sigma between the windows
        assert fired > 0, "the trace's steps must move the statistic"
        py.reset()
        core.lib.adf_jump_reset(C.byref(c))
        assert (c.count, c.onset, c.statistic, c.estimate) == (0, 0, 0.0, 0.0)


def test_persistent_jump_closed_form(core: nc.NativeCore) -> None:
    """A step of 2 after a flat level: J = 2 / sigma once p samples hold it, onset p - 1;
    a one-sample spike passes neither entering the p newest (their minimum) nor leaving
    for the reference (its maximum); a non-finite sample is not fed (the library refuses
    it: ValueError)."""
    c = nc.Jump()
    assert core.lib.adf_jump_init(C.byref(c), 3, 4, 0.5) == 0
    for x in (1.0,) * 6 + (25.0,) + (1.0,) * 7:  # the spike through both windows
        assert core.lib.adf_jump_update(C.byref(c), x) == 0.0
    for x in (3.0,) * 3:
        stat = core.lib.adf_jump_update(C.byref(c), x)
    assert stat == 0.5 * 4.0 ** 2 and c.estimate == 2.0 and c.onset == 2
    # the step reaches the reference window: no gap; then down to 0.5, seen once the
    # p newest are all 0.5 and the reference all 3: a gap of -2.5
    for x, want in ((3.0, 0.0), (0.5, 0.0), (0.5, 0.0), (0.5, 0.5 * 5.0 ** 2)):
        assert core.lib.adf_jump_update(C.byref(c), x) == want
    assert c.estimate == -2.5 and c.onset == 2
    core.lib.adf_jump_update(C.byref(c), math.nan)
    assert c.statistic == 12.5 and c.count == 7 and c.window[6] == 0.5
    with pytest.raises(ValueError, match="PersistentJump: sample must be a finite number"):
        PersistentJump().update(math.nan)
    for bad in ((0, 3, 1.0), (3, 0, 1.0), (nc.MAX_JUMP + 1, 3, 1.0), (3, nc.MAX_JUMP + 1, 1.0),
                (3, 3, 0.0)):
        assert core.lib.adf_jump_init(C.byref(c), *bad) == -1, bad


@given(st.integers(0, 2**32 - 1), st.integers(0, 1300))
def test_pairwise_sum_has_numpys_bits(core: nc.NativeCore, seed: int, n: int) -> None:
    """adf_pairwise_sum: np.add.reduce's order (the block edges 8 and 128 and the halving
    included), so the drift's means equal ndarray.mean to the bit."""
    x = np.random.default_rng(seed).normal(-0.03, 0.01, n)
    got = core.lib.adf_pairwise_sum(x.ctypes.data_as(C.POINTER(C.c_double)), n)
    assert got == float(np.add.reduce(x))
    if n:
        assert got / n == float(x.mean())


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.integers(0, 200),
       st.integers(1, 300), st.floats(1e-5, 1e-2))
def test_adaptation_drift(core: nc.NativeCore, seed: int, average: int, extra: int,
                          reference: int, sigma: float) -> None:
    """AdaptationDrift: statistic, estimate, onset and count at every sample, exactly (the
    same means in the same order), the reference span's mean as drift_reference takes it;
    a random walk with a ramp; reset forgets every sample."""
    rng = np.random.default_rng(seed)
    horizon = average + extra
    params = AdaptationDriftParams(average=average, horizon=horizon, reference=reference,
                                   sigma=sigma)
    py = AdaptationDrift(params)
    c = nc.Drift()
    assert core.lib.adf_drift_init(C.byref(c), average, horizon, reference, sigma) == 0
    n = 2 * (horizon + reference) + 50
    k = np.arange(n)
    xs = -0.022 + np.cumsum(rng.normal(0.0, 2e-4, n)) + np.clip(k - n // 2, 0, None) * 1e-5
    for _ in range(2):  # fresh, then after reset
        for x in xs:
            a = py.update(float(x))
            b = core.lib.adf_drift_update(C.byref(c), float(x))
            assert a == b and c.estimate == py.estimate
            assert (c.onset, c.count) == (py.onset, py.count)
            if py.count == py.window.size:
                assert core.lib.adf_drift_reference(C.byref(c)) == \
                    float(py.window[horizon:].mean())
        assert py.statistic > 0.0
        py.reset()
        core.lib.adf_drift_reset(C.byref(c))
        assert (c.count, c.onset, c.statistic, c.estimate) == (0, 0, 0.0, 0.0)


def test_adaptation_drift_closed_form_and_limits(core: nc.NativeCore) -> None:
    """The library's hand-computed case; a non-finite sample is not fed (the library
    refuses it); spans the library refuses, or beyond the core's ring of ADF_MAX_DRIFT =
    4096 samples, are refused by adf_drift_init."""
    c = nc.Drift()
    assert core.lib.adf_drift_init(C.byref(c), 2, 3, 2, 0.5) == 0
    for x in (1.0, 2.0, 3.0, 4.0):
        assert core.lib.adf_drift_update(C.byref(c), x) == 0.0
    assert core.lib.adf_drift_update(C.byref(c), 6.0) == 0.5 * (3.5 / 0.5) ** 2
    assert (c.estimate, c.onset) == (3.5, 3)
    core.lib.adf_drift_update(C.byref(c), math.nan)
    assert c.count == 5 and c.estimate == 3.5
    with pytest.raises(ValueError, match="AdaptationDrift: sample must be a finite"):
        AdaptationDrift().update(math.nan)
    assert core.lib.adf_drift_init(C.byref(c), 1, nc.MAX_DRIFT - 1, 1, 1e-3) == 0
    for bad in ((0, 3, 2, 1.0), (4, 3, 2, 1.0), (1, 3, 0, 1.0), (1, 3, 2, 0.0),
                (1, nc.MAX_DRIFT, 1, 1e-3)):
        assert core.lib.adf_drift_init(C.byref(c), *bad) == -1, bad


def test_huber_information(core: nc.NativeCore) -> None:
    for c in (0.5, 1.345, 3.0):
        assert close(core.lib.adf_huber_information(c), huber_information(c))


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.floats(1.0, 100.0), st.floats(1.0, 5.0), st.booleans())
def test_gust_intensity(core: nc.NativeCore, seed: int, tau: float, clip: float,
                        difference: bool) -> None:
    rng = np.random.default_rng(seed)
    py = GustIntensity(GustIntensityParams(tau=tau, sigma_ref=0.4, clip=clip,
                                           difference=difference))
    c = nc.Gust()
    core.lib.adf_gust_init(C.byref(c), tau, 0.4, clip, difference)
    for x in 25.0 + rng.normal(0.0, 1.0, 300) * np.linspace(0.2, 3.0, 300):
        assert close(core.lib.adf_gust_update(C.byref(c), float(x)), py.update(float(x)))
        assert close(core.lib.adf_gust_factor(C.byref(c)), py.factor)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.integers(1, 12), st.booleans())
def test_variance_drop(core: nc.NativeCore, seed: int, external: bool, block: int,
                       difference: bool) -> None:
    """VarianceDrop, self-referenced and against an external reference (the clog test)."""
    rng = np.random.default_rng(seed)
    p = VarianceDropParams(window=40, min_samples=5, sigma_ref=0.5, reference_tau=30.0,
                           freeze_llr=5.0, difference=difference, block=block,
                           reference="external" if external else "self",
                           reference_gain=1.2, reference_clip=2.0 if external else 0.0)
    py = VarianceDrop(p)
    c = nc.VDrop()
    assert core.lib.adf_vdrop_init(C.byref(c), 40, 5, 0.5, 30.0, 5.0, difference, block,
                                   external, 1.2, 2.0 if external else 0.0) == 0
    n = 600
    drop = np.where(np.arange(n) > 350, 0.2, 1.0)
    xs = 25.0 + rng.normal(0.0, 0.5, n) * drop
    ys = 22.0 + rng.normal(0.0, 0.5, n)
    for x, y in zip(xs, ys, strict=True):
        if external:
            py.set_reference(float(y))
        a = py.update(float(x))
        b = core.lib.adf_vdrop_update(C.byref(c), float(x), float(y))
        assert close(a, b, rel=1e-11, abs_=1e-11)
        assert c.onset == py.onset
        assert close(c.estimate, py.estimate, rel=1e-11)
