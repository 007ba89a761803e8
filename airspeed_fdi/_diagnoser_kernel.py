"""numba kernel of the whole :class:`airspeed_fdi.Diagnoser`: one sample, or a whole trace.

The same mathematics, in the same floating-point order, as the streaming objects (the tested
reference): :class:`~airspeed_fdi.wind_ekf.WindEKF` (5)-(17), :class:`~airspeed_fdi.thrust_
observer.ThrustObserver` (32)-(37), :class:`~airspeed_fdi.whitening.ARWhitener` (Fig. 8),
:class:`~airspeed_fdi.glrt.CauchyGLRT` (39)-(42) (through :mod:`airspeed_fdi._glrt_kernel`),
:class:`~airspeed_fdi.reset.SlopeEstimator` (47) and :class:`~airspeed_fdi.decision.
DecisionLogic` (48), composed as in :meth:`Diagnoser._step`.  The state is the flat arrays of
:mod:`airspeed_fdi._diagnoser_state`; each component is a small function on its own segment
(``ekf_update``, ``observer_update``, ``whiten``, ``glrt_update``, ``slope_update``,
``decide``), so they can be re-composed (e.g. over a list of residual channels).  For
``detection = "v2"`` the detection and decision part is ``_step_v2`` over the functions of
:mod:`airspeed_fdi._v2_kernel` (matched GLRs, gust factor, clog detector, ray decision).

A sample the kernel cannot finish exactly as the reference would is handed back ("bail"):
the state is restored to before the sample and the caller runs that sample through the
objects.  That happens when the GLRT kernel needs the L-BFGS-B fallback (scipy), when the
reference would raise (a non-finite EKF innovation, a residual the GLRT refuses, an infinite
observer step count), and for a clock value close to a decimal rounding tie.  In all other
cases the result is the reference's, bit for bit where the libm calls are the same.

``AVAILABLE`` is False without numba; the functions are then undefined.
"""

from __future__ import annotations

import math

from airspeed_fdi import _glrt_kernel, _v2_kernel
from airspeed_fdi._diagnoser_state import (
    CLOG_NAME,
    D_ALARM_TIME,
    D_NORMAL_TIME,
    DS_ALARM,
    DS_ALARM_COUNT,
    DS_FAULT,
    DS_FIRED,
    DS_HOLD_EKF,
    DS_HOLD_OBS,
    DS_RESTORED,
    E_A,
    E_INNOV,
    E_INNOV_VAR,
    E_P00,
    E_P01,
    E_P02,
    E_P11,
    E_P12,
    E_P22,
    E_PSIW,
    E_V_GPS2AIR,
    E_VW,
    EKF_F,
    EKF_P,
    EKF_S,
    ES_GATED,
    ES_SKIPPED,
    G_BETA,
    G_BETA0,
    G_BUF,
    G_LOGSTAT,
    G_STAT,
    G_X0,
    GLRT_S,
    GS_HEAD,
    GS_METHOD,
    GS_N,
    L_FD,
    L_FE,
    L_FG,
    L_FO,
    L_FS,
    L_FW,
    L_N,
    L_ORDER,
    L_PD,
    L_PE,
    L_PO,
    L_PW,
    L_REFIT0,
    L_SD,
    L_SE,
    L_SG,
    L_SO,
    L_SS,
    L_SW,
    L_V2,
    L_V2C,
    L_V2D,
    L_V2F,
    L_V2H,
    L_V2P,
    L_V2S,
    L_V2W,
    L_W,
    LOGIC_F,
    LOGIC_P,
    LOGIC_S,
    N_OUT,
    O_INNOV,
    O_THETA_UU,
    O_THETA_UUALPHA,
    O_U_HAT,
    O_V_THRUST,
    OBS_F,
    OBS_P,
    OBS_S,
    OS_INITIALISED,
    OS_SUBSTEPS,
    OUT_INPUT_OK,
    PD_CONFIRM,
    PD_GAMMA1,
    PD_GAMMA2,
    PD_GAMMA3,
    PD_HOLD1,
    PD_HOLD2,
    PD_HOLD3,
    PD_ISO_DIRECTION,
    PD_ISO_TIME,
    PD_R_AXIS,
    PD_RDOT_AXIS,
    PD_RULE_TWO,
    PE_Q_A,
    PE_Q_PSIW,
    PE_Q_VW,
    PE_R,
    PO_ADAPT,
    PO_GAIN,
    PO_MASS,
    PO_MODEL_TWO,
    PO_SQRT_GA,
    PO_TNN,
    PO_TNU,
    PO_WING_AREA,
    PT_EKF_GATE,
    PT_GAMMA1,
    PT_GAMMA2,
    PT_GAMMA3,
    PT_GATE_TIMEOUT,
    PT_N_MAX,
    PT_OBS_GATE,
    PT_SETTLE,
    PT_V_MAX,
    SL_BUF,
    SL_LEVEL,
    SL_SLOPE,
    SL_SR,
    SL_ST,
    SL_STR,
    SL_STT,
    SL_TREF,
    SLOPE_S,
    SS_HEAD,
    SS_N,
    SS_SINCE,
    T_GATED_TIME,
    T_LAST,
    T_PENDING_DT,
    T_TIME,
    TS_GATES_RELEASED,
    V2_P,
    V2_S,
    VC_SQ,
    VF_CLOG,
    VF_CONF,
    VP_GAMMA,
    VS_ALARM,
    VS_FAULT,
    VS_HOLD_EKF,
    VS_HOLD_OBS,
    VS_RESTORED,
    WH_S,
    WS_COUNT,
)
from airspeed_fdi.atmosphere import (
    _EXP,
    _H_SCALE_M,
    H_TROPOPAUSE_M,
    LAPSE_K_M,
    P0_PA,
    P11_PA,
    R_AIR_J_KG_K,
    T0_K,
    T11_K,
)
from airspeed_fdi.decision import DIRECTIONS
from airspeed_fdi.faults import FAULT_GPS_WIND, FAULT_PITOT, FAULT_PROPULSION
from airspeed_fdi.glrt import LOG_SATURATION, MIN_SAMPLES, SATURATION
from airspeed_fdi.thrust_observer import G_M_S2, MAX_SUBSTEPS, RK4_MAX_STEP
from airspeed_fdi.wind_ekf import _V_REL_FLOOR2, PI, TAU, V_REL_FLOOR_M_S

try:
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

AVAILABLE = numba is not None and _glrt_kernel.AVAILABLE and _v2_kernel.AVAILABLE
OK, BAIL = 0, 1  #: status of one sample: done, or handed back to the reference path
SNAPSHOT_EVERY = 256  #: samples between the saved states of a trace run (see _run_samples)
HALF_PI = 0.5 * math.pi
#: Table II fault directions of codes 1, 2, 3, taken from airspeed_fdi.decision (compile-time
#: constants of the kernel: one table for both paths)
_DIRECTIONS = tuple(tuple(float(v) for v in DIRECTIONS[code])
                    for code in (FAULT_PITOT, FAULT_GPS_WIND, FAULT_PROPULSION))
assert (FAULT_PITOT, FAULT_GPS_WIND, FAULT_PROPULSION) == (1, 2, 3)
H_P_MIN, H_P_MAX = -1000.0, 20000.0  # airspeed_fdi.diagnoser.H_P_RANGE (asserted in tests)
MAX_SUBSTEP = 0.5  # airspeed_fdi.diagnoser.MAX_SUBSTEP (asserted in tests)
_SPLIT = 134217729.0  # 2^27 + 1, Dekker's splitting constant
_NS_LIMIT = 4.0e15  # clock values up to 4e6 s (1111 h) in nanoseconds stay exact integers

if AVAILABLE:
    import numpy as np

    from airspeed_fdi import _numba_cache

    _numba_cache.install()  # cache by the content of all the kernels' sources
    njit = numba.njit(cache=True, nogil=True)
    #: inlined into the caller at numba's IR level: no call, and the segment views it takes
    #: need no reference counting across a call boundary (issue 9: ~14 ns a view)
    njit_inline = numba.njit(cache=True, nogil=True, inline="always")

    # -------------------------------------------------------------- small helpers
    @njit
    def round_ns(x):  # noqa: ANN001, ANN202
        """CPython's ``round(x, 9)`` -> (value, ok): the double nearest to N / 1e9, N the
        exact x 1e9 rounded to the nearest integer.  ok False near a tie or beyond 4e6 s."""
        hi = x * 1e9
        if not abs(hi) < _NS_LIMIT:
            return x, False
        c = _SPLIT * x  # Dekker's two-product: hi + lo == x * 1e9 exactly
        xh = c - (c - x)
        xl = x - xh
        c = _SPLIT * 1e9
        yh = c - (c - 1e9)
        yl = 1e9 - yh
        lo = ((xh * yh - hi) + xh * yl + xl * yh) + xl * yl
        n0 = float(round(hi))
        frac = (hi - n0) + lo
        if abs(abs(frac) - 0.5) < 1e-6:
            return x, False
        if frac > 0.5:
            n0 += 1.0
        elif frac < -0.5:
            n0 -= 1.0
        return n0 / 1e9, True

    @njit
    def wrap_angle(angle):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.wind_ekf.wrap_angle`: IEEE remainder by 2 pi, to (-pi, pi]."""
        w = np.fmod(angle, TAU)  # exact; |w| > pi is brought back exactly (Sterbenz)
        if w > PI:
            w -= TAU
        elif w < -PI:
            w += TAU
        return w + TAU if w <= -PI else w

    @njit
    def inputs_ok(v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p, v_max,  # noqa: ANN001, ANN202
                  n_max):
        """:func:`airspeed_fdi.diagnoser.inputs_ok`: finite and physically possible."""
        if not (math.isfinite(v_pitot) and math.isfinite(v_gps) and math.isfinite(psi_gps)
                and math.isfinite(theta) and math.isfinite(n_prop) and math.isfinite(alpha)
                and math.isfinite(h_p)):
            return False
        return (0.0 <= v_pitot <= v_max and 0.0 <= v_gps <= v_max and 0.0 <= n_prop <= n_max
                and abs(theta) <= HALF_PI and abs(alpha) <= HALF_PI
                and H_P_MIN <= h_p <= H_P_MAX)

    @njit
    def isa_density(h):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.atmosphere.isa_density` (ISA, rho = p / (R T)), h checked."""
        if h <= H_TROPOPAUSE_M:
            t = T0_K - LAPSE_K_M * h
            return P0_PA * (t / T0_K) ** _EXP / (R_AIR_J_KG_K * t)
        return (P11_PA * math.exp(-(h - H_TROPOPAUSE_M) / _H_SCALE_M)
                / (R_AIR_J_KG_K * T11_K))

    # -------------------------------------------------------------- components
    @njit_inline
    def ekf_update(f, s, p, v_pitot, v_gps, psi_gps, hold, gps_valid, gate):  # noqa: ANN001, ANN202
        """:meth:`WindEKF.update` (5)-(17) on the EKF segment -> (R1, ok); ok False where the
        reference raises (non-finite innovation), with the segment partly written."""
        if not gps_valid:
            f[E_INNOV] = 0.0
            s[ES_SKIPPED] = 1
            if not hold:  # (12)
                f[E_P00] += p[PE_Q_VW]
                f[E_P11] += p[PE_Q_PSIW]
                f[E_P22] += p[PE_Q_A]
            return 0.0, True
        s[ES_SKIPPED] = 0
        v_w = f[E_VW]
        a = f[E_A]
        d = f[E_PSIW] - psi_gps
        c = math.cos(d)
        sn = math.sin(d)
        r2 = v_w * v_w + v_gps * v_gps - 2.0 * v_gps * v_w * c  # (5)
        root = math.sqrt(r2) if r2 > _V_REL_FLOOR2 else V_REL_FLOOR_M_S
        h = a * root  # (9)
        innov = v_pitot - h  # (13), (17) R1
        if not math.isfinite(innov):
            return innov, False
        h0 = a * (v_w - v_gps * c) / root  # (10)
        h1 = a * v_w * v_gps * sn / root
        h2 = root
        p00, p01, p02 = f[E_P00], f[E_P01], f[E_P02]
        p11, p12, p22 = f[E_P11], f[E_P12], f[E_P22]
        if not hold:  # (11) x_k|k-1 = x_k-1|k-1, (12) P_k|k-1 = P_k-1|k-1 + Q
            p00 += p[PE_Q_VW]
            p11 += p[PE_Q_PSIW]
            p22 += p[PE_Q_A]
        b0 = p00 * h0 + p01 * h1 + p02 * h2  # b = P H'
        b1 = p01 * h0 + p11 * h1 + p12 * h2
        b2 = p02 * h0 + p12 * h1 + p22 * h2
        S = h0 * b0 + h1 * b1 + h2 * b2 + p[PE_R]  # S = H P H' + R
        f[E_INNOV] = innov
        f[E_INNOV_VAR] = S
        f[E_V_GPS2AIR] = h
        gated = gate > 0.0 and innov * innov > gate * gate * S
        s[ES_GATED] = gated
        if hold:
            return innov, True
        if gated:  # innovation gate: time update only
            f[E_P00], f[E_P11], f[E_P22] = p00, p11, p22
            return innov, True
        k0 = b0 / S  # (14) K = P H' (H P H' + R)^-1
        k1 = b1 / S
        k2 = b2 / S
        v_w += k0 * innov  # (15) x = x + K y
        psi_w = f[E_PSIW] + k1 * innov
        f[E_A] = a + k2 * innov
        # (16) Joseph form (I - K H) P (I - K H)' + K R K' = P - K b' - b K' + S K K'
        p00 += (S * k0 - 2.0 * b0) * k0
        p11 += (S * k1 - 2.0 * b1) * k1
        p22 += (S * k2 - 2.0 * b2) * k2
        p01 += S * k0 * k1 - k0 * b1 - b0 * k1
        p02 += S * k0 * k2 - k0 * b2 - b0 * k2
        p12 += S * k1 * k2 - k1 * b2 - b1 * k2
        if v_w < 0.0:  # (-v_w, psi_w + pi) gives the same h; keep v_w >= 0
            v_w = -v_w
            psi_w += PI
            p01 = -p01
            p02 = -p02
        if psi_w > PI or psi_w <= -PI:
            psi_w = wrap_angle(psi_w)
        f[E_VW] = v_w
        f[E_PSIW] = psi_w
        f[E_P00], f[E_P01], f[E_P02] = p00, p01, p02
        f[E_P11], f[E_P12], f[E_P22] = p11, p12, p22
        return innov, True

    @njit_inline
    def observer_update(f, s, p, v_pitot, theta, n, dt, rho, alpha, hold):  # noqa: ANN001, ANN202
        """:meth:`ThrustObserver.update` (32)-(37), RK4 sub-steps, on the observer segment.

        Returns 1 (done; R2 in ``f[O_INNOV]``), 0 where the reference raises ValueError
        (non-finite state: the segment is left as the reference leaves it) or -1 where it
        raises anything else (an infinite sub-step count: bail)."""
        if s[OS_INITIALISED] == 0:
            f[O_U_HAT] = v_pitot
            s[OS_INITIALISED] = 1
        m = p[PO_MASS]
        u = f[O_U_HAT]
        t1 = f[O_THETA_UU]
        t2 = f[O_THETA_UUALPHA]
        innov = v_pitot - u  # (37) R2 = v_pitot - u_hat
        if hold:
            L = 0.0
            ga = 0.0
        else:
            L = p[PO_GAIN]
            ga = p[PO_ADAPT]
        al = alpha if p[PO_MODEL_TWO] != 0.0 else 0.0
        # inputs held over the step: u' = c0 + c1 u + kf u^2 (t1 + al t2) + L (v - u)   (32)
        c0 = -G_M_S2 * math.sin(theta) + p[PO_TNN] * rho * n * n / m
        c1 = p[PO_TNU] * rho * n / m
        kf = rho * p[PO_WING_AREA] / (2.0 * m)  # (31) F1 = kf u^2, F2 = F1 alpha
        f1 = kf * u * u
        lam = abs(c1 + 2.0 * kf * u * (t1 + al * t2) - L)
        osc = 0.0 if ga == 0.0 else p[PO_SQRT_GA] * math.sqrt(
            (1.0 + al * al) * f1 * (f1 + 2.0 * kf * abs(u * innov)))
        ns = 1
        if (lam + osc) * dt > RK4_MAX_STEP:
            q = (lam + osc) * dt / RK4_MAX_STEP
            if q == math.inf:  # the reference's math.ceil raises OverflowError
                return -1
            ns = MAX_SUBSTEPS if q > MAX_SUBSTEPS else min(MAX_SUBSTEPS, math.ceil(q))
        h = dt / ns
        v = v_pitot
        for _ in range(ns):
            # classic RK4; k = (du, dTheta_uu / F-common factor g, with dTheta_uualpha = g al)
            f1 = kf * u * u
            e = v - u
            du1 = c0 + c1 * u + f1 * (t1 + al * t2) + L * e  # (32)
            g1 = ga * f1 * e  # (33)
            ua = u + 0.5 * h * du1
            t1a = t1 + 0.5 * h * g1
            t2a = t2 + 0.5 * h * g1 * al
            f1 = kf * ua * ua
            e = v - ua
            du2 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g2 = ga * f1 * e
            ua = u + 0.5 * h * du2
            t1a = t1 + 0.5 * h * g2
            t2a = t2 + 0.5 * h * g2 * al
            f1 = kf * ua * ua
            e = v - ua
            du3 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g3 = ga * f1 * e
            ua = u + h * du3
            t1a = t1 + h * g3
            t2a = t2 + h * g3 * al
            f1 = kf * ua * ua
            e = v - ua
            du4 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e
            g4 = ga * f1 * e
            u += h / 6.0 * (du1 + 2.0 * du2 + 2.0 * du3 + du4)
            dth = h / 6.0 * (g1 + 2.0 * g2 + 2.0 * g3 + g4)
            t1 += dth
            t2 += dth * al
        if not (math.isfinite(u) and math.isfinite(t1) and math.isfinite(t2)):
            return 0
        f[O_INNOV] = innov
        f[O_V_THRUST] = f[O_U_HAT]
        f[O_U_HAT] = u
        f[O_THETA_UU] = t1
        f[O_THETA_UUALPHA] = t2
        s[OS_SUBSTEPS] = ns
        return 1

    @njit_inline
    def whiten_at(F, S, P, fo, so, po, order, r):  # noqa: ANN001, ANN202
        """:meth:`ARWhitener.update` (Fig. 8) on the whitener segments at ``F[fo:]`` (the
        past samples), ``S[so:]`` and ``P[po:]`` (a_1..a_order): e_k = r_k - sum_i a_i
        r_{k-i}."""
        e = r
        if S[so + WS_COUNT] >= order:
            for i in range(order):
                e -= P[po + i] * F[fo + i]
        else:
            S[so + WS_COUNT] += 1
        for i in range(order - 1, 0, -1):
            F[fo + i] = F[fo + i - 1]
        if order > 0:
            F[fo] = r
        return e

    @njit_inline
    def whiten(past, s, coeffs, r):  # noqa: ANN001, ANN202
        """:func:`whiten_at` on segments given as views (``past``, ``s``, ``coeffs``)."""
        return whiten_at(past, s, coeffs, 0, 0, 0, coeffs.size, r)

    @njit_inline
    def glrt_update(f, s, window, refit, r, z, a):  # noqa: ANN001, ANN202
        """:meth:`CauchyGLRT.update` (39)-(42) on the GLRT segment -> (L_G, ok); ok False
        where the reference would raise or fall back to scipy (then bail).  ``z``, ``a``:
        scratch of ``window`` floats each."""
        if not math.isfinite(r):
            return 0.0, False
        buf = f[G_BUF:G_BUF + window]
        srt = f[G_BUF + window:G_BUF + 2 * window]  # the window sorted
        head = s[GS_HEAD]
        old = buf[head]
        buf[head] = r
        s[GS_HEAD] = head + 1 if head + 1 < window else 0
        n = s[GS_N]
        full = n == window
        if not full:
            n += 1
            s[GS_N] = n
        if not _glrt_kernel.sorted_replace(srt, n, old, r, full):
            for i in range(n):  # cannot happen for a segment packed or kept here
                srt[i] = buf[i]
            srt[:n].sort()
        if n < MIN_SAMPLES:
            return f[G_STAT], True
        status, x0, beta, beta0, log_lg = _glrt_kernel.glrt_update_presorted(
            buf, srt, n, f[G_X0], f[G_BETA], refit, z, a)
        if status < 0:
            return 0.0, False
        s[GS_METHOD] = status
        f[G_X0] = x0
        f[G_BETA] = beta
        f[G_BETA0] = beta0
        f[G_LOGSTAT] = log_lg
        stat = SATURATION if log_lg >= LOG_SATURATION else math.exp(log_lg)
        f[G_STAT] = stat
        return stat, True

    @njit
    def _slope_recompute(F, fo, window, n, oldest):  # noqa: ANN001, ANN202
        """:meth:`SlopeEstimator._recompute` on the slope segment at ``F[fo:]``: the sums
        re-anchored at the time in slot ``oldest`` -> (t_ref, st, stt, sr, s_tr)."""
        tb = fo + SL_BUF
        rb = tb + window
        t_ref = F[tb + oldest]
        st = 0.0
        stt = 0.0
        sr = 0.0
        s_tr = 0.0
        for i in range(n):
            tau = F[tb + i] - t_ref
            st += tau
            stt += tau * tau
            sr += F[rb + i]
            s_tr += tau * F[rb + i]
        return t_ref, st, stt, sr, s_tr

    @njit_inline
    def slope_update_at(F, S, fo, so, window, t, r):  # noqa: ANN001, ANN202
        """:meth:`SlopeEstimator.update` on the slope segments at ``F[fo:]``, ``S[so:]``:
        least-squares slope (47) -> (slope, ok).  Offsets instead of segment views, and the
        running sums in locals, loaded and stored once (issue 9: no view per call)."""
        if not (math.isfinite(t) and math.isfinite(r)):
            return 0.0, False
        tb = fo + SL_BUF
        rb = tb + window
        head = S[so + SS_HEAD]
        n = S[so + SS_N]
        if n and t < F[tb + (head - 1 if head > 0 else window - 1)]:
            return 0.0, False
        t_ref = F[fo + SL_TREF]
        st, stt = F[fo + SL_ST], F[fo + SL_STT]
        sr, s_tr = F[fo + SL_SR], F[fo + SL_STR]
        if n == window:  # drop the oldest sample from the sums
            tau_old = F[tb + head] - t_ref
            r_old = F[rb + head]
            st -= tau_old
            stt -= tau_old * tau_old
            sr -= r_old
            s_tr -= tau_old * r_old
        else:
            n += 1
            S[so + SS_N] = n
        F[tb + head] = t
        F[rb + head] = r
        head = head + 1 if head + 1 < window else 0  # (head + 1) % window
        S[so + SS_HEAD] = head
        since = S[so + SS_SINCE] + 1
        if n == 1 or since >= window:
            t_ref, st, stt, sr, s_tr = _slope_recompute(F, fo, window, n,
                                                        head if n == window else 0)
            since = 0
        else:
            tau = t - t_ref
            st += tau
            stt += tau * tau
            sr += r
            s_tr += tau * r
        S[so + SS_SINCE] = since
        den = n * stt - st * st  # (47) denominator, times shifted by t_ref
        if n < 2 or not den > 1e-12 * n * stt:
            slope = 0.0
        else:
            slope = (n * s_tr - st * sr) / den  # (47)
        F[fo + SL_TREF] = t_ref
        F[fo + SL_ST], F[fo + SL_STT], F[fo + SL_SR], F[fo + SL_STR] = st, stt, sr, s_tr
        F[fo + SL_SLOPE] = slope
        # the fitted line at the newest time: mean(r) + slope (tau_now - mean(tau))
        F[fo + SL_LEVEL] = (sr + slope * (n * (t - t_ref) - st)) / n
        return slope, True

    @njit_inline
    def slope_update(f, s, window, t, r):  # noqa: ANN001, ANN202
        """:meth:`SlopeEstimator.update` on a slope segment given as views -> (slope, ok)."""
        return slope_update_at(f, s, 0, 0, window, t, r)

    @njit_inline
    def slopes_update(F, S, L, r1, r2, r3, gps_valid):  # noqa: ANN001, ANN202
        """(47) least-squares slopes and levels of R1..R3 over the slope window, on their
        segments (R1 and R3 only with a GPS fix) -> (ok, r1_dot, r2_dot, l1, l2, l3)."""
        swin, fs, ss = L[L_W], L[L_FS], L[L_SS]
        ssize = SL_BUF + 2 * swin
        time = F[T_TIME]
        r1_dot = 0.0
        if gps_valid:
            r1_dot, ok = slope_update_at(F, S, fs, ss, swin, time, r1)
            if not ok:
                return False, 0.0, 0.0, 0.0, 0.0, 0.0
        r2_dot, ok = slope_update_at(F, S, fs + ssize, ss + SLOPE_S, swin, time, r2)
        if not ok:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0
        if gps_valid:
            _, ok = slope_update_at(F, S, fs + 2 * ssize, ss + 2 * SLOPE_S, swin, time, r3)
            if not ok:
                return False, 0.0, 0.0, 0.0, 0.0, 0.0
        return (True, r1_dot, r2_dot, F[fs + SL_LEVEL], F[fs + ssize + SL_LEVEL],
                F[fs + 2 * ssize + SL_LEVEL])

    @njit
    def _fired_bits(p, g1, g2, g3):  # noqa: ANN001, ANN202
        bits = 0
        if g1 >= p[PD_GAMMA1]:
            bits |= 2
        if g2 >= p[PD_GAMMA2]:
            bits |= 4
        if g3 >= p[PD_GAMMA3]:
            bits |= 8
        return bits

    @njit
    def isolate_table(fired):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.decision.isolate` on a bit set (bit i = residual i fired)."""
        if fired == 0:
            return 0
        if fired == 6:  # {1, 2}
            return 1
        if fired == 10:  # {1, 3}
            return 2
        if fired == 12:  # {2, 3}
            return 3
        return 9

    @njit
    def isolate_direction(o1, o2, o3):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.decision.isolate_direction` with min_cos 0.9 (Table II signs)."""
        norm = math.sqrt(0.0 + o1 * o1 + o2 * o2 + o3 * o3)
        if not norm > 0.0:
            return 9
        best = 9
        best_cos = 0.9
        for code in range(1, 4):
            d0, d1, d2 = _DIRECTIONS[code - 1]
            cos = abs(0.0 + o1 * d0 + o2 * d1 + o3 * d2) / (
                norm * math.sqrt(0.0 + d0 * d0 + d1 * d1 + d2 * d2))
            if cos >= best_cos:
                best = code
                best_cos = cos
        return best

    @njit_inline
    def decide(f, s, p, g1, g2, g3, r1, r1_dot, r2, r2_dot, dt, o1, o2, o3):  # noqa: ANN001, ANN202
        """:meth:`DecisionLogic.update` (hold, alarm, isolation, (48) return to normal) on the
        logic segment; returns R4."""
        # (48) R4 = (R/R^t)^2 + (dR/dR^t)^2, the larger on R1 and R2
        r4 = _v2_kernel.r4_ellipse(r1 / p[PD_R_AXIS], r1_dot / p[PD_RDOT_AXIS],
                                   r2 / p[PD_R_AXIS], r2_dot / p[PD_RDOT_AXIS])
        direction = p[PD_ISO_DIRECTION] != 0.0
        if s[DS_ALARM] == 0:
            # Section VIII: hold each estimator at hold_fraction * gamma_i.
            hold_ekf = g1 >= p[PD_HOLD1]
            hold_obs = g2 >= p[PD_HOLD2]
            s[DS_HOLD_EKF] = hold_ekf
            s[DS_HOLD_OBS] = hold_obs
            if hold_ekf or hold_obs or g3 >= p[PD_HOLD3]:
                s[DS_FIRED] |= _fired_bits(p, g1, g2, g3)
            else:
                s[DS_FIRED] = 0  # the suspicion episode ended without an alarm
            fired = s[DS_FIRED]
            rule = p[PD_RULE_TWO]  # alarm-rule code: 0 paper, 1 two_of_three, 2 any
            if rule == 2.0:
                due = fired != 0
            elif rule == 1.0:
                due = ((fired >> 1) & 1) + ((fired >> 2) & 1) + ((fired >> 3) & 1) >= 2
            else:
                due = (fired & 6) == 6
            if due:
                s[DS_ALARM] = 1
                s[DS_ALARM_COUNT] += 1
                s[DS_RESTORED] = 0
                s[DS_FAULT] = isolate_direction(o1, o2, o3) if direction \
                    else isolate_table(fired)
                s[DS_HOLD_EKF] = 1
                s[DS_HOLD_OBS] = 1
                f[D_NORMAL_TIME] = 0.0
                f[D_ALARM_TIME] = 0.0
        else:
            f[D_ALARM_TIME] += dt
            if f[D_ALARM_TIME] <= p[PD_ISO_TIME]:
                s[DS_FIRED] |= _fired_bits(p, g1, g2, g3)
                s[DS_FAULT] = isolate_direction(o1, o2, o3) if direction \
                    else isolate_table(s[DS_FIRED])
            # Section IX: confirm return to normal by R4 <= 1 together with H0 of all GLRTs.
            h0 = g1 < p[PD_GAMMA1] and g2 < p[PD_GAMMA2] and g3 < p[PD_GAMMA3]
            f[D_NORMAL_TIME] = f[D_NORMAL_TIME] + dt if (r4 <= 1.0 and h0) else 0.0
            if f[D_NORMAL_TIME] >= p[PD_CONFIRM]:
                s[DS_ALARM] = 0
                s[DS_FAULT] = 0
                s[DS_HOLD_EKF] = 0
                s[DS_HOLD_OBS] = 0
                s[DS_RESTORED] = 1
                s[DS_FIRED] = 0
                f[D_NORMAL_TIME] = 0.0
        return r4

    # -------------------------------------------------------------- the composition
    @njit
    def _copy(src, dst):  # noqa: ANN001, ANN202
        """dst[:] = src as a plain loop (numba's slice assignment is several times slower)."""
        for i in range(src.size):
            dst[i] = src[i]

    @njit
    def _reject(F):  # noqa: ANN001, ANN202
        """A rejected sample: the previous record with input_ok False."""
        F[T_LAST + OUT_INPUT_OK] = 0.0
        return OK

    @njit_inline
    def _step_v2(P, L, F, S, v_pitot, v_gps, psi_gps, gps_valid, r1, r2, r3, v_gps2air,  # noqa: ANN001, ANN202
                 v_thrust, dt, ef, of, ds):
        """:meth:`Diagnoser._step_v2` from the residuals on: gust factor, whitening and the
        matched GLRs, the clog channel, slopes (47), :class:`RayDecisionLogic`, the record.
        ``ds``: the paper logic's S segment (its holds gate the estimators); the v2 logic
        keeps it in step."""
        f0, s0, p0, w = L[L_V2F], L[L_V2S], L[L_V2P], L[L_V2W]
        hn, cn = L[L_V2H], L[L_V2C]
        vf = F[f0:f0 + VF_CLOG + VC_SQ + 2 * w + 3 * hn + cn]
        vs = S[s0:s0 + V2_S]
        vp = P[p0:p0 + V2_P]
        _v2_kernel.gust_update(vf, vs, vp, v_pitot)
        _v2_kernel.remember(vf, vs, w, hn, ef[E_VW], ef[E_PSIW], ef[E_A])
        order = L[L_ORDER]
        fw, sw, pw = L[L_FW], L[L_SW], L[L_PW]
        feed = F[T_TIME] > P[PT_SETTLE]
        if feed and gps_valid:  # the turn gate follows the samples R1 and R3 are fed
            _v2_kernel.feed_course(vf, vs, w, hn, cn, psi_gps)
        if feed:
            if gps_valid:
                e = whiten(F[fw:fw + order], S[sw:sw + WH_S], P[pw:pw + order], r1)
                _v2_kernel.feed_residual(F, S, P, L, 0, e, r1, v_gps)
            e = whiten(F[fw + order:fw + 2 * order], S[sw + WH_S:sw + 2 * WH_S],
                       P[pw + order:pw + 2 * order], r2)
            _v2_kernel.feed_residual(F, S, P, L, 1, e, r2, v_gps)
            if gps_valid:
                e = whiten(F[fw + 2 * order:fw + 3 * order], S[sw + 2 * WH_S:sw + 3 * WH_S],
                           P[pw + 2 * order:pw + 3 * order], r3)
                _v2_kernel.feed_residual(F, S, P, L, 2, e, r3, v_gps)
            # the optional adaptation drift follows the observer's Theta_uu
            if L[L_V2D + 3] > 0 and not _v2_kernel.drift_update(F, S, P, L, of[O_THETA_UU]):
                return BAIL
        ok, r1_dot, r2_dot, l1, l2, _ = slopes_update(F, S, L, r1, r2, r3, gps_valid)
        if not ok:
            return BAIL
        if feed and gps_valid:
            _v2_kernel.clog_update(vf, vs, vp, w, v_pitot, v_gps)
        elif feed:
            _v2_kernel.gps_lost(F, S, L)
        closed = _v2_kernel.closed_gates(vf, vs, vp, L, w, hn)
        g1, z1, a1 = _v2_kernel.channel(F, S, P, L, vf, vp, 0, closed)
        g2, z2, a2 = _v2_kernel.channel(F, S, P, L, vf, vp, 1, closed)
        g3, z3, a3 = _v2_kernel.channel(F, S, P, L, vf, vp, 2, closed)
        factor = _v2_kernel.gust_factor(vf, vp)
        gc = vf[VF_CLOG + _v2_kernel.VC_STAT] / factor / vp[_v2_kernel.VP_THRESHOLDS + CLOG_NAME]
        _v2_kernel.floated(F, L, vf, vp, closed)
        r4, rollback = _v2_kernel.decide_v2(vf, vs, vp, g1, g2, g3, gc, l1, r1_dot, l2, r2_dot,
                                            dt, r1, r2, r3, a1, a2, a3)
        if rollback > 0:  # the wind EKF back to its state before the fault's onset
            ef[E_VW], ef[E_PSIW], ef[E_A] = _v2_kernel.recall(vf, vs, w, hn, rollback)
            fired, theta_ref = _v2_kernel.drift_reference(F, S, P, L, vf, vp)
            if fired:  # the adaptation drift took part: Theta_uu back to its reference,
                of[O_THETA_UU] = theta_ref  # u_hat to the rolled-back EKF's airspeed (9)
                if gps_valid:
                    of[O_U_HAT] = _v2_kernel.wind_airspeed(ef[E_VW], ef[E_PSIW], ef[E_A],
                                                           v_gps, psi_gps)
        # the estimators' holds are read from the paper logic's segment: keep it in step
        ds[DS_HOLD_EKF] = vs[VS_HOLD_EKF]
        ds[DS_HOLD_OBS] = vs[VS_HOLD_OBS]
        out = F[T_LAST:T_LAST + N_OUT]
        out[0], out[1], out[2] = r1, r2, r3
        out[3], out[4], out[5] = g1, g2, g3
        out[6] = r4
        out[7] = vs[VS_ALARM]
        out[8] = vs[VS_FAULT]
        out[9] = vs[VS_HOLD_EKF] != 0 or vs[VS_HOLD_OBS] != 0
        out[10] = vs[VS_RESTORED]
        out[11], out[12], out[13] = ef[E_VW], ef[E_PSIW], ef[E_A]
        out[14], out[15] = of[O_U_HAT], of[O_THETA_UU]
        out[16], out[17] = v_gps2air, v_thrust
        out[18] = g1 >= vp[VP_GAMMA]
        out[19] = g2 >= vp[VP_GAMMA + 1]
        out[20] = g3 >= vp[VP_GAMMA + 2]
        out[21] = 1.0
        out[22] = factor
        out[23] = vf[VF_CONF]
        out[24] = gc
        out[25] = gc >= vp[VP_GAMMA + 3]
        out[26], out[27], out[28] = z1, z2, z3
        return OK

    @njit
    def diagnoser_step(P, L, F, S, W, v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p,  # noqa: ANN001, ANN202, C901
                       gps_valid, dt):
        """:meth:`Diagnoser._step` on the state arrays; the record goes to ``F[T_LAST:]``.

        ``W``: scratch of 2 N floats for the GLRT.  Returns OK, or BAIL with the arrays partly
        written (the caller restores them).
        """
        t, ok = round_ns(F[T_TIME] + dt)
        if not ok:
            return BAIL
        F[T_TIME] = t
        if not inputs_ok(v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p, P[PT_V_MAX],
                         P[PT_N_MAX]):
            F[T_PENDING_DT] += dt
            return _reject(F)
        window, order = L[L_N], L[L_ORDER]
        fe, fo, fd = L[L_FE], L[L_FO], L[L_FD]
        ef, es, ep = F[fe:fe + EKF_F], S[L[L_SE]:L[L_SE] + EKF_S], P[L[L_PE]:L[L_PE] + EKF_P]
        of, os_, op = F[fo:fo + OBS_F], S[L[L_SO]:L[L_SO] + OBS_S], P[L[L_PO]:L[L_PO] + OBS_P]
        df, ds, dp = F[fd:fd + LOGIC_F], S[L[L_SD]:L[L_SD] + LOGIC_S], \
            P[L[L_PD]:L[L_PD] + LOGIC_P]
        rho = isa_density(h_p)

        # R2 (37): the thrust observer first; a step that would make its state non-finite
        # rejects the sample (a catch-up over several sub-steps is rolled back).
        step_dt = dt + F[T_PENDING_DT]
        catch_up = step_dt > MAX_SUBSTEP + dt
        backup = (of[O_U_HAT], of[O_THETA_UU], of[O_THETA_UUALPHA], of[O_V_THRUST],
                  of[O_INNOV], os_[OS_INITIALISED], os_[OS_SUBSTEPS])
        gating = S[TS_GATES_RELEASED] == 0
        obs_gate = P[PT_OBS_GATE]
        obs_outside = obs_gate > 0.0 and abs(v_pitot - of[O_U_HAT]) > obs_gate
        hold_obs = ds[DS_HOLD_OBS] != 0 or (gating and obs_outside)
        while True:  # catch up on rejected samples in bounded steps, then the last step
            last = not step_dt > MAX_SUBSTEP + dt
            done = observer_update(of, os_, op, v_pitot, theta, n_prop,
                                   step_dt if last else MAX_SUBSTEP, rho, alpha, hold_obs)
            if last or done != 1:
                break
            step_dt -= MAX_SUBSTEP
        if done == -1:
            return BAIL
        if done == 0:
            if catch_up:
                (of[O_U_HAT], of[O_THETA_UU], of[O_THETA_UUALPHA], of[O_V_THRUST],
                 of[O_INNOV], os_[OS_INITIALISED], os_[OS_SUBSTEPS]) = backup
            F[T_PENDING_DT] += dt
            return _reject(F)
        F[T_PENDING_DT] = 0.0
        r2 = of[O_INNOV]
        v_thrust = of[O_V_THRUST]  # the prediction R2 was taken against
        # R1 (17): innovation of the wind EKF, held after detection starts.
        hold_ekf = ds[DS_HOLD_EKF] != 0
        r1, ok = ekf_update(ef, es, ep, v_pitot, v_gps, psi_gps, hold_ekf, gps_valid,
                            P[PT_EKF_GATE] if gating else 0.0)
        if not ok:
            return BAIL
        v_gps2air = ef[E_V_GPS2AIR]
        if not math.isfinite(v_gps2air):  # no GPS sample yet: nothing to compare
            v_gps2air = v_thrust
        g = P[PT_EKF_GATE]
        ekf_outside = gps_valid and g > 0.0 and r1 * r1 > g * g * ef[E_INNOV_VAR]
        # Gates open again after gate_timeout s of continuous rejection without a hold.
        if not (obs_outside or ekf_outside):
            F[T_GATED_TIME] = 0.0
            S[TS_GATES_RELEASED] = 0
        elif not (hold_ekf or ds[DS_HOLD_OBS] != 0 or S[TS_GATES_RELEASED] != 0):
            F[T_GATED_TIME] += dt
            S[TS_GATES_RELEASED] = F[T_GATED_TIME] >= P[PT_GATE_TIMEOUT]
        r3 = v_gps2air - v_thrust  # (38) R3
        if not gps_valid:  # R1 and R3 need GPS
            r1 = 0.0
            r3 = 0.0

        if L[L_V2] != 0:
            return _step_v2(P, L, F, S, v_pitot, v_gps, psi_gps, gps_valid, r1, r2, r3, v_gps2air,
                            v_thrust, dt, ef, of, ds)
        fw, sw, pw = L[L_FW], L[L_SW], L[L_PW]
        fg, sg = L[L_FG], L[L_SG]
        gsize = G_BUF + 2 * window  # _diagnoser_state.glrt_f_size
        g0f, g0s = F[fg:fg + gsize], S[sg:sg + GLRT_S]
        g1f, g1s = F[fg + gsize:fg + 2 * gsize], S[sg + GLRT_S:sg + 2 * GLRT_S]
        g2f, g2s = F[fg + 2 * gsize:fg + 3 * gsize], S[sg + 2 * GLRT_S:sg + 3 * GLRT_S]
        z, a = W[:window], W[window:2 * window]
        if F[T_TIME] <= P[PT_SETTLE]:
            # Estimators settle (Section VIII-E); detectors are not fed their transients.
            g1, g2, g3 = g0f[G_STAT], g1f[G_STAT], g2f[G_STAT]
        else:  # GLRT (42) on the prewhitened residuals (Fig. 8)
            if gps_valid:
                e = whiten_at(F, S, P, fw, sw, pw, order, r1)
                g1, ok = glrt_update(g0f, g0s, window, L[L_REFIT0] != 0, e, z, a)
                if not ok:
                    return BAIL
                e = whiten_at(F, S, P, fw + 2 * order, sw + 2 * WH_S, pw + 2 * order, order, r3)
                g3, ok = glrt_update(g2f, g2s, window, L[L_REFIT0 + 2] != 0, e, z, a)
                if not ok:
                    return BAIL
            else:  # the GPS detectors keep their last statistic
                g1, g3 = g0f[G_STAT], g2f[G_STAT]
            e = whiten_at(F, S, P, fw + order, sw + WH_S, pw + order, order, r2)
            g2, ok = glrt_update(g1f, g1s, window, L[L_REFIT0 + 1] != 0, e, z, a)
            if not ok:
                return BAIL
        ok, r1_dot, r2_dot, l1, l2, l3 = slopes_update(F, S, L, r1, r2, r3, gps_valid)
        if not ok:
            return BAIL
        # R4 (48) on the least-squares level and slope of R1, R2; isolation by the signed
        # levels of the raw residuals.
        r4 = decide(df, ds, dp, g1, g2, g3, l1, r1_dot, l2, r2_dot, dt, l1, l2, l3)

        out = F[T_LAST:T_LAST + N_OUT]
        out[0], out[1], out[2] = r1, r2, r3
        out[3], out[4], out[5] = g1, g2, g3
        out[6] = r4
        out[7] = ds[DS_ALARM]
        out[8] = ds[DS_FAULT]
        out[9] = ds[DS_HOLD_EKF] != 0 or ds[DS_HOLD_OBS] != 0
        out[10] = ds[DS_RESTORED]
        out[11], out[12], out[13] = ef[E_VW], ef[E_PSIW], ef[E_A]
        out[14], out[15] = of[O_U_HAT], of[O_THETA_UU]
        out[16], out[17] = v_gps2air, v_thrust
        out[18] = g1 >= P[PT_GAMMA1]
        out[19] = g2 >= P[PT_GAMMA2]
        out[20] = g3 >= P[PT_GAMMA3]
        out[21] = 1.0
        # the v2 outputs of a "paper" configuration: factor 1, no clog channel, no sizes
        out[22] = 1.0
        for k in range(23, N_OUT):
            out[k] = 0.0
        return OK

    @njit
    def step_record(P, L, F, S, v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p,  # noqa: ANN001, ANN202
                    gps_valid, dt):
        """One sample, all or nothing -> (status, record as the streaming tuple).

        On BAIL the arrays are as before the call and the record is meaningless."""
        F0 = np.empty_like(F)
        S0 = np.empty_like(S)
        _copy(F, F0)
        _copy(S, S0)
        W = np.empty(2 * L[L_N])
        status = diagnoser_step(P, L, F, S, W, v_pitot, v_gps, psi_gps, theta, n_prop, alpha,
                                h_p, gps_valid, dt)
        if status != OK:
            _copy(F0, F)
            _copy(S0, S)
        o = F[T_LAST:T_LAST + N_OUT]
        # kinds as airspeed_fdi.signals.OUTPUT_NAMES (asserted in the tests)
        return status, (o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7] != 0.0, int(o[8]),
                        o[9] != 0.0, o[10] != 0.0, o[11], o[12], o[13], o[14], o[15], o[16],
                        o[17], o[18] != 0.0, o[19] != 0.0, o[20] != 0.0, o[21] != 0.0,
                        o[22], o[23], o[24], o[25] != 0.0, o[26], o[27], o[28])

    @njit
    def _run_samples(P, L, F, S, X, gps, dt, start, out, stats, with_stats):  # noqa: ANN001, ANN202
        """Samples ``start..`` through :func:`diagnoser_step` -> the index of the first sample
        handed back (the state as before it), or n.

        The state is saved every SNAPSHOT_EVERY samples, not before each (a copy of the whole
        state per sample was ~10 % of a paper-scheme sample; v2's 7,500 floats every 64
        samples still 0.02 us a sample): when a sample bails, the last
        snapshot is restored and the samples since it are run again (the step is
        deterministic: the same state and outputs), then the bailing sample is handed back."""
        n = X.shape[1]
        F0 = np.empty_like(F)
        S0 = np.empty_like(S)
        W = np.empty(2 * L[L_N])
        nd = stats.shape[1]
        fl = L[L_V2F] + _v2_kernel.VF_FLOATED
        saved = -1
        for k in range(start, n):
            if k - saved >= SNAPSHOT_EVERY or saved < 0:
                _copy(F, F0)
                _copy(S, S0)
                saved = k
            status = diagnoser_step(P, L, F, S, W, X[0, k], X[1, k], X[2, k], X[3, k], X[4, k],
                                    X[5, k], X[6, k], gps[k], dt)
            if status != OK:
                _copy(F0, F)
                _copy(S0, S)
                for j in range(saved, k):  # the samples since the snapshot, again
                    diagnoser_step(P, L, F, S, W, X[0, j], X[1, j], X[2, j], X[3, j],
                                   X[4, j], X[5, j], X[6, j], gps[j], dt)
                return k
            for j in range(N_OUT):
                out[j, k] = F[T_LAST + j]
            if with_stats:
                if F[T_TIME] > P[PT_SETTLE]:
                    for j in range(nd):
                        stats[k, j] = F[fl + j]
                else:
                    for j in range(nd):
                        stats[k, j] = np.nan
        return n

    @njit
    def run_trace_stats(P, L, F, S, X, gps, dt, start, out, stats):  # noqa: ANN001, ANN202
        """:func:`run_trace` of a v2 configuration, also writing each sample's floated
        detector statistics to ``stats`` (n, N_V2_DETECTORS) (NaN while the detectors are
        not fed)."""
        return _run_samples(P, L, F, S, X, gps, dt, start, out, stats, True)

    @njit
    def run_trace(P, L, F, S, X, gps, dt, start, out):  # noqa: ANN001, ANN202
        """Samples ``start..`` of a trace: ``X`` (7, n) inputs in INPUT_NAMES order without
        gps_valid, ``gps`` (n,) bool, records into ``out`` (N_OUT, n).  Returns the index of
        the first sample handed back (state as before it), or n when all are done."""
        return _run_samples(P, L, F, S, X, gps, dt, start, out, np.empty((0, 0)), False)
