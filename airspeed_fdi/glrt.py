"""Cauchy GLRT change detector, Section VIII, equations (39)-(42).

Hypotheses on a window of N residual samples (39):
``H0: x[n] = w[n]`` against ``H1: x[n] = A + w[n]``, with Cauchy noise ``w`` of density (40)
``p(x; x0, beta) = beta / (pi ((x - x0)^2 + beta^2))``.  The statistic (41)-(42) is the ratio of
the likelihoods at the maximum-likelihood estimates (MLE) under each hypothesis.

Two null-scale conventions are offered:

* ``"h1"`` (the paper's (42), default): the H1 scale ``beta_hat`` is used in both hypotheses,
  ``log L_G = sum log(beta^2 + x_i^2) - sum log(beta^2 + (x_i - x0)^2)``;
* ``"refit"`` (textbook GLRT): under H0 the scale is re-estimated with ``x0 = 0``,
  ``log L_G = N log(beta_1 / beta_0) + sum log(beta_0^2 + x_i^2)
  - sum log(beta_1^2 + (x_i - x0)^2)``.

Numerics (shared by the pure-numpy reference here and the numba kernel in
:mod:`airspeed_fdi._glrt_kernel`):

* the window is divided by a power of two ``S`` (exact) so that ``max|x| / S`` lies in [1, 2);
  every finite float input is then safe from overflow in the squares;
* the MLE is found by Newton's method on ``(x0, log beta)`` with step halving; where the Hessian
  is not negative definite an EM step (monotone, for the Cauchy as a t-distribution with one
  degree of freedom) is taken instead; a non-converged warm start is retried from the robust
  start (median, half inter-quartile range) and, failing that, a bounded L-BFGS-B optimiser is
  used;
* ``beta`` is floored at ``max(1e-9 * s_ref, 1e-150 * S)`` where ``s_ref`` is the half
  inter-quartile range of the window (or half its range when the IQR is zero, or ``|x|`` for a
  constant window, or 1 for an all-zero window).  A window in which more than half the samples
  are exactly equal (value ``c``) has no interior maximum (the likelihood grows without bound
  as ``beta -> 0``); it is reported as ``x0 = c``, ``beta`` = floor ("degenerate").  With
  exactly half equal (even N) the likelihood still rises towards that edge; the edge is
  reported unless the interior fit is better beyond round-off (a two-valued sample, whose
  maxima form a half circle through the edge, is reported at the edge too);
* the statistic is clipped below at 1 (log at 0: ``H0`` is nested in ``H1``, so the
  generalised ratio cannot be below 1) and saturates at ``1e300``.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

SATURATION = 1e300  #: largest statistic returned; L_G saturates here
LOG_SATURATION = math.log(SATURATION)
BETA_REL_FLOOR = 1e-9  #: beta floor relative to the robust scale s_ref of the window
BETA_ABS_FLOOR = 1e-150  #: beta floor relative to the power-of-two data scale S
NULL_SCALES = ("h1", "refit")
MIN_SAMPLES = 3  #: samples needed before CauchyGLRT estimates anything

_MAX_STEP_LOG_BETA = 2.0  # Newton trust region on log(beta) per iteration
_HALVINGS = 30
_EDGE_SLACK = 1e-9  # tie tolerance between the interior fit and the edge (c, floor)
_GRAD_TOL = 1e-2  # gradient test: |dl/dx0| beta + |dl/dlog beta| <= 1e-2 tol N


class CauchyFit(NamedTuple):
    """Result of :func:`cauchy_mle_info` (x0 and beta in the unit of the samples)."""

    x0: float
    beta: float
    converged: bool
    iterations: int
    #: "newton" (from the given/robust start), "robust" (warm start failed, robust start
    #: succeeded), "bounded" (L-BFGS-B fallback), "degenerate" (> N/2 equal samples)
    method: str


# ----------------------------------------------------------------------------- helpers
def _as_window(x: object, name: str = "x") -> np.ndarray:
    arr = np.asarray(x, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError(f"{name}: empty sample")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: samples must be finite")
    return arr


def _pow2_scale(x: np.ndarray) -> float:
    """Power of two S with max|x| / S in [1, 2) (1.0 for an all-zero window)."""
    m = float(np.max(np.abs(x)))
    if m == 0.0:
        return 1.0
    return math.ldexp(1.0, math.frexp(m)[1] - 1)


def _mode_count(z_sorted: np.ndarray) -> tuple[float, int]:
    """Most frequent value of a sorted array and its multiplicity (first one on ties)."""
    best_v, best_m = float(z_sorted[0]), 1
    run_v, run_m = best_v, 1
    for v in z_sorted[1:]:
        if v == run_v:
            run_m += 1
        else:
            run_v, run_m = float(v), 1
        if run_m > best_m:
            best_v, best_m = run_v, run_m
    return best_v, best_m


def _robust_scale(z_sorted: np.ndarray) -> float:
    """s_ref: half-IQR, else half-range, else |z|, else 1 (scaled units)."""
    q25, q75 = np.percentile(z_sorted, [25.0, 75.0])
    s = 0.5 * float(q75 - q25)
    if s > 0.0:
        return s
    s = 0.5 * float(z_sorted[-1] - z_sorted[0])
    if s > 0.0:
        return s
    s = abs(float(z_sorted[0]))
    return s if s > 0.0 else 1.0


def _beta_floor(s_ref: float) -> float:
    """Floor on beta in scaled units (see the module docstring)."""
    return max(BETA_REL_FLOOR * s_ref, BETA_ABS_FLOOR)


def _loglik(z: np.ndarray, p: float, b: float) -> float:
    """(40) log-likelihood up to the constant -N log(pi), scaled units."""
    d = z - p
    return z.size * math.log(b) - float(np.sum(np.log(b * b + d * d)))


def _newton(z: np.ndarray, p: float, b: float, floor: float, max_iter: int,
            tol: float) -> tuple[float, float, bool, int]:
    """Safeguarded Newton ascent of (40) in (x0, log beta); scaled units.

    Converged when a full, unclipped Newton step is below ``tol`` (in x0 / beta and in
    log beta), or, where the Hessian is not negative definite, when the scaled gradient is
    below ``1e-2 tol N``.
    """
    n = z.size
    zmin, zmax = float(z.min()), float(z.max())
    bmax = max(zmax - zmin, floor)  # the MLE has beta <= max|x_i - x0| <= range
    p = min(max(p, zmin), zmax)
    b = min(max(b, floor), bmax)
    ll = _loglik(z, p, b)
    for it in range(1, max_iter + 1):
        # derivatives of (40) w.r.t. (v, s), v = x0 / beta (local), s = log beta, written
        # with u = (x - x0) / beta and w = 1 / (1 + u^2) in (0, 1]: no overflow even at the
        # floor on beta
        u = (z - p) / b
        w = 1.0 / (1.0 + u * u)
        w2 = w * w
        g_p = 2.0 * float(np.sum(u * w))  # beta dl/dx0
        g_s = n - 2.0 * float(np.sum(w))  # dl/ds
        h_pp = 2.0 * float(np.sum((u * u - 1.0) * w2))  # beta^2 d2l/dx0^2
        h_ss = -4.0 * float(np.sum(u * u * w2))  # d2l/ds2
        h_ps = -4.0 * float(np.sum(u * w2))  # beta d2l/dx0 ds
        det = h_pp * h_ss - h_ps * h_ps
        accepted = False
        if not (h_pp < 0.0 and det > 0.0) and abs(g_p) + abs(g_s) <= _GRAD_TOL * tol * n:
            return p, b, True, it  # stationary, singular Hessian: the flat ridge of 2 values
        if h_pp < 0.0 and det > 0.0:
            dp = -b * (h_ss * g_p - h_ps * g_s) / det  # Newton step, back to x0 units
            ds = -(h_pp * g_s - h_ps * g_p) / det
            full = True
            if abs(ds) > _MAX_STEP_LOG_BETA:
                f = _MAX_STEP_LOG_BETA / abs(ds)
                dp *= f
                ds *= f
                full = False
            t = 1.0
            slack = 1e-12 * (abs(ll) + n)  # accept round-off-level decreases near the optimum
            for _ in range(_HALVINGS):
                p_try = p + t * dp
                b_try = b * math.exp(t * ds)
                clipped = not (zmin <= p_try <= zmax and floor <= b_try <= bmax)
                p_new = min(max(p_try, zmin), zmax)
                b_new = min(max(b_try, floor), bmax)
                ll_new = _loglik(z, p_new, b_new)
                if ll_new >= ll - slack:
                    accepted = True
                    break
                t *= 0.5
            if accepted:
                step_p = abs(p_new - p)
                step_s = abs(math.log(b_new / b))
                p, b, ll = p_new, b_new, ll_new
                if (full and t == 1.0 and not clipped and step_p <= tol * b
                        and step_s <= tol):
                    return p, b, True, it
        if not accepted:
            # EM step for the t(1) scale mixture (monotone ascent):
            # x0 = sum w x / sum w, beta^2 = (2/N) sum w (x - x0)^2
            p = min(max(float(np.dot(w, z)) / float(np.sum(w)), zmin), zmax)
            d = z - p
            b = min(max(math.sqrt(2.0 / n * float(np.dot(w, d * d))), floor), bmax)
            ll = _loglik(z, p, b)
    return p, b, False, max_iter


def _bounded(z: np.ndarray, p: float, b: float, floor: float) -> tuple[float, float, bool, int]:
    """Fallback: L-BFGS-B on -(40) with x0 in [min, max] and beta in [floor, range]."""
    from scipy.optimize import minimize

    n = z.size
    zmin, zmax = float(z.min()), float(z.max())
    bmax = max(zmax - zmin, floor)

    def neg(theta: np.ndarray) -> tuple[float, np.ndarray]:
        pp, s = float(theta[0]), float(theta[1])
        bb = math.exp(s)
        d = z - pp
        u = d / bb
        w = 1.0 / (1.0 + u * u)
        val = -(n * s - float(np.sum(np.log(bb * bb + d * d))))
        grad = -np.array([2.0 / bb * float(np.dot(u, w)), n - 2.0 * float(np.sum(w))])
        return val, grad

    x_start = np.array([min(max(p, zmin), zmax), math.log(min(max(b, floor), bmax))])
    res = minimize(neg, x_start, jac=True, method="L-BFGS-B",
                   bounds=[(zmin, zmax), (math.log(floor), math.log(bmax))],
                   options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 1000})
    return float(res.x[0]), math.exp(float(res.x[1])), bool(res.success), int(res.nit)


def _fit_scaled(z: np.ndarray, p0: float | None, b0: float | None, max_iter: int,
                tol: float) -> tuple[float, float, bool, int, str, float]:
    """MLE in scaled units; returns (p, b, converged, iterations, method, floor)."""
    z_sorted = np.sort(z)
    s_ref = _robust_scale(z_sorted)
    floor = _beta_floor(s_ref)
    c, m = _mode_count(z_sorted)
    if 2 * m > z.size:
        return c, floor, True, 0, "degenerate", floor
    p_rob = float(np.median(z_sorted))
    b_rob = s_ref
    total = 0
    warm = p0 is not None and b0 is not None and math.isfinite(p0) and math.isfinite(b0) \
        and b0 > 0.0
    method = ""
    if warm:
        p, b, ok, it = _newton(z, float(p0), float(b0), floor, max_iter, tol)
        total += it
        method = "newton" if ok else ""
    if not method:
        p, b, ok, it = _newton(z, p_rob, b_rob, floor, max_iter, tol)
        total += it
        method = ("robust" if warm else "newton") if ok else ""
    if not method:
        p, b, ok, it = _bounded(z, p_rob, b_rob, floor)
        b = max(b, floor)
        total += it
        method = "bounded"
    if 2 * m == z.size and _edge_wins(z, p, b, c, floor):
        return c, floor, True, total, "degenerate", floor
    return p, b, ok, total, method, floor


def _edge_wins(z: np.ndarray, p: float, b: float, c: float, floor: float) -> bool:
    """Exactly N/2 samples equal c: the likelihood rises towards (c, beta -> 0); prefer that
    edge (c, floor) unless the interior fit is clearly (beyond round-off) better."""
    ll_fit = _loglik(z, p, b)
    return _loglik(z, c, floor) >= ll_fit - _EDGE_SLACK * (abs(ll_fit) + z.size)


# ----------------------------------------------------------------------------- public API
def cauchy_mle_info(x: object, x0_init: float | None = None, beta_init: float | None = None,
                    max_iter: int = 100, tol: float = 1e-10) -> CauchyFit:
    """Maximum-likelihood (x0, beta) of the Cauchy density (40), with diagnostics.

    Args:
        x: samples (any unit, e.g. m/s for an airspeed residual); at least one, all finite.
        x0_init, beta_init: warm start (same unit as ``x``; ``beta_init > 0``); both ``None``
            selects the robust start (median, half inter-quartile range).
        max_iter: Newton/EM iterations per start.
        tol: convergence tolerance on the Newton step, relative (x0 step / beta and
            log-beta step).

    Returns:
        :class:`CauchyFit` with x0 and beta in the unit of ``x``.

    Raises:
        ValueError: ``x`` empty or not finite, or ``max_iter < 1``, ``tol <= 0``.
    """
    arr = _as_window(x)
    if max_iter < 1:
        raise ValueError(f"max_iter: must be >= 1, got {max_iter!r}")
    if not tol > 0.0:
        raise ValueError(f"tol: must be > 0, got {tol!r}")
    scale = _pow2_scale(arr)
    z = arr / scale
    p0 = None if x0_init is None else float(x0_init) / scale
    b0 = None if beta_init is None else float(beta_init) / scale
    p, b, ok, it, method, _ = _fit_scaled(z, p0, b0, max_iter, tol)
    return CauchyFit(*_unscale(p, b, scale, arr), ok, it, method)


def _unscale(p: float, b: float, scale: float, x: np.ndarray) -> tuple[float, float]:
    """Back to the unit of x; x0 kept in [min x, max x] and beta > 0 despite underflow."""
    x0 = min(max(p * scale, float(x.min())), float(x.max()))
    return x0, max(b * scale, 5e-324)


def cauchy_mle(x: object, x0_init: float | None = None, beta_init: float | None = None,
               max_iter: int = 100, tol: float = 1e-10) -> tuple[float, float]:
    """Maximum-likelihood (x0, beta) of the Cauchy density (40) for a sample.

    ``x0`` is the location and ``beta`` the half-width at half-maximum, both in the unit of
    ``x``.  See :func:`cauchy_mle_info` for the arguments and the fallbacks, and the module
    docstring for the floor on beta.
    """
    fit = cauchy_mle_info(x, x0_init, beta_init, max_iter, tol)
    return fit.x0, fit.beta


def _null_beta(z: np.ndarray, b_start: float, floor: float, max_iter: int = 100,
               tol: float = 1e-12) -> float:
    """MLE of beta with x0 fixed at 0 (scaled units): Newton in log beta, concave."""
    n = z.size
    z2 = z * z
    if 2 * int(np.count_nonzero(z2 == 0.0)) > n:
        return floor  # more than half the samples at 0 (z^2 == 0): beta_0 -> 0
    bmax = max(float(np.abs(z).max()), floor)
    b = min(max(b_start, floor), bmax)

    def ll(bb: float) -> float:
        return n * math.log(bb) - float(np.sum(np.log(bb * bb + z2)))

    cur = ll(b)
    for _ in range(max_iter):
        u2 = z2 / (b * b)
        w = 1.0 / (1.0 + u2)
        g = n - 2.0 * float(np.sum(w))  # dl/ds, s = log beta
        h = -4.0 * float(np.sum(u2 * w * w))  # d2l/ds2 < 0: concave in s
        if h >= 0.0:
            break
        ds = max(min(-g / h, _MAX_STEP_LOG_BETA), -_MAX_STEP_LOG_BETA)
        t = 1.0
        for _ in range(_HALVINGS):
            b_new = min(max(b * math.exp(t * ds), floor), bmax)
            new = ll(b_new)
            if new >= cur - 1e-12 * (abs(cur) + n):
                break
            t *= 0.5
        step = abs(math.log(b_new / b))
        b, cur = b_new, new
        if step <= tol:
            break
    return b


def _log_glr_scaled(z: np.ndarray, p: float, b: float, null_scale: str,
                    floor: float) -> tuple[float, float]:
    """(log L_G of (42) un-clipped, H0 scale beta_0), scaled units."""
    d = z - p
    b2 = b * b
    if null_scale == "h1":
        # (42) log L_G = sum log(b^2 + x^2) - sum log(b^2 + (x - x0)^2), beta_hat of H1 in both
        return float(np.sum(np.log((b2 + z * z) / (b2 + d * d)))), b
    b0 = _null_beta(z, b, floor)
    # (41) with beta_0 = argmax_beta p(x; 0, beta): the N log(beta) terms no longer cancel
    log_lg = z.size * math.log(b / b0) + float(np.sum(np.log((b0 * b0 + z * z) / (b2 + d * d))))
    return log_lg, b0


def _check_null_scale(null_scale: str) -> None:
    if null_scale not in NULL_SCALES:
        raise ValueError(f"null_scale: {null_scale!r} is not one of {', '.join(NULL_SCALES)}")


def cauchy_log_glr(x: object, x0: float | None = None, beta: float | None = None,
                   null_scale: str = "h1") -> float:
    """Natural log of the GLR statistic L_G of (42), clipped to [0, log(1e300)].

    Args:
        x: window of residual samples (unit of the residual), finite.
        x0, beta: H1 estimates (unit of ``x``, ``beta > 0``); both ``None`` fits them with
            :func:`cauchy_mle`.
        null_scale: ``"h1"`` (paper's (42): H1 scale under both hypotheses) or ``"refit"``
            (H0 scale re-estimated with x0 = 0).

    Returns:
        log L_G (dimensionless), in ``[0, log(1e300)]``.
    """
    _check_null_scale(null_scale)
    arr = _as_window(x)
    scale = _pow2_scale(arr)
    z = arr / scale
    z_sorted = np.sort(z)
    floor = _beta_floor(_robust_scale(z_sorted))
    if x0 is None or beta is None:
        p, b, _, _, _, _ = _fit_scaled(z, None, None, 100, 1e-10)
    else:
        if not (math.isfinite(x0) and math.isfinite(beta) and beta > 0.0):
            raise ValueError(f"beta: must be finite and > 0 (x0 finite), got x0={x0!r}, "
                             f"beta={beta!r}")
        p, b = float(x0) / scale, max(float(beta) / scale, BETA_ABS_FLOOR)
    return _clip_log(_log_glr_scaled(z, p, b, null_scale, floor)[0])


def _clip_log(log_lg: float) -> float:
    if not log_lg > 0.0:  # also maps NaN (cannot occur for finite input) to "no evidence"
        return 0.0
    return min(log_lg, LOG_SATURATION)


def _stat_from_log(log_lg: float) -> float:
    return SATURATION if log_lg >= LOG_SATURATION else math.exp(log_lg)


def cauchy_glr(x: object, x0: float | None = None, beta: float | None = None,
               null_scale: str = "h1") -> float:
    """GLR statistic L_G of (42) (dimensionless, >= 1, saturated at 1e300).

    Computed in logs, see :func:`cauchy_log_glr` for the arguments.
    """
    return _stat_from_log(cauchy_log_glr(x, x0, beta, null_scale))


# ----------------------------------------------------------------------------- streaming
def _load_kernel():  # noqa: ANN202 - returns the kernel module or None
    """The numba kernel, or None without numba or with AIRSPEED_FDI_NO_NUMBA=1 (at import)."""
    if os.environ.get("AIRSPEED_FDI_NO_NUMBA", "") == "1":
        return None
    try:
        from airspeed_fdi import _glrt_kernel
    except ImportError:  # pragma: no cover
        return None
    return _glrt_kernel if _glrt_kernel.AVAILABLE else None


_KERNEL = _load_kernel()
_METHODS = ("newton", "robust", "degenerate")  # kernel status codes 0, 1, 2


def kernel_available() -> bool:
    """True if the numba kernel is in use (numba importable, AIRSPEED_FDI_NO_NUMBA unset)."""
    return _KERNEL is not None


BACKENDS = ("auto", "numba", "reference")


class CauchyGLRT:
    """Sliding-window Cauchy GLRT (39)-(42) on a residual stream.

    Each :meth:`update` appends one residual sample, re-estimates (x0, beta) by maximum
    likelihood warm-started from the previous window's estimate (Section VIII-D) and returns
    the statistic L_G (dimensionless, >= 1, saturated at 1e300).  Until ``MIN_SAMPLES`` (3)
    samples are in the window it returns 1.0 (no evidence).

    Attributes:
        window: N, samples in a full window.
        n: samples currently in the window (<= N).
        statistic: last L_G (1.0 before the first estimate).
        x0, beta: last H1 estimates (unit of the residual); 0.0 before the first estimate.
        beta0: last H0 scale (``null_scale="refit"``; equals ``beta`` for ``"h1"``).
        log_statistic: log of ``statistic``.
        method: how the last estimate was obtained (see :class:`CauchyFit`), "" before any.

    The state is a numpy ring buffer and scalars, so the object pickles and deep-copies; the
    numerical path (numba kernel or numpy reference) is chosen at each call, so a state
    pickled with numba resumes without it.

    Args:
        window: N >= 3 samples.
        null_scale: ``"h1"`` (paper) or ``"refit"``, see :func:`cauchy_log_glr`.
        backend: ``"auto"`` (numba kernel if available), ``"numba"`` (error if unavailable)
            or ``"reference"`` (numpy reference implementation).
    """

    def __init__(self, window: int, null_scale: str = "h1", backend: str = "auto") -> None:
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) \
                or window < MIN_SAMPLES:
            raise ValueError(f"window: must be an integer >= {MIN_SAMPLES}, got {window!r}")
        _check_null_scale(null_scale)
        if backend not in BACKENDS:
            raise ValueError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")
        if backend == "numba" and not kernel_available():
            raise ValueError("backend: 'numba' requested but numba is not importable "
                             "(or AIRSPEED_FDI_NO_NUMBA=1)")
        self.window = int(window)
        self.null_scale = null_scale
        self.backend = backend
        self._refit = null_scale == "refit"
        self._kernel_allowed = backend != "reference"
        self._buf = np.zeros(self.window)
        self.reset()

    def reset(self) -> None:
        """Empty the window and forget the warm start."""
        self._buf[:] = 0.0
        self._head = 0  # next slot to write
        self.n = 0
        self.statistic = 1.0
        self.log_statistic = 0.0
        self.x0 = 0.0
        self.beta = 0.0
        self.beta0 = 0.0
        self.method = ""

    def samples(self) -> np.ndarray:
        """The window, oldest first (copy, unit of the residual)."""
        if self.n < self.window:
            return self._buf[: self.n].copy()
        return np.concatenate((self._buf[self._head:], self._buf[: self._head]))

    def update(self, r: float) -> float:
        """Append residual sample ``r`` (finite) and return L_G of the new window.

        Raises:
            ValueError: ``r`` not finite (the window is left unchanged).
        """
        r = float(r)
        if not math.isfinite(r):
            raise ValueError(f"r: residual sample must be finite, got {r!r}")
        head = self._head
        self._buf[head] = r
        self._head = head + 1 if head + 1 < self.window else 0
        n = self.n
        if n < self.window:
            n += 1
            self.n = n
        if n < MIN_SAMPLES:
            return self.statistic
        if self._kernel_allowed and _KERNEL is not None:
            status, x0, beta, beta0, log_lg = _KERNEL.glrt_update(
                self._buf, n, self.x0, self.beta, self._refit)
            if status >= 0:
                self.method = _METHODS[status]
                self.x0 = x0
                self.beta = beta
                self.beta0 = beta0
                self.log_statistic = log_lg
                self.statistic = SATURATION if log_lg >= LOG_SATURATION else math.exp(log_lg)
                return self.statistic
        self._update_reference()
        return self.statistic

    def _update_reference(self) -> None:
        x = self._buf[: self.n]  # (40) is symmetric in the samples: order is irrelevant
        scale = _pow2_scale(x)
        z = x / scale
        warm = self.beta > 0.0
        p0 = self.x0 / scale if warm else None
        b0 = self.beta / scale if warm else None
        p, b, _, _, method, floor = _fit_scaled(z, p0, b0, 100, 1e-10)
        log_lg, b0_null = _log_glr_scaled(z, p, b, self.null_scale, floor)
        self.method = method
        self._store(*_unscale(p, b, scale, x), b0_null * scale, _clip_log(log_lg))

    def _store(self, x0: float, beta: float, beta0: float, log_lg: float) -> None:
        self.x0 = float(x0)
        self.beta = float(beta)
        self.beta0 = float(beta0)
        self.log_statistic = float(log_lg)
        self.statistic = _stat_from_log(self.log_statistic)
