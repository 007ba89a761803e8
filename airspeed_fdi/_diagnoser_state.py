"""The Diagnoser's full state as flat arrays, and the exact conversion to and from its objects.

The streaming objects (:class:`WindEKF`, :class:`ThrustObserver`, :class:`ARWhitener`,
:class:`CauchyGLRT`, :class:`SlopeEstimator`, :class:`DecisionLogic`) are the reference
implementation; the compiled kernel (:mod:`airspeed_fdi._diagnoser_kernel`) works on four
arrays instead:

* ``P`` float64 parameters and ``L`` int64 layout (segment offsets, window lengths, flags),
  fixed for a configuration;
* ``F`` float64 and ``S`` int64 state: every number the objects hold, in one segment per
  component (and per residual channel for whitener, GLRT and slope), plus the diagnoser's own
  clock, catch-up time, gate timer and the last output record.

:func:`pack` copies the objects into arrays and :func:`unpack` back; both copy float64 values
as they are (no arithmetic), so a round trip is exact and the objects pickle byte for byte as
before.  Each component's segment starts at an offset given in ``L`` and is addressed inside by
the small index constants below, so the kernel's per-component functions take a segment
(a view) and do not know where it sits: a later layout with a list of residual channels
re-uses them unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from airspeed_fdi.decision import DecisionLogic
from airspeed_fdi.glrt import CauchyGLRT
from airspeed_fdi.reset import SlopeEstimator
from airspeed_fdi.signals import BY_NAME, OUTPUT_NAMES
from airspeed_fdi.thrust_observer import ThrustObserver
from airspeed_fdi.whitening import ARWhitener
from airspeed_fdi.wind_ekf import WindEKF

N_CHANNELS = 3  #: residual channels R1, R2, R3 (whitener, GLRT, slope each)
N_OUT = len(OUTPUT_NAMES)
OUT_INPUT_OK = OUTPUT_NAMES.index("input_ok")  #: the record's input_ok slot
#: output kinds as codes for the kernel's record: 0 Real, 1 Boolean, 2 Integer
OUTPUT_KINDS = tuple({"Real": 0, "Boolean": 1, "Integer": 2}[BY_NAME[n].kind]
                     for n in OUTPUT_NAMES)

# ------------------------------------------------------------------ F (float state) segments
# diagnoser top level: clock [s], time of rejected samples [s], gate timer [s], last record
T_TIME, T_PENDING_DT, T_GATED_TIME, T_LAST = 0, 1, 2, 3
TOP_F = T_LAST + N_OUT
# wind EKF: x = [v_w, psi_w, a], P upper triangle, innovation R1, S, h(x)
E_VW, E_PSIW, E_A, E_P00, E_P01, E_P02, E_P11, E_P12, E_P22, E_INNOV, E_INNOV_VAR, \
    E_V_GPS2AIR = range(12)
EKF_F = 12
# thrust observer: u_hat, Theta_uu, Theta_uualpha, v_thrust (prior u_hat), innovation R2
O_U_HAT, O_THETA_UU, O_THETA_UUALPHA, O_V_THRUST, O_INNOV = range(5)
OBS_F = 5
# whitener: past residuals r_{k-1}, ..., r_{k-p} (p floats, no fixed index)
# GLRT: x0, beta, beta0, log L_G, L_G, then the ring buffer of N samples
G_X0, G_BETA, G_BETA0, G_LOGSTAT, G_STAT, G_BUF = range(6)
# slope: slope, level, t_ref, sums tau, tau^2, r, tau r, then t[W], r[W] ring buffers
SL_SLOPE, SL_LEVEL, SL_TREF, SL_ST, SL_STT, SL_SR, SL_STR, SL_BUF = range(8)
# decision logic: time R4 <= 1 and H0 have held [s], time since the alarm onset [s]
D_NORMAL_TIME, D_ALARM_TIME = range(2)
LOGIC_F = 2

# ------------------------------------------------------------------ S (int state) segments
TS_GATES_RELEASED = 0
TOP_S = 1
ES_SKIPPED, ES_GATED = range(2)
EKF_S = 2
OS_INITIALISED, OS_SUBSTEPS = range(2)
OBS_S = 2
WS_COUNT = 0
WH_S = 1
GS_HEAD, GS_N, GS_METHOD = range(3)
GLRT_S = 3
SS_HEAD, SS_N, SS_SINCE = range(3)
SLOPE_S = 3
DS_ALARM, DS_FAULT, DS_HOLD_EKF, DS_HOLD_OBS, DS_RESTORED, DS_FIRED, DS_ALARM_COUNT = range(7)
LOGIC_S = 7
#: GLRT method codes in S; -1 is "" (no estimate yet)
METHODS = ("newton", "robust", "degenerate", "bounded")

# ------------------------------------------------------------------ P (parameter) segments
PT_V_MAX, PT_N_MAX, PT_SETTLE, PT_GATE_TIMEOUT, PT_EKF_GATE, PT_OBS_GATE, PT_GAMMA1, \
    PT_GAMMA2, PT_GAMMA3 = range(9)
TOP_P = 9
PE_Q_VW, PE_Q_PSIW, PE_Q_A, PE_R = range(4)
EKF_P = 4
PO_MASS, PO_WING_AREA, PO_GAIN, PO_ADAPT, PO_SQRT_GA, PO_TNN, PO_TNU, PO_MODEL_TWO = range(8)
OBS_P = 8
# whitener: coefficients a_1..a_p
# decision logic; PD_R4_EXPONENT holds 2.0 so that the kernel's (48) calls libm's pow as the
# reference's float ** 2 does (a constant 2 would be compiled to x * x, which differs in the
# last bit for about 1 in 1000 values)
PD_GAMMA1, PD_GAMMA2, PD_GAMMA3, PD_HOLD1, PD_HOLD2, PD_HOLD3, PD_R_AXIS, PD_RDOT_AXIS, \
    PD_CONFIRM, PD_ISO_TIME, PD_RULE_TWO, PD_ISO_DIRECTION, PD_R4_EXPONENT = range(13)
LOGIC_P = 13

# ------------------------------------------------------------------ L (layout) entries
(L_N, L_W, L_ORDER, L_REFIT0, L_REFIT1, L_REFIT2,
 L_FE, L_FO, L_FW, L_FG, L_FS, L_FD,  # F offsets: EKF, observer, whiteners, GLRTs, slopes, logic
 L_SE, L_SO, L_SW, L_SG, L_SS, L_SD,  # S offsets
 L_PE, L_PO, L_PW, L_PD,  # P offsets: EKF, observer, whiteners, logic
 L_NF, L_NS, L_NP) = range(25)
N_LAYOUT = 25


class Incompatible(Exception):
    """The objects cannot be represented in the arrays (e.g. a GLRT on the numpy backend)."""


def layout(window: int, slope_window: int, order: int,
           refit: tuple[bool, bool, bool]) -> np.ndarray:
    """Offsets of every segment for a GLRT window N, slope window W and AR order p."""
    lay = np.zeros(N_LAYOUT, dtype=np.int64)
    lay[L_N], lay[L_W], lay[L_ORDER] = window, slope_window, order
    lay[L_REFIT0:L_REFIT2 + 1] = [int(r) for r in refit]
    f = TOP_F
    for key, size in ((L_FE, EKF_F), (L_FO, OBS_F), (L_FW, N_CHANNELS * order),
                      (L_FG, N_CHANNELS * (G_BUF + window)),
                      (L_FS, N_CHANNELS * (SL_BUF + 2 * slope_window)), (L_FD, LOGIC_F)):
        lay[key] = f
        f += size
    s = TOP_S
    for key, size in ((L_SE, EKF_S), (L_SO, OBS_S), (L_SW, N_CHANNELS * WH_S),
                      (L_SG, N_CHANNELS * GLRT_S), (L_SS, N_CHANNELS * SLOPE_S),
                      (L_SD, LOGIC_S)):
        lay[key] = s
        s += size
    p = TOP_P
    for key, size in ((L_PE, EKF_P), (L_PO, OBS_P), (L_PW, N_CHANNELS * order),
                      (L_PD, LOGIC_P)):
        lay[key] = p
        p += size
    lay[L_NF], lay[L_NS], lay[L_NP] = f, s, p
    return lay


# ------------------------------------------------------------------ objects -> arrays
def pack(d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(P, L, F, S)`` of a :class:`~airspeed_fdi.Diagnoser` (its components and clock).

    Raises :class:`Incompatible` when a component is not the kind the kernel implements.
    """
    c = d.config
    ekf, obs, whs, glrts, slopes, logic = (d._ekf, d._observer, d._whiteners, d._glrts,
                                           d._slopes, d._logic)
    if not (type(ekf) is WindEKF and type(obs) is ThrustObserver
            and type(logic) is DecisionLogic and len(whs) == len(glrts) == len(slopes) == 3
            and all(type(w) is ARWhitener for w in whs)
            and all(type(g) is CauchyGLRT and g._kernel_allowed for g in glrts)
            and all(type(s) is SlopeEstimator for s in slopes)):
        raise Incompatible("a component is not the kernel's kind (or a GLRT is on numpy)")
    order = len(whs[0].coeffs)
    if any(len(w.coeffs) != order for w in whs) or len({g.window for g in glrts}) != 1 \
            or len({s.window for s in slopes}) != 1:
        raise Incompatible("channels differ in AR order or window lengths")
    if obs.model not in ("one", "two") or logic.alarm_rule not in ("paper", "two_of_three"):
        raise Incompatible("unknown observer model or alarm rule")
    if any(g.method not in METHODS and g.method != "" for g in glrts):
        raise Incompatible("unknown GLRT method")
    n, w = glrts[0].window, slopes[0].window
    lay = layout(n, w, order, tuple(g._refit for g in glrts))
    P = np.zeros(lay[L_NP])
    F = np.zeros(lay[L_NF])
    S = np.zeros(lay[L_NS], dtype=np.int64)

    P[:TOP_P] = (c.v_max, c.n_max, c.settle_time, c.gate_timeout, c.ekf_gate, c.observer_gate,
                 c.gamma1, c.gamma2, c.gamma3)
    P[lay[L_PE]:lay[L_PE] + EKF_P] = (ekf.q_vw, ekf.q_psiw, ekf.q_a, ekf.r)
    P[lay[L_PO]:lay[L_PO] + OBS_P] = (
        obs.mass, obs.wing_area, obs.gain, obs.adaptation_gain, obs._sqrt_ga,
        obs._tnn_per_rho, obs._tnu_per_rho, 1.0 if obs.model == "two" else 0.0)
    for j, wh in enumerate(whs):
        P[lay[L_PW] + j * order:lay[L_PW] + (j + 1) * order] = wh.coeffs
    P[lay[L_PD]:lay[L_PD] + LOGIC_P] = (
        *logic.gammas, *logic.hold_levels, logic.r_axis, logic.rdot_axis, logic.confirm_time,
        logic.isolation_time, 1.0 if logic.alarm_rule == "two_of_three" else 0.0,
        1.0 if logic.isolation == "direction" else 0.0, 2.0)

    F[T_TIME], F[T_PENDING_DT], F[T_GATED_TIME] = d._time, d._pending_dt, d._gated_time
    F[T_LAST:T_LAST + N_OUT] = [float(v) for v in d._last]
    S[TS_GATES_RELEASED] = d._gates_released
    fe, se = lay[L_FE], lay[L_SE]
    F[fe:fe + EKF_F] = (ekf.v_w, ekf.psi_w, ekf.a, ekf._p00, ekf._p01, ekf._p02, ekf._p11,
                        ekf._p12, ekf._p22, ekf.innovation, ekf.innovation_var, ekf.v_gps2air)
    S[se + ES_SKIPPED], S[se + ES_GATED] = ekf.last_update_skipped, ekf.gated
    fo, so = lay[L_FO], lay[L_SO]
    F[fo:fo + OBS_F] = (obs.u_hat, obs.theta_uu, obs.theta_uualpha, obs.v_thrust,
                        obs.innovation)
    S[so + OS_INITIALISED], S[so + OS_SUBSTEPS] = obs._initialised, obs.last_substeps
    for j in range(N_CHANNELS):
        wh, g, sl = whs[j], glrts[j], slopes[j]
        F[lay[L_FW] + j * order:lay[L_FW] + (j + 1) * order] = wh._past
        S[lay[L_SW] + j * WH_S + WS_COUNT] = wh._count
        fg, sg = lay[L_FG] + j * (G_BUF + n), lay[L_SG] + j * GLRT_S
        F[fg:fg + G_BUF] = (g.x0, g.beta, g.beta0, g.log_statistic, g.statistic)
        F[fg + G_BUF:fg + G_BUF + n] = g._buf
        S[sg + GS_HEAD], S[sg + GS_N] = g._head, g.n
        S[sg + GS_METHOD] = METHODS.index(g.method) if g.method else -1
        fs, ss = lay[L_FS] + j * (SL_BUF + 2 * w), lay[L_SS] + j * SLOPE_S
        F[fs:fs + SL_BUF] = (sl.slope, sl.level, sl._t_ref, sl._st, sl._stt, sl._sr, sl._str)
        F[fs + SL_BUF:fs + SL_BUF + w] = sl._t
        F[fs + SL_BUF + w:fs + SL_BUF + 2 * w] = sl._r
        S[ss + SS_HEAD], S[ss + SS_N], S[ss + SS_SINCE] = sl._head, sl.n, sl._since
    fd, sd = lay[L_FD], lay[L_SD]
    F[fd + D_NORMAL_TIME], F[fd + D_ALARM_TIME] = logic.normal_time, logic.alarm_time
    fired = sum(1 << i for i in logic.fired if i in (1, 2, 3))
    if fired != sum(1 << i for i in set(logic.fired)):
        raise Incompatible("decision logic: fired residuals outside 1..3")
    S[sd:sd + LOGIC_S] = (logic.alarm, logic.fault_code, logic.hold_ekf, logic.hold_observer,
                          logic.normal_restored, fired, logic.alarm_count)
    return P, lay, F, S


# ------------------------------------------------------------------ arrays -> objects
def record(F: np.ndarray) -> tuple[Any, ...]:
    """The last output record in ``F`` as the streaming path's tuple (float, bool, int)."""
    values = F[T_LAST:T_LAST + N_OUT].tolist()
    return tuple(v if k == 0 else (bool(v) if k == 1 else int(v))
                 for v, k in zip(values, OUTPUT_KINDS, strict=True))


def unpack(d: Any, lay: np.ndarray, F: np.ndarray, S: np.ndarray) -> None:
    """Write the state arrays back into the Diagnoser's objects (exact copies)."""
    f = F.tolist()  # Python floats, as the objects hold them
    s = S.tolist()
    n, w, order = int(lay[L_N]), int(lay[L_W]), int(lay[L_ORDER])
    d._time, d._pending_dt, d._gated_time = f[T_TIME], f[T_PENDING_DT], f[T_GATED_TIME]
    d._gates_released = bool(s[TS_GATES_RELEASED])
    d._last = record(F)
    ekf, fe, se = d._ekf, int(lay[L_FE]), int(lay[L_SE])
    (ekf.v_w, ekf.psi_w, ekf.a, ekf._p00, ekf._p01, ekf._p02, ekf._p11, ekf._p12, ekf._p22,
     ekf.innovation, ekf.innovation_var, ekf.v_gps2air) = f[fe:fe + EKF_F]
    ekf.last_update_skipped, ekf.gated = bool(s[se + ES_SKIPPED]), bool(s[se + ES_GATED])
    obs, fo, so = d._observer, int(lay[L_FO]), int(lay[L_SO])
    obs.u_hat, obs.theta_uu, obs.theta_uualpha, obs.v_thrust, obs.innovation = \
        f[fo:fo + OBS_F]
    obs._initialised, obs.last_substeps = bool(s[so + OS_INITIALISED]), s[so + OS_SUBSTEPS]
    for j in range(N_CHANNELS):
        wh, g, sl = d._whiteners[j], d._glrts[j], d._slopes[j]
        fw = int(lay[L_FW]) + j * order
        wh._past = f[fw:fw + order]
        wh._count = s[int(lay[L_SW]) + j * WH_S + WS_COUNT]
        fg, sg = int(lay[L_FG]) + j * (G_BUF + n), int(lay[L_SG]) + j * GLRT_S
        g.x0, g.beta, g.beta0, g.log_statistic, g.statistic = f[fg:fg + G_BUF]
        g._buf[:] = F[fg + G_BUF:fg + G_BUF + n]
        g._head, g.n = s[sg + GS_HEAD], s[sg + GS_N]
        code = s[sg + GS_METHOD]
        g.method = METHODS[code] if code >= 0 else ""
        fs, ss = int(lay[L_FS]) + j * (SL_BUF + 2 * w), int(lay[L_SS]) + j * SLOPE_S
        sl.slope, sl.level, sl._t_ref, sl._st, sl._stt, sl._sr, sl._str = f[fs:fs + SL_BUF]
        sl._t = f[fs + SL_BUF:fs + SL_BUF + w]
        sl._r = f[fs + SL_BUF + w:fs + SL_BUF + 2 * w]
        sl._head, sl.n, sl._since = s[ss + SS_HEAD], s[ss + SS_N], s[ss + SS_SINCE]
    logic, fd, sd = d._logic, int(lay[L_FD]), int(lay[L_SD])
    logic.normal_time, logic.alarm_time = f[fd + D_NORMAL_TIME], f[fd + D_ALARM_TIME]
    alarm, fault, hold_ekf, hold_obs, restored, fired, count = s[sd:sd + LOGIC_S]
    logic.alarm, logic.fault_code = bool(alarm), fault
    logic.hold_ekf, logic.hold_observer = bool(hold_ekf), bool(hold_obs)
    logic.normal_restored, logic.alarm_count = bool(restored), count
    logic.fired.clear()
    logic.fired.update(i for i in (1, 2, 3) if fired >> i & 1)

