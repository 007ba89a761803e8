"""numba kernel for :class:`airspeed_fdi.glrt.CauchyGLRT` (one update of the window).

The same mathematics as the numpy reference in :mod:`airspeed_fdi.glrt` (which is the tested
reference; see its module docstring for the numerics): power-of-two scaling, robust scale and
floor on beta, degenerate-window rule, safeguarded Newton in (x0, log beta) with EM steps, the
"h1" and "refit" log GLR (42).  Written as scalar loops so one update of a 25-sample window
costs about a microsecond.  The L-BFGS-B fallback is not here: when both Newton starts fail the
kernel returns status -1 and the caller uses the reference path.

Where the reference takes N logs, the kernel takes one log of a product kept in range by frexp
(exact scaling): in the line searches, whose likelihood values are only compared under a
slack of 1e-12 (the estimates x0, beta, beta0 do not depend on them and came out bit for bit
as with N logs over 7.4 million updates of hostile and residual streams, N = 3..50, both null
scales), and in the statistic (42) as the product of the N ratios (no cancellation; log L_G
within a few 1e-15 of the sum of logs where log L_G < 10).  The update is a scratch-array loop
with no allocation (:func:`glrt_update_into`).

Where the time goes (about 1 us per update of 25 samples): the Newton passes over the
window, 4.4 per update from the warm start on flight residuals (as many again for the
refitted null scale), and the sort.  What makes them cheap:

* each trial point's log-likelihood and the Newton sums there are one pass
  (:func:`_loglik_and_slopes`), so an accepted trial's derivatives serve the next iteration;
* one division per sample in that pass (u as (x - x0) times 1 / beta) and no range check
  per term where beta >= 1e-50: 1.4x faster per pass (the sums to an ulp of the reference's);
* the last, converged step (full, unclipped) is taken without evaluating it, since that
  evaluation can only accept it (see :func:`_newton`); it is the last when it is at most TOL
  or when quadratic convergence predicts the error after it at most PREDICTED_TOL
  (d^3 / d_prev^2): 3.8 passes per update instead of 4.4, estimates within 2e-13 of the
  fully converged ones (measured on 36,000 updates of synthetic-flight residuals, both null
  scales; the reference's own TOL is 1e-10);
* the diagnoser kernel keeps each window's sorted copy up to date (:func:`sorted_replace`,
  O(N)) and calls :func:`glrt_update_presorted`; the objects' path sorts by counting ranks
  without branches (:func:`_sort_into`).

``AVAILABLE`` is False when numba cannot be imported; the functions are then undefined.
"""

from __future__ import annotations

import math

try:
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

AVAILABLE = numba is not None
#: method names for the status codes 0, 1, 2 returned by :func:`glrt_update`
METHODS = ("newton", "robust", "degenerate")

# constants mirrored from airspeed_fdi.glrt (asserted equal in the tests)
BETA_REL_FLOOR = 1e-9
BETA_ABS_FLOOR = 1e-150
MAX_STEP_LOG_BETA = 2.0
HALVINGS = 30
GRAD_TOL = 1e-2
EDGE_SLACK = 1e-9
MAX_ITER = 100
TOL = 1e-10
# Newton's a-posteriori stop (:func:`_newton`): a full step of size d after one of size
# d_prev >= d / QUADRATIC_RATIO (quadratic convergence: d = K d_prev^2) leaves an error of
# about K d^2 = d (d / d_prev)^2; at most PREDICTED_TOL, the step is the last.
QUADRATIC_RATIO = 1e-2
PREDICTED_TOL = 1e-14
NULL_PREDICTED_TOL = 1e-15  # the same for the null scale's Newton (:func:`_null_beta`)
# the SIMD pass (:func:`_sums_vector`) where its product cannot leave the double range
VECTOR_MIN_BETA = 1e-3  # scaled units (the largest |x| of the window in [1, 2))
VECTOR_MAX_N = 48
NULL_TOL = 1e-12
LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that e * LN2_HI is exact (|e| < 2^20)
LN2_LO = 1.90821492927058770002e-10

if AVAILABLE:
    import numpy as np

    from airspeed_fdi import _numba_cache

    _numba_cache.install()  # cache by the content of all the kernels' sources
    njit = numba.njit(cache=True, nogil=True)

    @njit
    def _loglik(z, n, p, b):  # noqa: ANN001, ANN202
        """(40) log-likelihood up to -N log(pi), scaled units."""
        acc = 0.0
        b2 = b * b
        for i in range(n):
            d = z[i] - p
            acc += math.log(b2 + d * d)
        return n * math.log(b) - acc

    @njit
    def _percentile_sorted(a, n, q):  # noqa: ANN001, ANN202
        """numpy's default ('linear') percentile of a sorted array, q in [0, 100]."""
        pos = (n - 1) * (q / 100.0)
        lo = int(math.floor(pos))
        if lo >= n - 1:
            return a[n - 1]
        t = pos - lo
        x, y = a[lo], a[lo + 1]
        diff = y - x
        if t >= 0.5:
            return y - diff * (1.0 - t)
        return x + diff * t

    @njit
    def _robust_scale(a, n):  # noqa: ANN001, ANN202
        """s_ref: half-IQR, else half-range, else |z|, else 1 (sorted, scaled units)."""
        s = 0.5 * (_percentile_sorted(a, n, 75.0) - _percentile_sorted(a, n, 25.0))
        if s > 0.0:
            return s
        s = 0.5 * (a[n - 1] - a[0])
        if s > 0.0:
            return s
        s = abs(a[0])
        return s if s > 0.0 else 1.0

    @njit
    def _times_in_range(prod, expo, t):  # noqa: ANN001, ANN202
        """(prod, expo) times t, with prod 2^expo the running product: a term or a product
        outside 1e-100..1e100 gives its exponent to expo (frexp: exact), so the product of
        any number of finite positive terms stays in range."""
        if not 1e-100 <= t <= 1e100:
            m, e = math.frexp(t)
            t = m
            expo += e
        prod *= t
        if not 1e-100 <= prod <= 1e100:
            m, e = math.frexp(prod)
            prod = m
            expo += e
        return prod, expo

    @njit
    def _ll_value(m, e):  # noqa: ANN001, ANN202
        """(40) from the product form of the passes: -log(m 2^e)."""
        return -(math.log(m) + (e * LN2_HI + e * LN2_LO))

    @njit
    def _not_worse(m_new, e_new, m, e, slack):  # noqa: ANN001, ANN202
        """l_new >= l - slack for l = -log(m 2^e) (m in [0.5, 1)), without a log:
        m_new 2^e_new <= m 2^e (1 + slack) (slack < 1e-7, so exp(slack) = 1 + slack to
        rounding)."""
        de = e_new - e
        if de >= 2:
            return False
        if de <= -2:
            return True
        return math.ldexp(m_new, de) <= m * (1.0 + slack)

    @njit
    def _loglik_and_slopes(z, n, p, b):  # noqa: ANN001, ANN202
        """(40) at (p, b) as the product form (m, e), l = -log(m 2^e) (:func:`_ll_value`; the
        product of t / beta = (beta^2 + d^2) / beta, d = x - x0, kept in range by frexp)
        and, in the same pass, the sums of Newton's derivatives there (u = d / beta,
        w = 1 / (1 + u^2)): sum u w, sum w, sum (u^2 - 1) w^2, sum u^2 w^2, sum u w^2.

        u is taken as d times 1 / beta (one division per sample instead of two; u within an
        ulp of the quotient, exact where x = x0, so w = 1 there as in the reference).  Where
        the product cannot leave the range of doubles (beta >= VECTOR_MIN_BETA,
        N <= VECTOR_MAX_N) the pass is :func:`_sums_vector`; else each accumulator sees the
        operations of a separate pass, in order, and each term and the product are kept in
        range."""
        if b >= VECTOR_MIN_BETA and n <= VECTOR_MAX_N:
            return _sums_vector(z, n, p, b)
        inv_b = 1.0 / b  # b >= BETA_ABS_FLOOR: finite
        prod = 1.0
        expo = 0
        s_uw = 0.0
        s_w = 0.0
        s_pp = 0.0
        s_ss = 0.0
        s_ps = 0.0
        for i in range(n):
            d = z[i] - p
            u = d * inv_b
            t = b + d * u  # (beta^2 + d^2) / beta, in [1e-150, 2e151]
            prod, expo = _times_in_range(prod, expo, t)
            w = 1.0 / (1.0 + u * u)
            w2 = w * w
            s_uw += u * w
            s_w += w
            s_pp += (u * u - 1.0) * w2
            s_ss += u * u * w2
            s_ps += u * w2
        m, e = math.frexp(prod)
        return m, expo + e, s_uw, s_w, s_pp, s_ss, s_ps

    @numba.njit(cache=True, nogil=True, fastmath={"reassoc"})
    def _sums_vector(z, n, p, b):  # noqa: ANN001, ANN202
        """:func:`_loglik_and_slopes` for beta >= VECTOR_MIN_BETA and N <= VECTOR_MAX_N, as
        one SIMD loop: the sums and the product may be reassociated (the compiler splits
        them over vector lanes; the sums to ~1e-16 relative of the in-order ones), and the
        product needs no range check: scaled |x|, |x - x0|, beta < 4 give 1e-3 <= t / beta <
        16004, so the product of <= 48 terms is within 1e-144..1e202."""
        inv_b = 1.0 / b
        prod = 1.0
        s_uw = 0.0
        s_w = 0.0
        s_pp = 0.0
        s_ss = 0.0
        s_ps = 0.0
        for i in range(n):
            d = z[i] - p
            u = d * inv_b
            prod *= b + d * u
            w = 1.0 / (1.0 + u * u)
            w2 = w * w
            s_uw += u * w
            s_w += w
            s_pp += (u * u - 1.0) * w2
            s_ss += u * u * w2
            s_ps += u * w2
        m, e = math.frexp(prod)
        return m, e, s_uw, s_w, s_pp, s_ss, s_ps

    @numba.njit(cache=True, nogil=True, fastmath={"reassoc"})
    def _log_ratio_vector(z, n, p, b2, b02):  # noqa: ANN001, ANN202
        """sum log((b0^2 + x^2) / (b^2 + (x - x0)^2)) of (42) as the log of the ratio of two
        products, one SIMD loop without a division per sample, for beta, beta_0 >=
        VECTOR_MIN_BETA and N <= VECTOR_MAX_N (scaled units): each factor is within
        1e-6..32, so both products of <= 48 factors stay within 1e-288..1e73."""
        num = 1.0
        den = 1.0
        for i in range(n):
            x = z[i]
            d = x - p
            num *= b02 + x * x
            den *= b2 + d * d
        mn, en = math.frexp(num)
        md, ed = math.frexp(den)
        e = en - ed
        return math.log(mn / md) + (e * LN2_HI + e * LN2_LO)

    @njit
    def _exp_step(x):  # noqa: ANN001, ANN202
        """exp(x) for a step in log beta: for |x| <= 1e-4 (the last Newton steps) its Taylor
        polynomial to x^4 (error below x^5 / 100 < 1e-22, far inside rounding), else libm."""
        if abs(x) <= 1e-4:
            return 1.0 + x * (1.0 + x * 0.5 * (1.0 + x * (1.0 / 3.0) * (1.0 + x * 0.25)))
        return math.exp(x)

    @njit
    def _newton(z, n, p, b, floor, zmin, zmax):  # noqa: ANN001, ANN202
        """Safeguarded Newton ascent of (40) in (x0, log beta) -> (p, b, converged).

        Each trial point's log-likelihood and the derivatives there are one pass
        (:func:`_loglik_and_slopes`): an accepted trial's derivatives are the next
        iteration's.  A full, unclipped step of at most TOL (the converged return) is taken
        without evaluating it: along a Newton step with a negative definite Hessian the
        log-likelihood changes by -dH d / 2 >= 0 up to O(N |d|^3) (the scaled derivatives of
        (40) are bounded by a few N), far inside the line search's slack of 1e-12 (|l| + N),
        so that evaluation could only accept.  The step is the last when it is at most TOL, or
        when it is a full Newton step of size d <= QUADRATIC_RATIO d_prev after one of size
        d_prev: in the quadratic regime the next step would be about d (d / d_prev)^2, the
        error left; at most PREDICTED_TOL stops."""
        bmax = max(zmax - zmin, floor)
        p = min(max(p, zmin), zmax)
        b = min(max(b, floor), bmax)
        lm, le, s_uw, s_w, s_pp, s_ss, s_ps = _loglik_and_slopes(z, n, p, b)
        last = 0.0  # size of the last accepted full Newton step, else 0
        for _ in range(MAX_ITER):
            g_p = 2.0 * s_uw  # beta dl/dx0
            g_s = n - 2.0 * s_w  # dl/dlog(beta)
            h_pp = s_pp * 2.0
            h_ss = s_ss * -4.0
            h_ps = s_ps * -4.0
            det = h_pp * h_ss - h_ps * h_ps
            accepted = False
            if not (h_pp < 0.0 and det > 0.0) and abs(g_p) + abs(g_s) <= GRAD_TOL * TOL * n:
                return p, b, True
            if h_pp < 0.0 and det > 0.0:
                inv_det = 1.0 / det
                dp = -b * (h_ss * g_p - h_ps * g_s) * inv_det
                ds = -(h_pp * g_s - h_ps * g_p) * inv_det
                inv_b = 1.0 / b
                full = True
                if abs(ds) > MAX_STEP_LOG_BETA:
                    f = MAX_STEP_LOG_BETA / abs(ds)
                    dp *= f
                    ds *= f
                    full = False
                t = 1.0
                slack = -1.0  # the line search's slack, taken at its first comparison
                p_new = p
                b_new = b
                for _h in range(HALVINGS):
                    p_try = p + t * dp
                    b_try = b * _exp_step(t * ds)
                    clipped = not (zmin <= p_try <= zmax and floor <= b_try <= bmax)
                    p_new = min(max(p_try, zmin), zmax)
                    b_new = min(max(b_try, floor), bmax)
                    # log(b_new / b): t ds where b_try is not clipped
                    size = max(abs(p_new - p) * inv_b,
                               abs(t * ds) if b_new == b_try else abs(math.log(b_new / b)))
                    newton = full and t == 1.0 and not clipped
                    if newton and (size <= TOL or (
                            0.0 < size <= QUADRATIC_RATIO * last
                            and size * size * size <= PREDICTED_TOL * last * last)):
                        return p_new, b_new, True  # converged (see the docstring)
                    m_new, e_new, n_uw, n_w, n_pp, n_ss, n_ps = _loglik_and_slopes(
                        z, n, p_new, b_new)
                    if slack < 0.0:  # (a converged step needs no log)
                        slack = 1e-12 * (abs(_ll_value(lm, le)) + n)
                    if _not_worse(m_new, e_new, lm, le, slack):
                        accepted = True
                        break
                    t *= 0.5
                if accepted:
                    last = size if newton else 0.0
                    p = p_new
                    b = b_new
                    lm, le = m_new, e_new
                    s_uw, s_w, s_pp, s_ss, s_ps = n_uw, n_w, n_pp, n_ss, n_ps
            if not accepted:
                # EM step: x0 = sum w x / sum w, beta^2 = (2/N) sum w (x - x0)^2
                swz = 0.0
                sw = 0.0
                for i in range(n):
                    u = (z[i] - p) / b
                    w = 1.0 / (1.0 + u * u)
                    swz += w * z[i]
                    sw += w
                p_em = min(max(swz / sw, zmin), zmax)
                swd = 0.0
                for i in range(n):
                    u = (z[i] - p) / b
                    w = 1.0 / (1.0 + u * u)
                    d = z[i] - p_em
                    swd += w * d * d
                p = p_em
                b = min(max(math.sqrt(2.0 / n * swd), floor), bmax)
                lm, le, s_uw, s_w, s_pp, s_ss, s_ps = _loglik_and_slopes(z, n, p, b)
        return p, b, False

    @njit
    def _null_loglik_and_slopes(z, n, b):  # noqa: ANN001, ANN202
        """(40) at (0, b) in the product form (m, e) of :func:`_loglik_and_slopes` and the
        null Newton sums there, sum w and sum u^2 w^2 (u = x / beta, taken as x times
        1 / beta; w = 1 / (1 + u^2)), in one pass with one division per sample: as
        :func:`_null_sums_vector` where that is safe, else each sum in the order of its own
        pass."""
        if b >= VECTOR_MIN_BETA and n <= VECTOR_MAX_N:
            return _null_sums_vector(z, n, b)
        inv_b = 1.0 / b
        prod = 1.0
        expo = 0
        s_w = 0.0
        s_h = 0.0
        for i in range(n):
            x = z[i]
            xu = x * inv_b
            t = b + x * xu  # (beta^2 + x^2) / beta
            prod, expo = _times_in_range(prod, expo, t)
            u2 = xu * xu
            w = 1.0 / (1.0 + u2)
            s_w += w
            s_h += u2 * w * w
        m, e = math.frexp(prod)
        return m, expo + e, s_w, s_h

    @numba.njit(cache=True, nogil=True, fastmath={"reassoc"})
    def _null_sums_vector(z, n, b):  # noqa: ANN001, ANN202
        """:func:`_null_loglik_and_slopes` as one SIMD loop (see :func:`_sums_vector`;
        scaled |x|, beta < 4 here too)."""
        inv_b = 1.0 / b
        prod = 1.0
        s_w = 0.0
        s_h = 0.0
        for i in range(n):
            x = z[i]
            xu = x * inv_b
            u2 = xu * xu
            prod *= b + x * xu
            w = 1.0 / (1.0 + u2)
            s_w += w
            s_h += u2 * w * w
        m, e = math.frexp(prod)
        return m, e, s_w, s_h

    @njit
    def _null_beta(z, n, b_start, floor, zabs):  # noqa: ANN001, ANN202
        """MLE of beta with x0 = 0 (scaled units), Newton in log beta (concave).

        As :func:`_newton`: one pass per trial point, and a full step of at most NULL_TOL
        (the last) is taken without evaluating it (along the Newton step of a concave
        function the log-likelihood cannot drop beyond rounding).  ``zabs``: the largest |z|
        (from the sorted window's ends: no maximum per sample here)."""
        zeros = 0
        for i in range(n):  # as the reference: z^2 == 0 counts as a zero
            zeros += z[i] * z[i] == 0.0
        if 2 * zeros > n:
            return floor
        bmax = max(zabs, floor)
        b = min(max(b_start, floor), bmax)
        cm, ce, s_w, s_h = _null_loglik_and_slopes(z, n, b)
        last = 0.0  # size of the last accepted full Newton step, else 0
        for _ in range(MAX_ITER):
            g = n - 2.0 * s_w
            h = s_h * -4.0
            if h >= 0.0:
                break
            ds = max(min(-g / h, MAX_STEP_LOG_BETA), -MAX_STEP_LOG_BETA)
            t = 1.0
            b_new = b
            nm, ne = cm, ce
            slack = -1.0  # taken at the line search's first comparison
            newton = False
            for _h in range(HALVINGS):
                b_try = b * _exp_step(t * ds)
                b_new = min(max(b_try, floor), bmax)
                size = abs(t * ds) if b_new == b_try else abs(math.log(b_new / b))
                newton = t == 1.0 and b_new == b_try and abs(ds) < MAX_STEP_LOG_BETA
                if t == 1.0 and (size <= NULL_TOL or (
                        newton and 0.0 < size <= QUADRATIC_RATIO * last
                        and size * size * size <= NULL_PREDICTED_TOL * last * last)):
                    return b_new  # the last step (see the docstring)
                nm, ne, n_w, n_h = _null_loglik_and_slopes(z, n, b_new)
                if slack < 0.0:
                    slack = 1e-12 * (abs(_ll_value(cm, ce)) + n)
                if _not_worse(nm, ne, cm, ce, slack):
                    break
                t *= 0.5
            step = size
            last = step if newton else 0.0
            b = b_new
            cm, ce = nm, ne
            s_w, s_h = n_w, n_h
            if step <= NULL_TOL:
                break
        return b

    @njit
    def glrt_update(buf, n, x0_prev, beta_prev, refit):  # noqa: ANN001, ANN202
        """One CauchyGLRT update on ``buf[:n]`` (order irrelevant: (40) is symmetric).

        Returns (status, x0, beta, beta0, log_lg): status 0 = Newton from the given start
        (warm when ``beta_prev > 0``, else robust), 1 = warm start failed and the robust start
        succeeded, 2 = degenerate window, -1 = both failed (caller falls back).  x0, beta,
        beta0 in the unit of the samples; log_lg clipped to [0, ln(1e300)].
        """
        return glrt_update_into(buf, n, x0_prev, beta_prev, refit, np.empty(n), np.empty(n))

    @njit
    def _sort_into(z, n, a):  # noqa: ANN001, ANN202
        """``a[:n]`` = ``z[:n]`` sorted ascending, equal values in their order in ``z`` (as a
        stable insertion sort): each value goes to its rank, the count of smaller values
        plus that of equal ones before it.  Branch-free counting loops (N^2 compares, which
        the compiler vectorises), no allocation; finite inputs."""
        for i in range(n):
            v = z[i]
            r = 0
            for j in range(n):
                r += z[j] < v
            for j in range(i):
                r += z[j] == v
            a[r] = v

    @njit
    def _pow2_scale(m):  # noqa: ANN001, ANN202
        """The reference's power-of-two scale of a window whose largest |x| is ``m``: the
        power of two at or below m (1 for m = 0), so the scaled window lies in (-2, 2)."""
        return 1.0 if m == 0.0 else math.ldexp(1.0, math.frexp(m)[1] - 1)

    @njit
    def _divide_into(src, n, scale, dst):  # noqa: ANN001, ANN202
        """``dst[:n] = src[:n] / scale`` for a power of two ``scale``: as a multiplication by
        1 / scale where that is a double (the same correctly rounded quotients), else by
        division."""
        if scale >= 1e-300:
            inv = 1.0 / scale
            for i in range(n):
                dst[i] = src[i] * inv
        else:
            for i in range(n):
                dst[i] = src[i] / scale

    @njit
    def glrt_update_into(buf, n, x0_prev, beta_prev, refit, z, a):  # noqa: ANN001, ANN202
        """:func:`glrt_update` with caller-provided scratch arrays ``z``, ``a`` of >= n floats
        (the scaled window and its sorted copy): no allocation per update."""
        m = 0.0
        xmin = buf[0]
        xmax = buf[0]
        for i in range(n):
            m = max(m, abs(buf[i]))
            xmin = min(xmin, buf[i])
            xmax = max(xmax, buf[i])
        scale = _pow2_scale(m)
        _divide_into(buf, n, scale, z)
        _sort_into(z, n, a)
        return _update_scaled(z, a, n, scale, xmin, xmax, x0_prev, beta_prev, refit)

    @njit
    def sorted_replace(srt, n, old, new, full):  # noqa: ANN001, ANN202
        """Keep ``srt[:n]`` the window sorted ascending when ``new`` enters it: with ``full``
        (the window was full) one value equal to ``old`` (the sample ``new`` overwrote)
        leaves and n stays; else ``srt[:n - 1]`` held the window before.  O(N): two
        branch-free counts (ranks) and one move of the values between the two places,
        instead of a sort per update.  Returns False (``srt`` unchanged) when ``old`` is not
        in ``srt[:n]``, i.e. ``srt`` does not hold the window: the caller re-sorts."""
        m = n if full else n - 1  # values held before
        below_new = 0
        for j in range(m):
            below_new += srt[j] < new
        if not full:  # insert at the rank of new
            for j in range(m, below_new, -1):
                srt[j] = srt[j - 1]
            srt[below_new] = new
            return True
        at = 0  # the first place of old: the count of smaller values
        for j in range(m):
            at += srt[j] < old
        if at == m or srt[at] != old:
            return False
        if old < new:  # the values between move down one place; new goes before the rest
            for j in range(at, below_new - 1):
                srt[j] = srt[j + 1]
            srt[below_new - 1] = new
        else:  # the values between move up one place
            for j in range(at, below_new, -1):
                srt[j] = srt[j - 1]
            srt[below_new] = new
        return True

    @njit
    def glrt_update_presorted(buf, srt, n, x0_prev, beta_prev, refit, z, a):  # noqa: ANN001, ANN202
        """:func:`glrt_update_into` where ``srt[:n]`` is ``buf[:n]`` sorted ascending (kept
        by :func:`sorted_replace`): the same result bit for bit (dividing by a power of two
        keeps the order, so the scaled sorted copy is the sorted scaled window) without the
        N^2 sort."""
        xmin = srt[0]
        xmax = srt[n - 1]
        scale = _pow2_scale(max(abs(xmin), abs(xmax)))
        _divide_into(buf, n, scale, z)
        _divide_into(srt, n, scale, a)
        return _update_scaled(z, a, n, scale, xmin, xmax, x0_prev, beta_prev, refit)

    @njit
    def _has_long_run(a, n):  # noqa: ANN001, ANN202
        """Whether the sorted ``a[:n]`` holds a run of at least h = ceil(n / 2) equal values:
        then some a[k] == a[k + h - 1].  Without one the longest run m has 2 m < n (n odd:
        m <= (n - 1) / 2; n even: m <= n / 2 - 1), so the degenerate rules (2 m > n and
        2 m == n) cannot apply.  One branch-free loop instead of the run count's branches."""
        h = (n + 1) // 2
        hits = 0
        for k in range(n - h + 1):
            hits += a[k] == a[k + h - 1]
        return hits > 0

    @njit
    def _update_scaled(z, a, n, scale, xmin, xmax, x0_prev, beta_prev, refit):  # noqa: ANN001, ANN202, C901
        """The update of :func:`glrt_update` after the power-of-two scaling: ``z`` the scaled
        window, ``a`` its sorted copy, ``xmin``/``xmax`` the window's extremes unscaled."""
        zmin = a[0]
        zmax = a[n - 1]
        s_ref = _robust_scale(a, n)
        floor = max(BETA_REL_FLOOR * s_ref, BETA_ABS_FLOOR)
        # degenerate rule: more than half the samples equal
        best_v = a[0]
        best_m = 1
        if _has_long_run(a, n):  # else 2 best_m < n: neither rule below applies
            run_v = a[0]
            run_m = 1
            for i in range(1, n):
                if a[i] == run_v:
                    run_m += 1
                else:
                    run_v = a[i]
                    run_m = 1
                if run_m > best_m:
                    best_v = run_v
                    best_m = run_m
        status = -1
        p = 0.0
        b = 0.0
        if 2 * best_m > n:
            status = 2
            p = best_v
            b = floor
        else:
            warm = math.isfinite(x0_prev) and math.isfinite(beta_prev) and beta_prev > 0.0
            if warm:
                p, b, ok = _newton(z, n, x0_prev / scale, beta_prev / scale, floor, zmin, zmax)
                if ok:
                    status = 0
            if status < 0:
                if n % 2 == 1:
                    med = a[n // 2]
                else:
                    med = (a[n // 2 - 1] + a[n // 2]) / 2.0
                p, b, ok = _newton(z, n, med, s_ref, floor, zmin, zmax)
                if ok:
                    status = 1 if warm else 0
        if status < 0:
            return status, 0.0, 0.0, 0.0, 0.0
        if 2 * best_m == n:
            # exactly N/2 equal: prefer the edge (c, floor) unless the fit is clearly better
            ll_fit = _loglik(z, n, p, b)
            if _loglik(z, n, best_v, floor) >= ll_fit - EDGE_SLACK * (abs(ll_fit) + n):
                status = 2
                p = best_v
                b = floor
        b2 = b * b
        if refit:
            b0 = _null_beta(z, n, b, floor, max(abs(zmin), abs(zmax)))  # the largest |z|
            # (41) with beta_0 = argmax p(x; 0, beta)
            acc = n * math.log(b / b0)
            b02 = b0 * b0
        else:
            b0 = b
            acc = 0.0
            b02 = b2
        # (42) sum log((b0^2 + x^2) / (b^2 + (x - x0)^2)) as one log of products (the numpy
        # reference takes N logs; the two agree to a few 1e-15 in log L_G, no cancellation)
        if min(b, b0) >= VECTOR_MIN_BETA and n <= VECTOR_MAX_N:
            acc += _log_ratio_vector(z, n, p, b2, b02)
        else:  # the product of the ratios, kept in range by frexp
            prod = 1.0
            expo = 0
            for i in range(n):
                d = z[i] - p
                t = (b02 + z[i] * z[i]) / (b2 + d * d)
                prod, expo = _times_in_range(prod, expo, t)
            m, e = math.frexp(prod)
            expo += e
            acc += math.log(m) + (expo * LN2_HI + expo * LN2_LO)
        if not acc > 0.0:
            acc = 0.0
        acc = min(acc, math.log(1e300))
        x0 = min(max(p * scale, xmin), xmax)
        return status, x0, max(b * scale, 5e-324), b0 * scale, acc
