"""Tests of the Cauchy GLRT (39)-(42): MLE, statistic, streaming detector."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import optimize, stats

from airspeed_fdi import glrt
from airspeed_fdi.glrt import (
    SATURATION,
    CauchyGLRT,
    cauchy_glr,
    cauchy_log_glr,
    cauchy_mle,
    cauchy_mle_info,
)

BACKENDS = ["reference"] + (["numba"] if glrt.kernel_available() else [])


def _tight_fmin(func, x0, args=(), disp=0):  # noqa: ANN001, ANN202
    return optimize.fmin(func, x0, args=args, xtol=1e-13, ftol=1e-15, maxiter=20000,
                         maxfun=40000, disp=0)


def _nll(theta: np.ndarray, x: np.ndarray) -> float:
    return -float(np.sum(stats.cauchy.logpdf(x, theta[0], math.exp(theta[1]))))


def _cauchy(n: int, seed: int, loc: float = 0.0, scale: float = 1.0) -> np.ndarray:
    return stats.cauchy.rvs(loc=loc, scale=scale, size=n, random_state=seed)


# ------------------------------------------------------------------ MLE
@pytest.mark.parametrize(("n", "seed", "loc", "scale"),
                         [(25, 1, 0.0, 1.0), (25, 2, 3.0, 0.2), (10, 3, -1.0, 5.0),
                          (200, 4, 0.5, 0.01), (5, 5, 0.0, 1.0)])
def test_mle_matches_scipy_fit(n: int, seed: int, loc: float, scale: float) -> None:
    x = _cauchy(n, seed, loc, scale)
    x0, beta = cauchy_mle(x)
    loc_s, scale_s = stats.cauchy.fit(x, optimizer=_tight_fmin)
    assert x0 == pytest.approx(loc_s, rel=1e-6, abs=1e-6 * scale_s)
    assert beta == pytest.approx(scale_s, rel=1e-6)


@pytest.mark.parametrize("seed", range(6))
def test_mle_matches_minimize(seed: int) -> None:
    x = _cauchy(25, 100 + seed, loc=0.3 * seed, scale=0.5 + seed)
    fit = cauchy_mle_info(x)
    assert fit.converged and fit.method == "newton"
    res = optimize.minimize(_nll, [np.median(x), 0.0], args=(x,), method="BFGS",
                            options={"gtol": 1e-12})
    assert fit.x0 == pytest.approx(res.x[0], rel=1e-6, abs=1e-6 * fit.beta)
    assert fit.beta == pytest.approx(math.exp(res.x[1]), rel=1e-6)
    # a stationary point: the score (gradient of (40)'s log-likelihood) vanishes
    d = x - fit.x0
    q = fit.beta**2 + d * d
    assert abs(np.sum(2 * d / q)) * fit.beta < 1e-9 * x.size
    assert abs(x.size - 2 * fit.beta**2 * np.sum(1 / q)) < 1e-9 * x.size


def test_mle_equivariance() -> None:
    x = _cauchy(25, 7)
    x0, beta = cauchy_mle(x)
    x0b, betab = cauchy_mle(-3.0 * x + 10.0)
    assert x0b == pytest.approx(-3.0 * x0 + 10.0, rel=1e-9)
    assert betab == pytest.approx(3.0 * beta, rel=1e-9)
    # permutation invariance
    assert cauchy_mle(x[::-1]) == pytest.approx((x0, beta), rel=1e-12)


def test_warm_start_equals_cold_start() -> None:
    x = _cauchy(25, 8, loc=1.0, scale=0.3)
    cold = cauchy_mle_info(x)
    for x0_init, beta_init in ((0.0, 1.0), (5.0, 0.01), (-20.0, 50.0), (cold.x0, cold.beta)):
        warm = cauchy_mle_info(x, x0_init=x0_init, beta_init=beta_init)
        assert warm.converged
        assert warm.x0 == pytest.approx(cold.x0, rel=1e-9, abs=1e-12)
        assert warm.beta == pytest.approx(cold.beta, rel=1e-9)
    assert cauchy_mle_info(x, cold.x0, cold.beta).iterations <= 2


def test_degenerate_constant_window() -> None:
    fit = cauchy_mle_info([2.5] * 25)
    assert fit.method == "degenerate" and fit.x0 == 2.5
    assert fit.beta == pytest.approx(1e-9 * 2.5, rel=1e-12)  # floor: 1e-9 * |x|
    zeros = cauchy_mle_info(np.zeros(10))
    assert zeros.x0 == 0.0 and 0.0 < zeros.beta <= 1e-9
    assert cauchy_glr(np.zeros(10)) == 1.0
    # a constant non-zero window is overwhelming evidence of an offset: saturates
    assert cauchy_glr([2.5] * 25) == SATURATION


def test_degenerate_majority_equal() -> None:
    x = np.r_[np.full(13, 0.7), _cauchy(12, 9)]
    fit = cauchy_mle_info(x)
    assert fit.method == "degenerate" and fit.x0 == 0.7 and fit.beta > 0
    assert math.isfinite(cauchy_log_glr(x))


def test_two_distinct_values() -> None:
    # two values, N/2 each: the likelihood is maximal on the half circle
    # (x0 - 0)(x0 - 1) + beta^2 = 0, which ends at the edge (0, beta -> 0) reported
    fit = cauchy_mle_info([0.0, 0.0, 1.0, 1.0])
    assert fit.method == "degenerate" and fit.x0 == 0.0 and 0.0 < fit.beta <= 1e-9
    ll_edge = np.sum(stats.cauchy.logpdf([0.0, 0.0, 1.0, 1.0], 0.0, fit.beta))
    ll_mid = np.sum(stats.cauchy.logpdf([0.0, 0.0, 1.0, 1.0], 0.5, 0.5))
    assert ll_edge == pytest.approx(ll_mid, rel=1e-9)
    # exactly half equal, the rest spread: the edge beats the interior
    x = np.array([0.0, 0.0, 1.0, 5.0])
    fit = cauchy_mle_info(x)
    assert fit.method == "degenerate" and fit.x0 == 0.0
    res = optimize.minimize(_nll, [0.5, math.log(0.5)], args=(x,), method="Nelder-Mead")
    assert -res.fun <= np.sum(stats.cauchy.logpdf(x, 0.0, fit.beta)) + 1e-9
    fit3 = cauchy_mle_info([0.0, 1.0, 1.0, 0.0, 1.0])  # 3 of 5 equal: degenerate
    assert fit3.method == "degenerate" and fit3.x0 == 1.0
    assert math.isfinite(cauchy_glr([0.0, 0.0, 1.0, 1.0]))


def test_huge_outlier() -> None:
    x = _cauchy(25, 10, scale=0.2)
    x0, beta = cauchy_mle(x)
    y = x.copy()
    y[3] = 1e12
    x0y, betay = cauchy_mle(y)
    assert abs(x0y - x0) < 0.2 and 0.5 < betay / beta < 2.0  # an outlier barely moves it
    assert math.isfinite(cauchy_glr(y)) and cauchy_glr(y) >= 1.0
    y[5] = -1e12
    assert math.isfinite(cauchy_glr(y))


def test_extreme_magnitudes() -> None:
    for x in ([1e308, -1e308, 5e-324], [1e-300, 2e-300, -1e-300, 5e-301],
              [1.7e308, 1.7e308, 1.0]):
        x0, beta = cauchy_mle(x)
        assert math.isfinite(x0) and math.isfinite(beta) and beta > 0
        assert 1.0 <= cauchy_glr(x) <= SATURATION
        assert math.isfinite(cauchy_glr(x, null_scale="refit"))


# ------------------------------------------------------------------ statistic (42)
def _direct_lg(x: np.ndarray, x0: float, beta: float, beta0: float | None = None) -> float:
    """(42) as a direct product of (40) densities."""
    b0 = beta if beta0 is None else beta0
    num = np.prod(stats.cauchy.pdf(x, x0, beta))
    den = np.prod(stats.cauchy.pdf(x, 0.0, b0))
    return float(num / den)


@pytest.mark.parametrize("seed", range(5))
def test_glr_equals_direct_product(seed: int) -> None:
    x = _cauchy(8, 200 + seed, loc=0.5 * seed, scale=0.7)
    x0, beta = cauchy_mle(x)
    assert cauchy_glr(x) == pytest.approx(_direct_lg(x, x0, beta), rel=1e-10)
    assert cauchy_glr(x, x0, beta) == pytest.approx(_direct_lg(x, x0, beta), rel=1e-10)
    # given (x0, beta): any values, not just the MLE (closed form, no clipping when > 1)
    assert cauchy_glr(x, 0.1, 2.0) == pytest.approx(max(1.0, _direct_lg(x, 0.1, 2.0)),
                                                     rel=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_refit_glr_equals_direct_product(seed: int) -> None:
    x = _cauchy(8, 300 + seed, loc=0.5 * seed, scale=0.7)
    x0, beta = cauchy_mle(x)
    res = optimize.minimize_scalar(
        lambda s: -np.sum(stats.cauchy.logpdf(x, 0.0, math.exp(s))),
        bracket=(math.log(beta) - 1, math.log(beta) + 1), tol=1e-14)
    beta0 = math.exp(res.x)
    expected = _direct_lg(x, x0, beta, beta0)
    assert cauchy_glr(x, null_scale="refit") == pytest.approx(expected, rel=1e-8)
    # the refit null fits H0 better, so its ratio is never larger than the paper's
    assert cauchy_glr(x, null_scale="refit") <= cauchy_glr(x) * (1 + 1e-12)


def test_log_glr_closed_form() -> None:
    x = np.array([0.3, -0.2, 1.5])
    expected = np.sum(np.log(0.25 + x**2)) - np.sum(np.log(0.25 + (x - 0.4) ** 2))
    assert cauchy_log_glr(x, 0.4, 0.5) == pytest.approx(expected, rel=1e-13)


def test_saturation() -> None:
    x = 1e6 + _cauchy(25, 11, scale=0.01)  # log L_G ~ 25 * 2 ln(1e8) > ln(1e300)
    assert cauchy_log_glr(x) == pytest.approx(math.log(1e300), rel=1e-15)
    assert cauchy_glr(x) == SATURATION
    # refit: beta_0 ~ 1e6 absorbs part of the offset, log L_G ~ 25 ln(1e8): not saturated
    assert 1e150 < cauchy_glr(x, null_scale="refit") < SATURATION
    y = 1e12 + _cauchy(25, 11, scale=0.01)  # log L_G ~ 25 ln(1e14) > ln(1e300)
    assert cauchy_glr(y, null_scale="refit") == SATURATION


def test_glr_at_least_one_for_centred_noise() -> None:
    for seed in range(20):
        x = _cauchy(25, 400 + seed)
        assert cauchy_glr(x) >= 1.0
        assert cauchy_glr(x, null_scale="refit") >= 1.0


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="x: empty"):
        cauchy_mle([])
    with pytest.raises(ValueError, match="x: samples must be finite"):
        cauchy_glr([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="null_scale: 'h0'"):
        cauchy_glr([1.0, 2.0, 3.0], null_scale="h0")
    with pytest.raises(ValueError, match="beta: must be finite and > 0"):
        cauchy_glr([1.0, 2.0, 3.0], 0.0, -1.0)
    with pytest.raises(ValueError, match="max_iter"):
        cauchy_mle([1.0, 2.0, 3.0], max_iter=0)


# ------------------------------------------------------------------ streaming detector
def _stream(n: int = 600, seed: int = 12, step_at: int = 300, step: float = 4.0) -> np.ndarray:
    x = _cauchy(n, seed, scale=0.5)
    x[step_at:] += step
    return x


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("null_scale", ["h1", "refit"])
def test_streaming_equals_batch(backend: str, null_scale: str) -> None:
    x = _stream(200)
    det = CauchyGLRT(25, null_scale=null_scale, backend=backend)
    for i, r in enumerate(x):
        stat = det.update(r)
        window = x[max(0, i - 24): i + 1]
        assert det.n == window.size
        if window.size < 3:
            assert stat == 1.0
            continue
        np.testing.assert_array_equal(det.samples(), window)
        assert det.log_statistic == pytest.approx(
            cauchy_log_glr(window, null_scale=null_scale), rel=1e-9, abs=1e-9)
        assert (det.x0, det.beta) == pytest.approx(cauchy_mle(window), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_streaming_detects_step(backend: str) -> None:
    x = _stream()
    det = CauchyGLRT(25, backend=backend)
    stats_ = np.array([det.update(r) for r in x])
    assert np.all(stats_ >= 1.0)
    assert np.max(stats_[30:300]) < 1e4
    assert np.min(stats_[330:]) > 1e6  # a 4 m/s step on 0.5 m/s noise


@pytest.mark.parametrize("backend", BACKENDS)
def test_streaming_pickle_deepcopy_reset(backend: str) -> None:
    x = _stream(120)
    det = CauchyGLRT(25, backend=backend)
    for r in x[:80]:
        det.update(r)
    clone = pickle.loads(pickle.dumps(det))
    deep = copy.deepcopy(det)
    a = [det.update(r) for r in x[80:]]
    assert [clone.update(r) for r in x[80:]] == a
    assert [deep.update(r) for r in x[80:]] == a
    det.reset()
    assert det.n == 0 and det.statistic == 1.0 and det.beta == 0.0
    assert det.update(1.0) == 1.0 and det.update(2.0) == 1.0


def test_streaming_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="window: must be an integer >= 3"):
        CauchyGLRT(2)
    with pytest.raises(ValueError, match="window"):
        CauchyGLRT(25.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="null_scale"):
        CauchyGLRT(25, null_scale="x")
    with pytest.raises(ValueError, match="backend"):
        CauchyGLRT(25, backend="gpu")
    det = CauchyGLRT(5)
    for r in (0.1, -0.2, 0.3):
        det.update(r)
    before = det.samples()
    with pytest.raises(ValueError, match="r: residual sample must be finite"):
        det.update(float("inf"))
    np.testing.assert_array_equal(det.samples(), before)
    assert det.n == 3


# ------------------------------------------------------------------ hypothesis properties
hostile = st.floats(allow_nan=False, allow_infinity=False)
moderate = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(hostile, min_size=1, max_size=30))
def test_property_mle_finite(x: list[float]) -> None:
    x0, beta = cauchy_mle(x)
    assert math.isfinite(x0) and math.isfinite(beta) and beta > 0.0
    assert min(x) <= x0 <= max(x)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(hostile, min_size=1, max_size=30), st.sampled_from(["h1", "refit"]))
def test_property_glr_bounded(x: list[float], null_scale: str) -> None:
    lg = cauchy_glr(x, null_scale=null_scale)
    assert 1.0 <= lg <= SATURATION


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(hostile, moderate), min_size=1, max_size=50),
       st.integers(min_value=3, max_value=12), st.sampled_from(["h1", "refit"]))
def test_property_streaming(x: list[float], window: int, null_scale: str) -> None:
    det = CauchyGLRT(window, null_scale=null_scale, backend="reference")
    for r in x:
        stat = det.update(r)
        assert 1.0 <= stat <= SATURATION
        assert math.isfinite(det.x0) and math.isfinite(det.beta)


# ------------------------------------------------------------------ numba kernel == reference
needs_kernel = pytest.mark.skipif(not glrt.kernel_available(), reason="numba kernel unavailable")


def test_kernel_constants_mirror_reference() -> None:
    from airspeed_fdi import _glrt_kernel as k

    assert k.BETA_REL_FLOOR == glrt.BETA_REL_FLOOR
    assert k.BETA_ABS_FLOOR == glrt.BETA_ABS_FLOOR
    assert k.MAX_STEP_LOG_BETA == glrt._MAX_STEP_LOG_BETA
    assert k.HALVINGS == glrt._HALVINGS
    assert k.GRAD_TOL == glrt._GRAD_TOL
    assert k.EDGE_SLACK == glrt._EDGE_SLACK
    assert k.METHODS == glrt._METHODS


def _scaled_loglik(window: np.ndarray, x0: float, beta: float) -> float:
    scale = glrt._pow2_scale(window)
    return glrt._loglik(window / scale, x0 / scale, max(beta / scale, glrt.BETA_ABS_FLOOR))


def _assert_same_run(x: np.ndarray | list[float], window: int, null_scale: str,
                     params: bool = True) -> None:
    """Kernel and reference agree on the statistic; on (x0, beta) too if ``params``, else
    on the likelihood they reach (hostile windows can be flat in beta to round-off)."""
    ker = CauchyGLRT(window, null_scale=null_scale, backend="numba")
    ref = CauchyGLRT(window, null_scale=null_scale, backend="reference")
    for r in x:
        a, b = ker.update(r), ref.update(r)
        assert a == pytest.approx(b, rel=1e-9)
        assert ker.log_statistic == pytest.approx(ref.log_statistic, rel=1e-9, abs=1e-12)
        if ref.n < 3:
            continue
        if params:
            assert ker.x0 == pytest.approx(ref.x0, rel=1e-9, abs=1e-9 * ref.beta)
            assert ker.beta == pytest.approx(ref.beta, rel=1e-9)
            assert ker.beta0 == pytest.approx(ref.beta0, rel=1e-9)
        else:
            w = ref.samples()
            ll_ref = _scaled_loglik(w, ref.x0, ref.beta)
            assert _scaled_loglik(w, ker.x0, ker.beta) == pytest.approx(
                ll_ref, rel=1e-9, abs=1e-9 * w.size)


def _hard_stream(seed: int, n: int = 400) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = 0.5 * rng.standard_cauchy(n)
    x[n // 3:] += 3.0  # step fault (45)
    x[2 * n // 3:] += np.linspace(0, 5, n - 2 * n // 3)  # ramp (46)
    x[rng.integers(0, n, 5)] = 1e12 * rng.choice([-1, 1], 5)  # huge outliers
    x[50:80] = 0.25  # held (constant) residual: degenerate windows
    x[100:110] = np.tile([0.0, 1.0], 5)
    return x


@needs_kernel
@pytest.mark.parametrize("null_scale", ["h1", "refit"])
@pytest.mark.parametrize(("seed", "window"), [(0, 25), (1, 25), (2, 3), (3, 10), (4, 50)])
def test_kernel_equals_reference(seed: int, window: int, null_scale: str) -> None:
    _assert_same_run(_hard_stream(seed), window, null_scale)


@needs_kernel
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(hostile, moderate, st.sampled_from([0.0, 1.0, -1.0, 1e12])),
                min_size=1, max_size=60),
       st.integers(min_value=3, max_value=12), st.sampled_from(["h1", "refit"]))
def test_property_kernel_equals_reference(x: list[float], window: int, null_scale: str) -> None:
    _assert_same_run(x, window, null_scale, params=False)


@needs_kernel
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(min_value=-50.0, max_value=50.0), min_size=1, max_size=80),
       st.integers(min_value=3, max_value=30), st.sampled_from(["h1", "refit"]))
def test_property_kernel_equals_reference_params(x: list[float], window: int,
                                                 null_scale: str) -> None:
    # residual-like values (m/s, rounded to 1e-3 as telemetry is): well-posed windows
    _assert_same_run(np.round(x, 3), window, null_scale, params=True)


@needs_kernel
def test_state_resumes_across_backends(monkeypatch: pytest.MonkeyPatch) -> None:
    x = _stream(150)
    det = CauchyGLRT(25)
    for r in x[:100]:
        det.update(r)
    blob = pickle.dumps(det)
    expected = [det.update(r) for r in x[100:]]
    monkeypatch.setattr(glrt, "_KERNEL", None)  # as in an environment without numba
    resumed = pickle.loads(blob)
    got = [resumed.update(r) for r in x[100:]]
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert not glrt.kernel_available()
    with pytest.raises(ValueError, match="backend: 'numba' requested"):
        CauchyGLRT(25, backend="numba")


def test_no_numba_env_var() -> None:
    import subprocess
    import sys

    code = ("import airspeed_fdi.glrt as g; d = g.CauchyGLRT(5); "
            "[d.update(v) for v in (0.1, 0.5, -0.2, 3.0)]; "
            "print(g.kernel_available(), d.statistic > 1.0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**__import__("os").environ, "AIRSPEED_FDI_NO_NUMBA": "1"},
                         check=True)
    assert out.stdout.split() == ["False", "True"]
