"""numba kernel of the v2 channels and decision (``detection = "v2"``), called by
:mod:`airspeed_fdi._diagnoser_kernel` for each sample.

The same mathematics, in the same floating-point order, as the reference objects:
:class:`~airspeed_fdi.detectors.GustIntensity` (the floating-threshold factor),
:class:`~airspeed_fdi.detectors.MatchedGLR` (Huber score, the step, ramp and innovation
signatures), :class:`~airspeed_fdi.detectors.PersistentJump` (R2's raw residual, the GPS ground
speed),
:class:`~airspeed_fdi.detectors.VarianceDrop` (external reference, blocks,
differences, reference clip), the optional :class:`~airspeed_fdi.detectors.AdaptationDrift` of
Theta_uu (its window means as numpy's pairwise sums, bit for bit; at an alarm it fired, the
observer's Theta_uu and u_hat reset as :meth:`Diagnoser._step_v2` does),
:meth:`~airspeed_fdi.v2_channels.V2Channels.channel` and
:class:`~airspeed_fdi.decision.RayDecisionLogic`, composed as in
:meth:`airspeed_fdi.diagnoser.Diagnoser._step_v2`.  The state is the v2 segments of
:mod:`airspeed_fdi._diagnoser_state`.  Elementwise numpy operations of the reference are
loops here (the same operations per element, in order); ``np.cumsum`` is a sequential sum
as the loops; ``np.log``/``np.sqrt`` of the clog detector may differ from libm in the last
bit (the results agree to about 1e-15 relative, the tested bound is 1e-9).

``AVAILABLE`` is False without numba; the functions are then undefined.
"""

from __future__ import annotations

import math

from airspeed_fdi._diagnoser_state import (
    DRIFT_NAME,
    JF_EST,
    JF_STAT,
    JF_WIN,
    JP_PERSIST,
    JP_REFERENCE,
    JP_SIGMA,
    JS_COUNT,
    JS_ONSET,
    JUMP_CHANNELS,
    JUMP_NAMES,
    L_V2C,
    L_V2D,
    L_V2J,
    L_V2M,
    MATCHED_NAMES,
    MATCHED_S,
    MF_EST,
    MF_NUM,
    MF_STAT,
    MP_C,
    MP_KIND,
    MP_SIG,
    MP_SIGMA,
    MS_BASE,
    MS_COUNT,
    MS_ONSET,
    N_JUMPS,
    N_MATCHED,
    N_RAYS,
    N_V2_DETECTORS,
    PAIRWISE_BLOCK,
    RAY_P,
    VC_ACC,
    VC_EST,
    VC_LAST,
    VC_REF_ACC,
    VC_REF_LAST,
    VC_SQ,
    VC_STAT,
    VCP_BLOCK,
    VCP_CLIP,
    VCP_GAIN2,
    VCP_MIN,
    VF_ALARM_TIME,
    VF_CLOG,
    VF_CONF,
    VF_COURSE_LAST,
    VF_COURSE_U,
    VF_FAULT_COUNT,
    VF_FAULT_SUM,
    VF_FLOATED,
    VF_G_EST,
    VF_G_LAST,
    VF_G_POWER,
    VF_G_STAT,
    VF_NORMAL_HI,
    VF_NORMAL_LO,
    VF_NORMAL_TIME,
    VP_CLOG,
    VP_CONFIRM,
    VP_G_CLIP,
    VP_G_SIGMA,
    VP_G_TAU,
    VP_GAMMA,
    VP_GPS_TURN,
    VP_HOLD,
    VP_ISO_TIME,
    VP_MIN_COS,
    VP_R_AXIS,
    VP_RAYS,
    VP_RDOT_AXIS,
    VP_RULE,
    VP_THRESHOLDS,
    VP_TURN_GATE,
    VS_ALARM,
    VS_ALARM_COUNT,
    VS_C_COUNT,
    VS_C_HAS_LAST,
    VS_C_N_ACC,
    VS_C_ONSET,
    VS_COURSE_COUNT,
    VS_COURSE_HAS,
    VS_COURSE_HEAD,
    VS_FAULT,
    VS_FIRED,
    VS_G_HAS_LAST,
    VS_H_COUNT,
    VS_H_HEAD,
    VS_HOLD_EKF,
    VS_HOLD_OBS,
    VS_RESTORED,
    XF_EST,
    XF_RING,
    XF_STAT,
    XP_AVERAGE,
    XP_AVERAGE_DEPTH,
    XP_HORIZON,
    XP_REFERENCE,
    XP_REFERENCE_DEPTH,
    XP_SIGMA,
    XS_COUNT,
    XS_HEAD,
    XS_ONSET,
)
from airspeed_fdi.decision import CLOG
from airspeed_fdi.faults import FAULT_GPS_WIND, FAULT_PITOT, FAULT_PROPULSION, FAULT_UNDETERMINED
from airspeed_fdi.wind_ekf import _V_REL_FLOOR2, V_REL_FLOOR_M_S

try:
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

AVAILABLE = numba is not None
#: first matched GLR of each residual channel and their counts (v2_detector_names order)
CHANNEL_FIRST = (0, 3, 6)
CHANNEL_COUNT = (3, 3, 2)
CLOG_BIT = 1 << CLOG
#: the matched GLRs under the turn gate (v2_channels.TURN_GATED), v2_detector_names order
GATED = (True, True, False, False, False, False, True, True)

if AVAILABLE:
    from airspeed_fdi import _numba_cache

    _numba_cache.install()
    njit = numba.njit(cache=True, nogil=True)
    #: inlined into the caller at numba's IR level (the per-sample hot path): no call and no
    #: reference counting of the array views handed over
    njit_inline = numba.njit(cache=True, nogil=True, inline="always")

    # -------------------------------------------------------------- detectors
    @njit_inline
    def gust_update(f, s, p, x):  # noqa: ANN001, ANN202
        """:meth:`GustIntensity.update` on first differences (v2 F/S/P segments)."""
        if s[VS_G_HAS_LAST] == 0:
            f[VF_G_LAST] = x
            s[VS_G_HAS_LAST] = 1
            return
        d = x - f[VF_G_LAST]
        f[VF_G_LAST] = x
        clip = p[VP_G_CLIP]
        power = f[VF_G_POWER]
        sq = d * d
        cap = clip * clip * power
        if cap < sq:
            sq = cap
        power += (sq - power) / p[VP_G_TAU]
        if power < 1e-300:
            power = 1e-300
        f[VF_G_POWER] = power
        sigma = p[VP_G_SIGMA]
        rho = power / (sigma * sigma)
        n_eff = 2.0 * p[VP_G_TAU] - 1.0
        f[VF_G_STAT] = 0.5 * n_eff * (rho - 1.0 - math.log(rho)) if rho > 1.0 else 0.0
        f[VF_G_EST] = math.sqrt(power)

    @njit_inline
    def gust_factor(f, p):  # noqa: ANN001, ANN202
        """:attr:`GustIntensity.factor` = max(1, P / sigma_ref^2)."""
        sigma = p[VP_G_SIGMA]
        rho = f[VF_G_POWER] / (sigma * sigma)
        return rho if rho > 1.0 else 1.0

    @njit_inline
    def matched_update(f, s, p, m, x):  # noqa: ANN001, ANN202
        """:meth:`MatchedGLR.update` (Huber score) on one detector's segments.

        The sums of onset age a are at ``num[base + a]``, ``ls[base + a]`` (buffers of 2 M):
        the new sample steps the base down, so that ``num[base + a] += psi sig[a]`` ages
        every onset in place with the reference's addition ``num[a] = num[a - 1] +
        psi sig[a]`` (same operands: the same bits) and age 0 takes the freed slot; the live
        sums move to the top once every M + 1 samples.  All M ages are updated, as the
        reference does (its state holds them; only the first ``count`` are read)."""
        sigma = p[MP_SIGMA]
        c = p[MP_C]
        z = x / sigma
        psi = z
        if psi < -c:
            psi = -c
        if psi > c:
            psi = c
        num = f[MF_NUM:MF_NUM + 2 * m]
        ls = f[MF_NUM + 2 * m:MF_NUM + 4 * m]
        sig = p[MP_SIG:MP_SIG + m]
        den = p[MP_SIG + m:MP_SIG + 2 * m]
        scale = p[MP_SIG + 2 * m:MP_SIG + 3 * m]
        b = s[MS_BASE]
        if b == 0:  # ages 0..M-2 (1..M-1 after this sample) to the top
            for k in range(m - 1):
                num[m + 1 + k] = num[k]
                ls[m + 1 + k] = ls[k]
            b = m + 1
        b -= 1
        s[MS_BASE] = b
        nb = num[b:b + m]
        lb = ls[b:b + m]
        for k in range(1, m):  # no dependence between ages: a SIMD loop
            nb[k] += psi * sig[k]
            lb[k] += x * sig[k]
        nb[0] = psi * sig[0]
        lb[0] = x * sig[0]
        n = s[MS_COUNT] + 1
        if n > m:
            n = m
        s[MS_COUNT] = n
        best_llr = nb[0] * nb[0] * scale[0]
        # the largest l = num^2 scale over ages 1..n-1 in four running maxima (independent
        # chains instead of one): each is an exact value, so their maximum is the sequential
        # scan's whatever the order; NaN never wins a comparison in either
        m0 = m1 = m2 = m3 = -math.inf
        k = 1
        while k + 4 <= n:
            v0 = nb[k] * nb[k] * scale[k]
            v1 = nb[k + 1] * nb[k + 1] * scale[k + 1]
            v2 = nb[k + 2] * nb[k + 2] * scale[k + 2]
            v3 = nb[k + 3] * nb[k + 3] * scale[k + 3]
            m0 = v0 if v0 > m0 else m0
            m1 = v1 if v1 > m1 else m1
            m2 = v2 if v2 > m2 else m2
            m3 = v3 if v3 > m3 else m3
            k += 4
        while k < n:
            v0 = nb[k] * nb[k] * scale[k]
            m0 = v0 if v0 > m0 else m0
            k += 1
        m0 = m0 if m0 > m1 else m1
        m2 = m2 if m2 > m3 else m3
        top = m0 if m0 > m2 else m2
        best = 0
        if top > best_llr:  # the first (youngest) age holding it, as the scan's strict ">"
            best_llr = top
            best = 1
            while nb[best] * nb[best] * scale[best] != top:
                best += 1
        f[MF_STAT] = best_llr
        s[MS_ONSET] = best
        f[MF_EST] = lb[best] / den[best]

    @njit_inline
    def clog_update(f, s, p, w, x, y):  # noqa: ANN001, ANN202
        """:meth:`VarianceDrop.update` with ``reference = "external"`` (set_reference(y)),
        blocks, first differences and the reference clip; ``f``/``s``/``p`` the v2
        segments, ``w`` the window."""
        c = VF_CLOG
        cp = VP_CLOG
        block = int(p[cp + VCP_BLOCK])
        if block > 1:
            f[c + VC_ACC] += x
            f[c + VC_REF_ACC] += y
            s[VS_C_N_ACC] += 1
            if s[VS_C_N_ACC] < block:
                return
            x = f[c + VC_ACC] / block
            f[c + VC_ACC] = 0.0
            s[VS_C_N_ACC] = 0
            y = f[c + VC_REF_ACC] / block
            f[c + VC_REF_ACC] = 0.0
        if s[VS_C_HAS_LAST] == 0:
            f[c + VC_LAST] = x
            f[c + VC_REF_LAST] = y
            s[VS_C_HAS_LAST] = 1
            return
        d = x - f[c + VC_LAST]
        dy = y - f[c + VC_REF_LAST]
        f[c + VC_LAST] = x
        f[c + VC_REF_LAST] = y
        sq = f[c + VC_SQ:c + VC_SQ + w]
        ref_sq = f[c + VC_SQ + w:c + VC_SQ + 2 * w]
        min_samples = int(p[cp + VCP_MIN])
        clip = p[cp + VCP_CLIP]
        dy2 = dy * dy
        n = s[VS_C_COUNT]
        if clip > 0.0 and n >= min_samples:
            total = 0.0
            for k in range(n):
                total += ref_sq[k]
            cap = clip * clip * (total / n)
            if cap < dy2:
                dy2 = cap
        for k in range(w - 1, 0, -1):
            sq[k] = sq[k - 1]
            ref_sq[k] = ref_sq[k - 1]
        sq[0] = d * d
        ref_sq[0] = dy2
        n = n + 1 if n + 1 < w else w
        s[VS_C_COUNT] = n
        if n < min_samples:
            return
        gain2 = p[cp + VCP_GAIN2]
        sx = 0.0
        sy_sum = 0.0
        best = 0
        best_llr = 0.0
        best_rho = 1.0
        for k in range(n):
            sx += sq[k]
            sy_sum += ref_sq[k]
            sy = sy_sum * gain2
            if sy < 1e-300:
                sy = 1e-300
            rho = sx / sy
            if rho < 1e-300:
                rho = 1e-300
            llr = (k + 1.0) * math.log((1.0 + rho) / (2.0 * math.sqrt(rho))) \
                if rho < 1.0 else 0.0
            if k < min_samples - 1:
                llr = 0.0
            if k == 0:
                best_llr = llr
                best_rho = rho
            elif llr > best_llr:
                best_llr = llr
                best = k
                best_rho = rho
        f[c + VC_STAT] = best_llr
        s[VS_C_ONSET] = best
        f[c + VC_EST] = best_rho if best_llr > 0.0 else 1.0

    # -------------------------------------------------------------- decision
    @njit
    def isolate_rays(p, s0, s1, s2, onset):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.decision.isolate_rays` -> (code, confidence) over the rays
        (those marked onset-only only when ``onset``)."""
        norm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if not norm > 0.0:
            return FAULT_UNDETERMINED, 0.0
        excluded = abs(s0) > p[VP_R_AXIS]  # R1 off its normal region: no propulsion ray
        min_cos = 0.0 if excluded else p[VP_MIN_COS]
        best = -1
        best_cos = -1.0
        for k in range(N_RAYS):
            r = VP_RAYS + RAY_P * k
            if p[r + 4] != 0.0 and not onset:
                continue
            if excluded and int(p[r]) == FAULT_PROPULSION:
                continue
            cos = abs(s0 * p[r + 1] + s1 * p[r + 2] + s2 * p[r + 3]) / norm
            if best < 0 or cos > best_cos:
                best_cos = cos
                best = k
        code = int(p[VP_RAYS + RAY_P * best])
        rival = 0.0
        for k in range(N_RAYS):
            r = VP_RAYS + RAY_P * k
            if p[r + 4] != 0.0 and not onset:
                continue
            if excluded and int(p[r]) == FAULT_PROPULSION:
                continue
            if int(p[r]) != code:
                cos = abs(s0 * p[r + 1] + s1 * p[r + 2] + s2 * p[r + 3]) / norm
                if cos > rival:
                    rival = cos
        if best_cos < min_cos:
            return FAULT_UNDETERMINED, best_cos - rival
        return code, best_cos - rival

    @njit
    def _fire(p, g1, g2, g3, gc):  # noqa: ANN001, ANN202
        bits = 0
        if g1 >= p[VP_GAMMA]:
            bits |= 2
        if g2 >= p[VP_GAMMA + 1]:
            bits |= 4
        if g3 >= p[VP_GAMMA + 2]:
            bits |= 8
        if gc >= p[VP_GAMMA + 3]:
            bits |= CLOG_BIT
        return bits

    @njit
    def _isolate(f, s, p, e0, e1, e2, onset):  # noqa: ANN001, ANN202
        """:meth:`RayDecisionLogic._isolate_vector`: the rays on the mean of the residuals
        ``e0..e2`` since the alarm onset."""
        if onset:
            f[VF_FAULT_SUM] = 0.0
            f[VF_FAULT_SUM + 1] = 0.0
            f[VF_FAULT_SUM + 2] = 0.0
            f[VF_FAULT_COUNT] = 0.0
        f[VF_FAULT_SUM] += e0
        f[VF_FAULT_SUM + 1] += e1
        f[VF_FAULT_SUM + 2] += e2
        f[VF_FAULT_COUNT] += 1.0
        if s[VS_FIRED] == CLOG_BIT:
            s[VS_FAULT] = FAULT_PITOT
            f[VF_CONF] = 1.0
        else:
            n = f[VF_FAULT_COUNT]
            code, conf = isolate_rays(p, f[VF_FAULT_SUM] / n, f[VF_FAULT_SUM + 1] / n,
                                      f[VF_FAULT_SUM + 2] / n, onset)
            s[VS_FAULT] = code
            f[VF_CONF] = conf

    @njit
    def r4_ellipse(q1, q1_dot, q2, q2_dot):  # noqa: ANN001, ANN202
        """(48) on the residuals and slopes over their axes: the larger of q^2 + q_dot^2 on
        R1 and R2, squares as products (as :meth:`DecisionLogic.r4`; the paper scheme's
        kernel uses it too)."""
        a = q1 * q1 + q1_dot * q1_dot
        b = q2 * q2 + q2_dot * q2_dot
        return a if a > b else b

    @njit_inline
    def decide_v2(f, s, p, g1, g2, g3, gc, r1, r1_dot, r2, r2_dot, dt, s0, s1, s2, a1, a2,  # noqa: ANN001, ANN202
                  a3):
        """:meth:`RayDecisionLogic.update` on the v2 segments (``s0..s2``: this sample's
        residuals R1..R3, ``a1..a3``: the channels' onsets) -> (R4 (48), roll-back
        samples)."""
        rollback = 0
        r4 = r4_ellipse(r1 / p[VP_R_AXIS], r1_dot / p[VP_RDOT_AXIS], r2 / p[VP_R_AXIS],
                        r2_dot / p[VP_RDOT_AXIS])
        if s[VS_ALARM] == 0:
            hold_ekf = g1 >= p[VP_HOLD]
            hold_obs = g2 >= p[VP_HOLD + 1]
            s[VS_HOLD_EKF] = hold_ekf
            s[VS_HOLD_OBS] = hold_obs
            if hold_ekf or hold_obs or g3 >= p[VP_HOLD + 2] or gc >= p[VP_HOLD + 3]:
                s[VS_FIRED] |= _fire(p, g1, g2, g3, gc)
            else:
                s[VS_FIRED] = 0
            fired = s[VS_FIRED]
            rule = p[VP_RULE]
            if fired & CLOG_BIT:
                due = True
            elif rule == 2.0:
                due = fired != 0
            elif rule == 1.0:
                due = ((fired >> 1) & 1) + ((fired >> 2) & 1) + ((fired >> 3) & 1) >= 2
            else:
                due = (fired & 6) == 6
            if due:
                s[VS_ALARM] = 1
                s[VS_ALARM_COUNT] += 1
                s[VS_RESTORED] = 0
                _isolate(f, s, p, s0, s1, s2, True)
                s[VS_HOLD_EKF] = 1
                s[VS_HOLD_OBS] = 1
                f[VF_NORMAL_TIME] = 0.0
                f[VF_NORMAL_LO] = math.nan
                f[VF_NORMAL_HI] = math.nan
                f[VF_ALARM_TIME] = 0.0
                fired = s[VS_FIRED]
                if fired & 2 and a1 + 1 > rollback:
                    rollback = a1 + 1
                if fired & 4 and a2 + 1 > rollback:
                    rollback = a2 + 1
                if fired & 8 and a3 + 1 > rollback:
                    rollback = a3 + 1
        else:
            f[VF_ALARM_TIME] += dt
            if f[VF_ALARM_TIME] <= p[VP_ISO_TIME]:
                s[VS_FIRED] |= _fire(p, g1, g2, g3, gc)
                _isolate(f, s, p, s0, s1, s2, False)
            h0 = g1 < p[VP_GAMMA] and g2 < p[VP_GAMMA + 1] and g3 < p[VP_GAMMA + 2] \
                and gc < p[VP_GAMMA + 3]
            turned = False
            if r4 <= 1.0 and h0:
                f[VF_NORMAL_TIME] += dt
                # RayDecisionLogic._turned: the course's extremes over the normal period
                course = f[VF_COURSE_U] if s[VS_COURSE_HAS] else math.nan
                if math.isnan(f[VF_NORMAL_LO]):
                    f[VF_NORMAL_LO] = course
                    f[VF_NORMAL_HI] = course
                elif not math.isnan(course):
                    f[VF_NORMAL_LO] = min(f[VF_NORMAL_LO], course)
                    f[VF_NORMAL_HI] = max(f[VF_NORMAL_HI], course)
                turned = s[VS_FAULT] != FAULT_GPS_WIND or \
                    f[VF_NORMAL_HI] - f[VF_NORMAL_LO] >= p[VP_GPS_TURN]
            else:
                f[VF_NORMAL_TIME] = 0.0
                f[VF_NORMAL_LO] = math.nan
                f[VF_NORMAL_HI] = math.nan
            if f[VF_NORMAL_TIME] >= p[VP_CONFIRM] and turned:
                s[VS_ALARM] = 0
                s[VS_FAULT] = 0
                f[VF_CONF] = 0.0
                s[VS_HOLD_EKF] = 0
                s[VS_HOLD_OBS] = 0
                s[VS_RESTORED] = 1
                s[VS_FIRED] = 0
                f[VF_NORMAL_TIME] = 0.0
                f[VF_NORMAL_LO] = math.nan
                f[VF_NORMAL_HI] = math.nan
        return r4, rollback

    @njit_inline
    def jump_update(f, s, p, q, x):  # noqa: ANN001, ANN202
        """:meth:`PersistentJump.update`: ``x`` into the window ``f[JF_WIN:JF_WIN + q]``
        (oldest first); once full, the statistic, size and onset (same operations, in the
        same order, as the reference)."""
        w0 = JF_WIN
        for i in range(q - 1):
            f[w0 + i] = f[w0 + i + 1]
        f[w0 + q - 1] = x
        count = s[JS_COUNT] + 1
        s[JS_COUNT] = count if count < q else q
        if s[JS_COUNT] < q:
            return
        persist = int(p[JP_PERSIST])
        reference = int(p[JP_REFERENCE])
        b_lo = f[w0]
        b_hi = f[w0]
        for i in range(1, reference):
            b_lo = min(b_lo, f[w0 + i])
            b_hi = max(b_hi, f[w0 + i])
        a_lo = f[w0 + reference]
        a_hi = f[w0 + reference]
        for i in range(reference + 1, q):
            a_lo = min(a_lo, f[w0 + i])
            a_hi = max(a_hi, f[w0 + i])
        up = a_lo - b_hi
        down = b_lo - a_hi
        size = up if up >= down else -down
        jump = max(up, down) / p[JP_SIGMA]
        f[JF_STAT] = 0.5 * jump * jump if jump > 0.0 else 0.0
        f[JF_EST] = size if jump > 0.0 else 0.0
        s[JS_ONSET] = persist - 1

    @njit
    def jump_reset(f, s, q):  # noqa: ANN001, ANN202
        """:meth:`PersistentJump.reset`: the window and every output to 0."""
        for i in range(JF_WIN + q):
            f[i] = 0.0
        s[JS_COUNT] = 0
        s[JS_ONSET] = 0

    # -------------------------------------------------------------- adaptation drift
    @njit_inline
    def _pairwise_block(a, i0, n):  # noqa: ANN001, ANN202
        """numpy's pairwise_sum of ``a[i0:i0 + n]`` for n <= PAIRWISE_BLOCK: below 8 a
        sequential sum from 0, else 8 partial sums over the multiple of 8, combined as
        ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the rest in order."""
        b = a[i0:i0 + n]
        if n < 8:
            res = 0.0
            for i in range(n):
                res += b[i]
            return res
        r0, r1, r2, r3 = b[0], b[1], b[2], b[3]
        r4, r5, r6, r7 = b[4], b[5], b[6], b[7]
        m = n // 8
        for q in range(1, m):  # eight independent chains (two SIMD lanes of four)
            j = 8 * q
            r0 += b[j]
            r1 += b[j + 1]
            r2 += b[j + 2]
            r3 += b[j + 3]
            r4 += b[j + 4]
            r5 += b[j + 5]
            r6 += b[j + 6]
            r7 += b[j + 7]
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for i in range(8 * m, n):
            res += b[i]
        return res

    # the halving levels of numpy's recursion: level k sums a span of at most k halvings
    # (its halves have at most k - 1) by calling the level below; no recursion (numba's
    # cache does not link a recursive function into another module's caller).  Levels 1-3
    # are inlined (spans up to 912 samples, the 60-s spans at 10 Hz: no call at all).
    @njit_inline
    def _pairwise1(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise_block(a, i0, h) + _pairwise_block(a, i0 + h, n - h)

    @njit_inline
    def _pairwise2(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise1(a, i0, h) + _pairwise1(a, i0 + h, n - h)

    @njit_inline
    def _pairwise3(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise2(a, i0, h) + _pairwise2(a, i0 + h, n - h)

    @njit
    def _pairwise4(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise3(a, i0, h) + _pairwise3(a, i0 + h, n - h)

    @njit
    def _pairwise5(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise4(a, i0, h) + _pairwise4(a, i0 + h, n - h)

    @njit
    def _pairwise6(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise5(a, i0, h) + _pairwise5(a, i0 + h, n - h)

    @njit
    def _pairwise7(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise6(a, i0, h) + _pairwise6(a, i0 + h, n - h)

    @njit
    def _pairwise8(a, i0, n):  # noqa: ANN001, ANN202
        if n <= PAIRWISE_BLOCK:
            return _pairwise_block(a, i0, n)
        h = n // 2 - (n // 2) % 8
        return _pairwise7(a, i0, h) + _pairwise7(a, i0 + h, n - h)

    @njit
    def pairwise_sum(a, i0, n, depth):  # noqa: ANN001, ANN202
        """``np.add.reduce(a[i0:i0 + n])`` bit for bit: numpy's pairwise summation (halves
        at a multiple of 8 down to blocks of at most PAIRWISE_BLOCK; the same additions in
        the same tree; tested against numpy).  ``depth``: the span's halvings,
        :func:`airspeed_fdi._diagnoser_state.pairwise_depth` (at most PAIRWISE_LEVELS)."""
        if depth == 0:
            return _pairwise_block(a, i0, n)
        if depth == 1:
            return _pairwise1(a, i0, n)
        if depth == 2:
            return _pairwise2(a, i0, n)
        if depth == 3:
            return _pairwise3(a, i0, n)
        if depth == 4:
            return _pairwise4(a, i0, n)
        if depth == 5:
            return _pairwise5(a, i0, n)
        if depth == 6:
            return _pairwise6(a, i0, n)
        if depth == 7:
            return _pairwise7(a, i0, n)
        return _pairwise8(a, i0, n)

    @njit
    def drift_update(F, S, P, L, x):  # noqa: ANN001, ANN202
        """:meth:`AdaptationDrift.update` of Theta_uu ``x`` -> False where the reference
        raises (a non-finite sample; nothing written).  The window is the mirrored ring of
        the drift segment; its means are numpy's (pairwise sum over the count)."""
        if not math.isfinite(x):
            return False
        b = L_V2D
        fx, sx, px, r = L[b], L[b + 1], L[b + 2], L[b + 3]
        head = S[sx + XS_HEAD] - 1 if S[sx + XS_HEAD] > 0 else r - 1
        S[sx + XS_HEAD] = head
        ring = fx + XF_RING
        F[ring + head] = x
        F[ring + head + r] = x
        count = S[sx + XS_COUNT] + 1
        S[sx + XS_COUNT] = count if count < r else r
        if count < r:
            return True  # the reference span is not complete yet: the statistic stays 0
        average = int(P[px + XP_AVERAGE])
        horizon = int(P[px + XP_HORIZON])
        reference = int(P[px + XP_REFERENCE])
        d = pairwise_sum(F, ring + head, average, int(P[px + XP_AVERAGE_DEPTH])) / average \
            - pairwise_sum(F, ring + head + horizon, reference,
                           int(P[px + XP_REFERENCE_DEPTH])) / reference
        z = d / P[px + XP_SIGMA]
        F[fx + XF_STAT] = 0.5 * z * z
        F[fx + XF_EST] = d
        S[sx + XS_ONSET] = horizon
        return True

    @njit
    def drift_reference(F, S, P, L, f, p):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.drift_reference` -> (fired, reference mean of Theta_uu): fired
        when the drift's window is full and its statistic over the factor is not below its
        threshold."""
        b = L_V2D
        fx, sx, px, r = L[b], L[b + 1], L[b + 2], L[b + 3]
        if r == 0 or S[sx + XS_COUNT] < r \
                or F[fx + XF_STAT] / gust_factor(f, p) < p[VP_THRESHOLDS + DRIFT_NAME]:
            return False, 0.0
        horizon = int(P[px + XP_HORIZON])
        reference = int(P[px + XP_REFERENCE])
        ring = fx + XF_RING + S[sx + XS_HEAD]
        return True, pairwise_sum(F, ring + horizon, reference,
                                  int(P[px + XP_REFERENCE_DEPTH])) / reference

    @njit
    def wind_airspeed(v_w, psi_w, a, v_gps, psi_gps):  # noqa: ANN001, ANN202
        """:func:`airspeed_fdi.wind_ekf.measurement` (9): the pitot airspeed the EKF state
        predicts [m/s] (the same operations as :func:`ekf_update`'s h)."""
        c = math.cos(psi_w - psi_gps)
        r2 = v_w * v_w + v_gps * v_gps - 2.0 * v_gps * v_w * c  # (5)
        root = math.sqrt(r2) if r2 > _V_REL_FLOOR2 else V_REL_FLOOR_M_S
        return a * root

    # -------------------------------------------------------------- the channels
    @njit
    def feed_residual(F, S, P, L, j, e, r, v_gps):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.feed_residual`: channel ``j``'s whitened sample ``e`` to its
        GLRs, its raw residual ``r`` to R2's persistent jump, the GPS ground speed ``v_gps``
        to R3's."""
        for k in range(CHANNEL_FIRST[j], CHANNEL_FIRST[j] + CHANNEL_COUNT[j]):
            b = L_V2M + 4 * k
            fm, sm, pm, m = L[b], L[b + 1], L[b + 2], L[b + 3]
            matched_update(F[fm:fm + MF_NUM + 4 * m], S[sm:sm + MATCHED_S],
                           P[pm:pm + MP_SIG + 3 * m], m, e)
        for i in range(N_JUMPS):
            if JUMP_CHANNELS[i] == j:
                b = L_V2J + 4 * i
                fj, sj, pj, q = L[b], L[b + 1], L[b + 2], L[b + 3]
                jump_update(F[fj:fj + JF_WIN + q], S[sj:sj + 2], P[pj:pj + 3], q,
                            r if i == 0 else v_gps)

    @njit
    def gps_lost(F, S, L):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.gps_lost`: the GPS-speed jump (the second) forgets its window."""
        b = L_V2J + 4
        fj, sj, q = L[b], L[b + 1], L[b + 3]
        jump_reset(F[fj:fj + JF_WIN + q], S[sj:sj + 2], q)

    @njit
    def feed_course(f, s, w, hn, cn, psi):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.feed_course`: the unwrapped course into the turn gate's
        history (a ring of ``cn`` after the EKF history of ``hn``, the newest at
        VS_COURSE_HEAD)."""
        if s[VS_COURSE_HAS] == 0:
            u = psi
        else:
            d = psi - f[VF_COURSE_LAST]
            while d > math.pi:
                d -= 2.0 * math.pi
            while d <= -math.pi:
                d += 2.0 * math.pi
            u = f[VF_COURSE_U] + d
        f[VF_COURSE_LAST] = psi
        f[VF_COURSE_U] = u
        s[VS_COURSE_HAS] = 1
        n = cn
        c0 = VF_CLOG + VC_SQ + 2 * w + 3 * hn
        head = s[VS_COURSE_HEAD] - 1 if s[VS_COURSE_HEAD] > 0 else n - 1
        s[VS_COURSE_HEAD] = head
        f[c0 + head] = u  # the oldest slot takes the newest course
        count = s[VS_COURSE_COUNT] + 1
        s[VS_COURSE_COUNT] = count if count < n else n

    @njit
    def _extremes(f, c0, ring, head, a0, a1, lo, hi):  # noqa: ANN001, ANN202
        """(min, max) of ``lo``, ``hi`` and the courses aged a0..a1-1 of the ring at ``c0``
        (the newest at slot ``head``): over its one or two runs of slots, two running
        minima and maxima each (exact values: the same extremes as one scan in age order;
        NaN never wins a comparison)."""
        lo1, hi1 = lo, hi
        for part in range(2):
            if part == 0:  # ages a0.. from slot head + a0 up to the ring's end
                i = head + a0
                end = head + a1 if head + a1 < ring else ring
                if i >= ring:
                    continue
            else:  # the ages beyond, from the ring's start
                i = head + a0 - ring if head + a0 > ring else 0
                end = head + a1 - ring
            while i + 2 <= end:
                x0 = f[c0 + i]
                x1 = f[c0 + i + 1]
                lo = x0 if x0 < lo else lo
                hi = x0 if x0 > hi else hi
                lo1 = x1 if x1 < lo1 else lo1
                hi1 = x1 if x1 > hi1 else hi1
                i += 2
            if i < end:
                x0 = f[c0 + i]
                lo = x0 if x0 < lo else lo
                hi = x0 if x0 > hi else hi
        return (lo if lo < lo1 else lo1), (hi if hi > hi1 else hi1)

    @njit_inline
    def closed_gates(f, s, p, L, w, hn):  # noqa: ANN001, ANN202
        """Bit k set: matched GLR k is under the turn gate and the course spans more than
        ``v2_turn_gate_rad`` over its window (:meth:`V2Channels._gated`).  The gated
        detectors have the step or the ramp window (GATED: r1 and r3 step, ramp), so one
        pass over the course history gives both spans (max - min of the same values as the
        reference)."""
        c0 = VF_CLOG + VC_SQ + 2 * w + 3 * hn
        count = s[VS_COURSE_COUNT]
        m_step, m_ramp = L[L_V2M + 3], L[L_V2M + 4 + 3]  # r1.step_huber, r1.ramp_huber
        n_step = m_step if m_step < count else count
        n_ramp = m_ramp if m_ramp < count else count
        n = n_step if n_step > n_ramp else n_ramp
        if n == 0:
            return 0
        ring = L[L_V2C]
        head = s[VS_COURSE_HEAD]
        first = n_step if n_step < n_ramp else n_ramp
        lo, hi = _extremes(f, c0, ring, head, 0, first, f[c0 + head], f[c0 + head])
        span_first = hi - lo
        lo, hi = _extremes(f, c0, ring, head, first, n, lo, hi)
        span_step = span_first if n_step == first else hi - lo
        span_ramp = span_first if n_ramp == first else hi - lo
        bits = 0
        for k in range(N_MATCHED):
            if GATED[k]:
                span = span_step if L[L_V2M + 4 * k + 3] == m_step else span_ramp
                if span > p[VP_TURN_GATE]:
                    bits |= 1 << k
        return bits

    @njit_inline
    def channel(F, S, P, L, f, p, j, closed):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.channel` -> (g, size [m/s]) of residual channel ``j``
        (``closed``: the bits of :func:`closed_gates`)."""
        factor = gust_factor(f, p)
        g = -1.0
        size = 0.0
        onset = 0
        for k in range(CHANNEL_FIRST[j], CHANNEL_FIRST[j] + CHANNEL_COUNT[j]):
            b = L_V2M + 4 * k
            fm, sm, pm = L[b], L[b + 1], L[b + 2]
            if (closed >> k) & 1:  # in a turn: 0, no size
                if 0.0 > g:
                    g = 0.0
                    size = 0.0
                    onset = 0
                continue
            v = F[fm + MF_STAT] / factor / p[VP_THRESHOLDS + MATCHED_NAMES[k]]
            if v > g:
                g = v
                onset = S[sm + MS_ONSET]
                if P[pm + MP_KIND] == 1.0:  # ramp: rate x age
                    size = F[fm + MF_EST] * (onset + 1)
                else:
                    size = F[fm + MF_EST]
        for i in range(N_JUMPS):  # the channel's jump, after its GLRs (names order)
            if JUMP_CHANNELS[i] == j:
                fj, sj = L[L_V2J + 4 * i], L[L_V2J + 4 * i + 1]
                v = F[fj + JF_STAT] / factor / p[VP_THRESHOLDS + JUMP_NAMES[i]]
                if v > g:
                    g = v
                    onset = S[sj + JS_ONSET]
                    size = F[fj + JF_EST]
        if j == 1 and L[L_V2D + 3] > 0:  # R2's channel: the adaptation drift, after its jump
            fx, sx = L[L_V2D], L[L_V2D + 1]
            v = F[fx + XF_STAT] / factor / p[VP_THRESHOLDS + DRIFT_NAME]
            if v > g:  # no size in m/s (its estimate is a change of Theta_uu)
                g = v
                size = 0.0
                onset = S[sx + XS_ONSET]
        return g, size, onset

    @njit_inline
    def remember(f, s, w, hn, v_w, psi_w, a):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.remember`: the EKF state into the history, a ring of H slots of
        3 floats (the newest at slot VS_H_HEAD: the head steps back over the oldest)."""
        h0 = VF_CLOG + VC_SQ + 2 * w
        head = s[VS_H_HEAD] - 1 if s[VS_H_HEAD] > 0 else hn - 1
        s[VS_H_HEAD] = head
        i = h0 + 3 * head
        f[i] = v_w
        f[i + 1] = psi_w
        f[i + 2] = a
        n = s[VS_H_COUNT] + 1
        s[VS_H_COUNT] = n if n < hn else hn

    @njit
    def recall(f, s, w, hn, back):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.recall` -> (v_w, psi_w, a) ``back`` samples ago (capped; the
        history a ring of ``hn``)."""
        k = back if back < s[VS_H_COUNT] - 1 else s[VS_H_COUNT] - 1
        h0 = VF_CLOG + VC_SQ + 2 * w
        slot = s[VS_H_HEAD] + k
        if slot >= hn:
            slot -= hn
        i = h0 + 3 * slot
        return f[i], f[i + 1], f[i + 2]

    @njit_inline
    def floated(F, L, f, p, closed):  # noqa: ANN001, ANN202
        """:meth:`V2Channels.statistics` into the floated slots of ``f``."""
        factor = gust_factor(f, p)
        for k in range(N_MATCHED):
            f[VF_FLOATED + MATCHED_NAMES[k]] = 0.0 if (closed >> k) & 1 else \
                F[L[L_V2M + 4 * k] + MF_STAT] / factor
        for i in range(N_JUMPS):
            f[VF_FLOATED + JUMP_NAMES[i]] = F[L[L_V2J + 4 * i] + JF_STAT] / factor
        f[VF_FLOATED + N_V2_DETECTORS - 1] = f[VF_CLOG + VC_STAT] / factor
        if L[L_V2D + 3] > 0:  # the adaptation drift's slot, after the clog's
            f[VF_FLOATED + DRIFT_NAME] = F[L[L_V2D] + XF_STAT] / factor
