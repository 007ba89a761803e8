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

from airspeed_fdi.decision import CLOG, MIN_COS, DecisionLogic, RayDecisionLogic
from airspeed_fdi.detectors.adaptation_drift import AdaptationDrift
from airspeed_fdi.detectors.persistent_jump import PersistentJump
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
# GLRT: x0, beta, beta0, log L_G, L_G, then the ring buffer of N samples and the same
# samples sorted ascending (the first n of each; :func:`glrt_f_size` floats in all)
G_X0, G_BETA, G_BETA0, G_LOGSTAT, G_STAT, G_BUF = range(6)


def glrt_f_size(window: int) -> int:
    """Floats of one GLRT segment of F for a window of N samples: 5 scalars, the ring buffer
    and its sorted copy."""
    return G_BUF + 2 * window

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
# decision logic
PD_GAMMA1, PD_GAMMA2, PD_GAMMA3, PD_HOLD1, PD_HOLD2, PD_HOLD3, PD_R_AXIS, PD_RDOT_AXIS, \
    PD_CONFIRM, PD_ISO_TIME, PD_RULE_TWO, PD_ISO_DIRECTION = range(12)
LOGIC_P = 12

# ------------------------------------------------------------------ v2 segments
# (detection = "v2", airspeed_fdi.v2_channels; offsets within the v2 segment of F, S, P)
# F: gust power, last pitot sample, gust statistic and estimate; decision: confidence,
# normal time, alarm time, the fault vector's sum (3) and count; the floated statistics
# (one per detector, v2_detector_names order, and the optional adaptation drift's slot); the
# clog detector's scalars, then its two windows of W floats
(VF_G_POWER, VF_G_LAST, VF_G_STAT, VF_G_EST, VF_CONF, VF_NORMAL_TIME, VF_ALARM_TIME) = range(7)
VF_FAULT_SUM = 7  # 3 values: the residuals summed since the alarm onset; then their count
VF_FAULT_COUNT = 10
VF_COURSE_LAST, VF_COURSE_U = 11, 12  # turn gate: last course given, unwrapped course [rad]
# the unwrapped course's extremes over the normal period (a GPS fault's return) [rad]
VF_NORMAL_LO, VF_NORMAL_HI = 13, 14
VF_FLOATED = 15
N_V2_DETECTORS = 11  #: 8 matched GLRs (r1: 3, r2: 3, r3: 2), 2 jumps, the clog detector
N_MATCHED = 8
#: index in v2_detector_names of each matched GLR, of each persistent jump and of the clog
MATCHED_NAMES = (0, 1, 2, 3, 4, 5, 7, 8)
#: the persistent jumps: r2.jump (R2's raw residual), r3.gps_jump (the GPS ground speed)
N_JUMPS = 2
JUMP_NAMES = (6, 9)
JUMP_CHANNELS = (1, 2)
CLOG_NAME = 10
#: the optional adaptation drift (v2_channels.DRIFT, v2_drift_horizon_s > 0): its name's
#: index after the clog's, and the floated/threshold slots with it (the slot stays 0 off)
DRIFT_NAME = N_V2_DETECTORS
N_V2_SLOTS = N_V2_DETECTORS + 1
VF_CLOG = VF_FLOATED + N_V2_SLOTS
(VC_LAST, VC_ACC, VC_REF_ACC, VC_REF_LAST, VC_REF_POWER, VC_STAT, VC_EST) = range(7)
VC_SQ = 7  # then sq[W], ref_sq[W]
# S: gust has-last; decision: alarm, fault, hold_ekf, hold_obs, restored, fired bits, count;
# clog: count, has-last, block count, onset
(VS_G_HAS_LAST, VS_ALARM, VS_FAULT, VS_HOLD_EKF, VS_HOLD_OBS, VS_RESTORED, VS_FIRED,
 VS_ALARM_COUNT, VS_C_COUNT, VS_C_HAS_LAST, VS_C_N_ACC, VS_C_ONSET, VS_H_COUNT,
 VS_COURSE_HAS, VS_COURSE_COUNT, VS_H_HEAD, VS_COURSE_HEAD) = range(17)
# VS_H_COUNT: EKF states kept in the history (after the clog windows in F: a ring of H slots
# of 3 floats, the newest at slot VS_H_HEAD, age k at slot (VS_H_HEAD + k) mod H; H = the
# ramp window + 2, or the adaptation drift's horizon + 2 when longer), then the turn gate's
# courses (a ring of C = the ramp window, the newest at VS_COURSE_HEAD, age k at
# (VS_COURSE_HEAD + k) mod C; VS_COURSE_COUNT of them set).  A new sample steps the head back
# by one slot and overwrites the oldest: nothing is shifted.
V2_S = 17
# P: gust tau, sigma_ref, clip; decision: gammas (4), hold levels (4), R4 axes, confirm time,
# isolation time, alarm rule code, min |cos|, turn gate, a GPS fault's return turn; rays
# (4 x code, d0, d1, d2, used at the onset only); thresholds (N_V2_SLOTS, v2_detector_names
# order, the drift's last); clog: block, window, min samples, gain^2, clip
(VP_G_TAU, VP_G_SIGMA, VP_G_CLIP) = range(3)
VP_GAMMA = 3  # 4 values
VP_HOLD = 7  # 4 values
(VP_R_AXIS, VP_RDOT_AXIS, VP_CONFIRM, VP_ISO_TIME, VP_RULE,
 VP_MIN_COS, VP_TURN_GATE, VP_GPS_TURN) = range(11, 19)
VP_RAYS = 19  # 4 x 5
N_RAYS = 4
RAY_P = 5
VP_THRESHOLDS = VP_RAYS + RAY_P * N_RAYS  # 9
VP_CLOG = VP_THRESHOLDS + N_V2_SLOTS
(VCP_BLOCK, VCP_WINDOW, VCP_MIN, VCP_GAIN2, VCP_CLIP) = range(5)
V2_P = VP_CLOG + 5
# a matched GLR: F statistic, estimate, then the sums num and ls in buffers of 2 M floats each;
# S count, onset, base; P sigma, Huber c, kind (0 step, 1 ramp), then signature[M], den[M],
# scale[M].  The sums of onset age a (a = 0..M-1) are at num[base + a], ls[base + a]: a new
# sample steps base down by one, so every onset ages in place (the C core's way, no shift of
# the window), and when base reaches 0 the live sums move once to the top (every M + 1
# samples).  pack writes them at base M.
MF_STAT, MF_EST, MF_NUM = 0, 1, 2
MS_COUNT, MS_ONSET, MS_BASE = 0, 1, 2
MATCHED_S = 3


def matched_f_size(window: int) -> int:
    """Floats of one matched GLR's segment of F for a window of M samples: statistic,
    estimate and the two buffers of 2 M."""
    return MF_NUM + 4 * window
MP_SIGMA, MP_C, MP_KIND, MP_SIG = 0, 1, 2, 3
# a persistent jump (JUMP_NAMES): F statistic, estimate, then its window[Q] (oldest first,
# Q = persist + reference); S count, onset; P persist, reference, sigma
JF_STAT, JF_EST, JF_WIN = 0, 1, 2
JS_COUNT, JS_ONSET = 0, 1
JUMP_S = 2
JP_PERSIST, JP_REFERENCE, JP_SIGMA = 0, 1, 2
JUMP_P = 3
# the adaptation drift (AdaptationDrift of Theta_uu, optional): F statistic, estimate, then
# its window of R = horizon + reference samples as a mirrored ring of 2 R floats: slots i and
# i + R hold the same sample, the newest at slot head (0 <= head < R), age k at head + k, so
# any span of ages is one contiguous run (a new sample steps head back and is written twice);
# S count, head, onset; P average, horizon, reference [samples], sigma, the pairwise depths
# of the average and reference spans (pairwise_depth)
XF_STAT, XF_EST, XF_RING = 0, 1, 2
XS_COUNT, XS_HEAD, XS_ONSET = 0, 1, 2
DRIFT_S = 3
XP_AVERAGE, XP_HORIZON, XP_REFERENCE, XP_SIGMA, XP_AVERAGE_DEPTH, XP_REFERENCE_DEPTH = range(6)
DRIFT_P = 6
#: numpy's pairwise summation (``np.add.reduce`` of a contiguous float64 array), which the
#: kernel's drift means repeat: a block of at most PAIRWISE_BLOCK samples is summed in 8
#: interleaved partial sums, a longer one halved (at a multiple of 8); the kernel has
#: PAIRWISE_LEVELS halvings (every span up to 30,728 samples)
PAIRWISE_BLOCK = 128
PAIRWISE_LEVELS = 8


def pairwise_depth(n: int) -> int:
    """Halvings numpy's pairwise summation makes on ``n`` samples (0 for a block)."""
    if n <= PAIRWISE_BLOCK:
        return 0
    half = n // 2 - (n // 2) % 8
    return 1 + max(pairwise_depth(half), pairwise_depth(n - half))
#: alarm-rule codes of the decision segments
RULE_CODES = {"paper": 0, "two_of_three": 1, "any": 2}

# ------------------------------------------------------------------ L (layout) entries
(L_N, L_W, L_ORDER, L_REFIT0, L_REFIT1, L_REFIT2,
 L_FE, L_FO, L_FW, L_FG, L_FS, L_FD,  # F offsets: EKF, observer, whiteners, GLRTs, slopes, logic
 L_SE, L_SO, L_SW, L_SG, L_SS, L_SD,  # S offsets
 L_PE, L_PO, L_PW, L_PD,  # P offsets: EKF, observer, whiteners, logic
 L_NF, L_NS, L_NP,
 # v2: flag, segment offsets, clog window W, EKF history length H, course ring length C
 L_V2, L_V2F, L_V2S, L_V2P, L_V2W, L_V2H, L_V2C) = range(32)
L_V2M = 32  #: per matched GLR: F, S, P offsets and window M (4 entries each)
L_V2J = L_V2M + 4 * N_MATCHED  #: per persistent jump: F, S, P offsets and window Q
#: the adaptation drift: F, S, P offsets and window R = horizon + reference (0: no drift)
L_V2D = L_V2J + 4 * N_JUMPS
N_LAYOUT = L_V2D + 4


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
                      (L_FG, N_CHANNELS * glrt_f_size(window)),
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


def v2_layout(lay: np.ndarray, windows: tuple[int, ...], clog_window: int,
              history: int, jump_windows: tuple[int, ...], courses: int | None = None,
              drift_window: int = 0) -> np.ndarray:
    """``lay`` extended by the v2 segments: the matched GLRs' windows M (v2_detector_names
    order), the clog detector's window W, the EKF history's length H, the persistent
    jumps' windows Q (persist + reference samples, JUMP_NAMES order), the turn gate's
    course ring C (default H - 2, the ramp window) and the adaptation drift's window R
    (horizon + reference samples; 0 = no drift)."""
    lay = lay.copy()
    courses = history - 2 if courses is None else courses
    f, s, p = int(lay[L_NF]), int(lay[L_NS]), int(lay[L_NP])
    lay[L_V2], lay[L_V2W], lay[L_V2H], lay[L_V2C] = 1, clog_window, history, courses
    lay[L_V2F], lay[L_V2S], lay[L_V2P] = f, s, p
    f += VF_CLOG + VC_SQ + 2 * clog_window + 3 * history + courses
    s += V2_S
    p += V2_P
    for k, m in enumerate(windows):
        base = L_V2M + 4 * k
        lay[base:base + 4] = (f, s, p, m)
        f += matched_f_size(m)
        s += MATCHED_S
        p += MP_SIG + 3 * m
    for i, q in enumerate(jump_windows):
        lay[L_V2J + 4 * i:L_V2J + 4 * i + 4] = (f, s, p, q)
        f += JF_WIN + q
        s += JUMP_S
        p += JUMP_P
    if drift_window > 0:
        lay[L_V2D:L_V2D + 4] = (f, s, p, drift_window)
        f += XF_RING + 2 * drift_window
        s += DRIFT_S
        p += DRIFT_P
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
    v2 = d._v2
    logic_type = DecisionLogic if v2 is None else RayDecisionLogic
    if not (type(ekf) is WindEKF and type(obs) is ThrustObserver
            and type(logic) is logic_type and len(whs) == len(glrts) == len(slopes) == 3
            and all(type(w) is ARWhitener for w in whs)
            and all(type(g) is CauchyGLRT and g._kernel_allowed for g in glrts)
            and all(type(s) is SlopeEstimator for s in slopes)):
        raise Incompatible("a component is not the kernel's kind (or a GLRT is on numpy)")
    order = len(whs[0].coeffs)
    if any(len(w.coeffs) != order for w in whs) or len({g.window for g in glrts}) != 1 \
            or len({s.window for s in slopes}) != 1:
        raise Incompatible("channels differ in AR order or window lengths")
    if obs.model not in ("one", "two") or logic.alarm_rule not in RULE_CODES:
        raise Incompatible("unknown observer model or alarm rule")
    if any(g.method not in METHODS and g.method != "" for g in glrts):
        raise Incompatible("unknown GLRT method")
    n, w = glrts[0].window, slopes[0].window
    lay = layout(n, w, order, tuple(g._refit for g in glrts))
    if v2 is not None:
        if order != 2:
            raise Incompatible("v2 needs AR(2) whitening")
        if v2.drift is not None and (
                type(v2.drift) is not AdaptationDrift
                or max(pairwise_depth(v2.drift.params.average),
                       pairwise_depth(v2.drift.params.reference)) > PAIRWISE_LEVELS):
            raise Incompatible("v2: the adaptation drift is not the kernel's kind (or its "
                               "spans are longer than the kernel's pairwise sums)")
        lay = v2_layout(lay, tuple(det.params.window for det, _ in _matched(v2)),
                        v2.clog.params.window, v2.history.shape[0],
                        tuple(j.window.size for j in _jumps(v2)), v2.courses.size,
                        0 if v2.drift is None else v2.drift.window.size)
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
    if v2 is None:
        P[lay[L_PD]:lay[L_PD] + LOGIC_P] = (
            *logic.gammas, *logic.hold_levels, logic.r_axis, logic.rdot_axis,
            logic.confirm_time, logic.isolation_time, float(RULE_CODES[logic.alarm_rule]),
            1.0 if logic.isolation == "direction" else 0.0)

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
        fg, sg = lay[L_FG] + j * glrt_f_size(n), lay[L_SG] + j * GLRT_S
        F[fg:fg + G_BUF] = (g.x0, g.beta, g.beta0, g.log_statistic, g.statistic)
        F[fg + G_BUF:fg + G_BUF + n] = g._buf
        F[fg + G_BUF + n:fg + G_BUF + n + g.n] = np.sort(g._buf[:g.n])
        S[sg + GS_HEAD], S[sg + GS_N] = g._head, g.n
        S[sg + GS_METHOD] = METHODS.index(g.method) if g.method else -1
        fs, ss = lay[L_FS] + j * (SL_BUF + 2 * w), lay[L_SS] + j * SLOPE_S
        F[fs:fs + SL_BUF] = (sl.slope, sl.level, sl._t_ref, sl._st, sl._stt, sl._sr, sl._str)
        F[fs + SL_BUF:fs + SL_BUF + w] = sl._t
        F[fs + SL_BUF + w:fs + SL_BUF + 2 * w] = sl._r
        S[ss + SS_HEAD], S[ss + SS_N], S[ss + SS_SINCE] = sl._head, sl.n, sl._since
    channels = (1, 2, 3) if v2 is None else (1, 2, 3, CLOG)
    fired = sum(1 << i for i in logic.fired if i in channels)
    if fired != sum(1 << i for i in set(logic.fired)):
        raise Incompatible("decision logic: fired channels outside 1..3 (4: clog)")
    if v2 is not None:
        _pack_v2(v2, logic, fired, lay, P, F, S)
        # the estimators read their holds from the paper logic's segment (kept in step)
        sd = lay[L_SD]
        S[sd + DS_HOLD_EKF], S[sd + DS_HOLD_OBS] = logic.hold_ekf, logic.hold_observer
        return P, lay, F, S
    fd, sd = lay[L_FD], lay[L_SD]
    F[fd + D_NORMAL_TIME], F[fd + D_ALARM_TIME] = logic.normal_time, logic.alarm_time
    S[sd:sd + LOGIC_S] = (logic.alarm, logic.fault_code, logic.hold_ekf, logic.hold_observer,
                          logic.normal_restored, fired, logic.alarm_count)
    return P, lay, F, S


def _matched(v2: Any) -> list[tuple[Any, int]]:
    """(matched GLR, kind) of the v2 channels: the detectors fed the whitened residual, in
    v2_detector_names order (the persistent jumps left out)."""
    return [(det, kind) for dets, kinds, sources in zip(v2.detectors, v2.kinds, v2.inputs,
                                                         strict=True)
            for det, kind, source in zip(dets, kinds, sources, strict=True)
            if source == "whitened"]


def _jumps(v2: Any) -> list[Any]:
    """The persistent jumps, JUMP_NAMES order: R2's on its raw residual, R3's on the GPS
    ground speed (the raw-input detectors the kernel implements)."""
    raw = [(j, det, source) for j, (dets, sources) in enumerate(zip(v2.detectors, v2.inputs,
                                                                     strict=True))
           for det, source in zip(dets, sources, strict=True) if source != "whitened"]
    if [(j, source) for j, _, source in raw] != [(1, "raw"), (2, "gps_speed")] \
            or any(type(det) is not PersistentJump for _, det, _ in raw):
        raise Incompatible("v2: the kernel implements R2's raw jump and R3's GPS-speed jump")
    return [det for _, det, _ in raw]


def _pack_v2(v2: Any, logic: Any, fired: int, lay: np.ndarray, P: np.ndarray, F: np.ndarray,
             S: np.ndarray) -> None:
    """The v2 channels (V2Channels) and the RayDecisionLogic into their segments."""
    f0, s0, p0, w = int(lay[L_V2F]), int(lay[L_V2S]), int(lay[L_V2P]), int(lay[L_V2W])
    gust, clog = v2.gust, v2.clog
    gp, cp = gust.params, clog.params
    if not (gp.difference and cp.difference and cp.reference == "external"
            and clog._ref_pending is None and len(logic.rays) == N_RAYS):
        raise Incompatible("v2: not the kernel's gust/clog form")
    P[p0 + VP_G_TAU], P[p0 + VP_G_SIGMA], P[p0 + VP_G_CLIP] = gp.tau, gp.sigma_ref, gp.clip
    P[p0 + VP_GAMMA:p0 + VP_GAMMA + 4] = logic.gammas
    P[p0 + VP_HOLD:p0 + VP_HOLD + 4] = logic.hold_levels
    P[p0 + VP_R_AXIS:p0 + VP_GPS_TURN + 1] = (
        logic.r_axis, logic.rdot_axis, logic.confirm_time, logic.isolation_time,
        float(RULE_CODES[logic.alarm_rule]), MIN_COS, v2.design.turn_gate,
        logic.gps_return_turn)
    for k, (code, ray) in enumerate(logic.rays):
        P[p0 + VP_RAYS + RAY_P * k:p0 + VP_RAYS + RAY_P * k + RAY_P] = (
            float(code), *ray, 1.0 if k in logic.onset_only else 0.0)
    P[p0 + VP_THRESHOLDS:p0 + VP_THRESHOLDS + len(v2.thresholds)] = v2.thresholds
    P[p0 + VP_CLOG:p0 + VP_CLOG + 5] = (cp.block, cp.window, cp.min_samples,
                                        cp.reference_gain ** 2, cp.reference_clip)
    F[f0 + VF_G_POWER] = gust.power
    F[f0 + VF_G_LAST] = 0.0 if gust._last is None else gust._last
    F[f0 + VF_G_STAT], F[f0 + VF_G_EST] = gust.statistic, gust.estimate
    S[s0 + VS_G_HAS_LAST] = gust._last is not None
    F[f0 + VF_CONF] = logic.confidence
    F[f0 + VF_NORMAL_TIME], F[f0 + VF_ALARM_TIME] = logic.normal_time, logic.alarm_time
    F[f0 + VF_FAULT_SUM:f0 + VF_FAULT_SUM + 3] = logic.fault_sum
    F[f0 + VF_FAULT_COUNT] = logic.fault_count
    F[f0 + VF_NORMAL_LO], F[f0 + VF_NORMAL_HI] = logic.normal_course_lo, logic.normal_course_hi
    S[s0 + VS_ALARM:s0 + VS_ALARM_COUNT + 1] = (
        logic.alarm, logic.fault_code, logic.hold_ekf, logic.hold_observer,
        logic.normal_restored, fired, logic.alarm_count)
    floated = v2.statistics()
    F[f0 + VF_FLOATED:f0 + VF_FLOATED + len(floated)] = floated
    c = f0 + VF_CLOG
    F[c + VC_LAST] = 0.0 if clog._last is None else clog._last
    F[c + VC_REF_LAST] = 0.0 if clog._ref_last is None else clog._ref_last
    F[c + VC_ACC], F[c + VC_REF_ACC] = clog._acc, clog._ref_acc
    F[c + VC_REF_POWER], F[c + VC_STAT] = clog.reference_power, clog.statistic
    F[c + VC_EST] = clog.estimate
    F[c + VC_SQ:c + VC_SQ + w] = clog._sq
    F[c + VC_SQ + w:c + VC_SQ + 2 * w] = clog._ref_sq
    h = v2.history  # newest first: the rings with their heads at slot 0
    F[c + VC_SQ + 2 * w:c + VC_SQ + 2 * w + h.size] = h.ravel()
    S[s0 + VS_H_COUNT], S[s0 + VS_H_HEAD] = v2.history_count, 0
    k0 = c + VC_SQ + 2 * w + h.size
    F[k0:k0 + v2.courses.size] = v2.courses
    S[s0 + VS_COURSE_HEAD] = 0
    F[f0 + VF_COURSE_LAST] = 0.0 if v2.course_last is None else v2.course_last
    F[f0 + VF_COURSE_U] = v2.course_unwrapped
    S[s0 + VS_COURSE_HAS] = v2.course_last is not None
    S[s0 + VS_COURSE_COUNT] = v2.course_count
    if (clog._last is None) != (clog._ref_last is None):
        raise Incompatible("v2: clog reference out of step")
    S[s0 + VS_C_COUNT], S[s0 + VS_C_HAS_LAST] = clog._count, clog._last is not None
    S[s0 + VS_C_N_ACC], S[s0 + VS_C_ONSET] = clog._n_acc, clog.onset
    for i, jump in enumerate(_jumps(v2)):
        fj, sj, pj, q = (int(v) for v in lay[L_V2J + 4 * i:L_V2J + 4 * i + 4])
        jp = jump.params
        P[pj + JP_PERSIST], P[pj + JP_REFERENCE], P[pj + JP_SIGMA] = jp.persist, \
            jp.reference, jp.sigma
        F[fj + JF_STAT], F[fj + JF_EST] = jump.statistic, jump.estimate
        F[fj + JF_WIN:fj + JF_WIN + q] = jump.window
        S[sj + JS_COUNT], S[sj + JS_ONSET] = jump.count, jump.onset
    for k, (det, kind) in enumerate(_matched(v2)):
        fm, sm, pm, m = (int(v) for v in lay[L_V2M + 4 * k:L_V2M + 4 * k + 4])
        mp = det.params
        if mp.robust != "huber" or det._sig.size != m:
            raise Incompatible("v2: a matched GLR not of the kernel's form")
        P[pm + MP_SIGMA], P[pm + MP_C], P[pm + MP_KIND] = mp.sigma, mp.huber_c, float(kind)
        P[pm + MP_SIG:pm + MP_SIG + m] = det._sig
        P[pm + MP_SIG + m:pm + MP_SIG + 2 * m] = det._den
        P[pm + MP_SIG + 2 * m:pm + MP_SIG + 3 * m] = det._scale
        F[fm + MF_STAT], F[fm + MF_EST] = det.statistic, det.estimate
        F[fm + MF_NUM + m:fm + MF_NUM + 2 * m] = det._num  # ages 0..M-1 at base M
        F[fm + MF_NUM + 3 * m:fm + MF_NUM + 4 * m] = det._ls
        S[sm + MS_COUNT], S[sm + MS_ONSET], S[sm + MS_BASE] = det._count, det.onset, m
    if v2.drift is not None:
        _pack_drift(v2.drift, lay, P, F, S)


def _pack_drift(drift: AdaptationDrift, lay: np.ndarray, P: np.ndarray, F: np.ndarray,
                S: np.ndarray) -> None:
    """The adaptation drift into its segments: the window (newest first) twice, head 0."""
    fx, sx, px, r = (int(v) for v in lay[L_V2D:L_V2D + 4])
    dp = drift.params
    P[px + XP_AVERAGE], P[px + XP_HORIZON], P[px + XP_REFERENCE], P[px + XP_SIGMA] = \
        dp.average, dp.horizon, dp.reference, dp.sigma
    P[px + XP_AVERAGE_DEPTH] = pairwise_depth(dp.average)
    P[px + XP_REFERENCE_DEPTH] = pairwise_depth(dp.reference)
    F[fx + XF_STAT], F[fx + XF_EST] = drift.statistic, drift.estimate
    F[fx + XF_RING:fx + XF_RING + r] = drift.window
    F[fx + XF_RING + r:fx + XF_RING + 2 * r] = drift.window
    S[sx + XS_COUNT], S[sx + XS_HEAD], S[sx + XS_ONSET] = drift.count, 0, drift.onset


def _unpack_v2(d: Any, lay: np.ndarray, F: np.ndarray, S: np.ndarray) -> None:
    """The v2 segments back into the V2Channels and RayDecisionLogic (exact copies)."""
    v2, logic = d._v2, d._logic
    f, s = F.tolist(), S.tolist()
    f0, s0, w = int(lay[L_V2F]), int(lay[L_V2S]), int(lay[L_V2W])
    gust, clog = v2.gust, v2.clog
    gust.power, gust.statistic, gust.estimate = f[f0 + VF_G_POWER], f[f0 + VF_G_STAT], \
        f[f0 + VF_G_EST]
    gust._last = f[f0 + VF_G_LAST] if s[s0 + VS_G_HAS_LAST] else None
    logic.confidence = f[f0 + VF_CONF]
    logic.normal_time, logic.alarm_time = f[f0 + VF_NORMAL_TIME], f[f0 + VF_ALARM_TIME]
    logic.fault_sum = f[f0 + VF_FAULT_SUM:f0 + VF_FAULT_SUM + 3]
    logic.fault_count = int(f[f0 + VF_FAULT_COUNT])
    logic.normal_course_lo = float(f[f0 + VF_NORMAL_LO])
    logic.normal_course_hi = float(f[f0 + VF_NORMAL_HI])
    alarm, fault, hold_ekf, hold_obs, restored, fired, count = \
        s[s0 + VS_ALARM:s0 + VS_ALARM_COUNT + 1]
    logic.alarm, logic.fault_code = bool(alarm), fault
    logic.hold_ekf, logic.hold_observer = bool(hold_ekf), bool(hold_obs)
    logic.normal_restored, logic.alarm_count = bool(restored), count
    logic.fired.clear()
    logic.fired.update(i for i in (1, 2, 3, CLOG) if fired >> i & 1)
    c = f0 + VF_CLOG
    has = bool(s[s0 + VS_C_HAS_LAST])
    clog._last = f[c + VC_LAST] if has else None
    clog._ref_last = f[c + VC_REF_LAST] if has else None
    clog._acc, clog._ref_acc = f[c + VC_ACC], f[c + VC_REF_ACC]
    clog.reference_power, clog.statistic, clog.estimate = f[c + VC_REF_POWER], \
        f[c + VC_STAT], f[c + VC_EST]
    clog._sq[:] = F[c + VC_SQ:c + VC_SQ + w]
    clog._ref_sq[:] = F[c + VC_SQ + w:c + VC_SQ + 2 * w]
    h = v2.history  # the rings newest first from their heads
    ring = F[c + VC_SQ + 2 * w:c + VC_SQ + 2 * w + h.size].reshape(h.shape)
    h[:] = np.roll(ring, -s[s0 + VS_H_HEAD], axis=0)
    v2.history_count = s[s0 + VS_H_COUNT]
    k0 = c + VC_SQ + 2 * w + h.size
    v2.courses[:] = np.roll(F[k0:k0 + v2.courses.size], -s[s0 + VS_COURSE_HEAD])
    v2.course_last = f[f0 + VF_COURSE_LAST] if s[s0 + VS_COURSE_HAS] else None
    v2.course_unwrapped = f[f0 + VF_COURSE_U]
    v2.course_count = s[s0 + VS_COURSE_COUNT]
    clog._count, clog._n_acc, clog.onset = s[s0 + VS_C_COUNT], s[s0 + VS_C_N_ACC], \
        s[s0 + VS_C_ONSET]
    for k, (det, _) in enumerate(_matched(v2)):
        fm, sm, _, m = (int(v) for v in lay[L_V2M + 4 * k:L_V2M + 4 * k + 4])
        det.statistic, det.estimate = f[fm + MF_STAT], f[fm + MF_EST]
        b = fm + MF_NUM + s[sm + MS_BASE]  # ages 0..M-1 from the base
        det._num[:] = F[b:b + m]
        det._ls[:] = F[b + 2 * m:b + 3 * m]
        det._count, det.onset = s[sm + MS_COUNT], s[sm + MS_ONSET]
    for i, jump in enumerate(_jumps(v2)):
        fj, sj, _, q = (int(v) for v in lay[L_V2J + 4 * i:L_V2J + 4 * i + 4])
        jump.statistic, jump.estimate = f[fj + JF_STAT], f[fj + JF_EST]
        jump.window[:] = F[fj + JF_WIN:fj + JF_WIN + q]
        jump.count, jump.onset = s[sj + JS_COUNT], s[sj + JS_ONSET]
    if v2.drift is not None:
        fx, sx, _, r = (int(v) for v in lay[L_V2D:L_V2D + 4])
        drift = v2.drift
        drift.statistic, drift.estimate = f[fx + XF_STAT], f[fx + XF_EST]
        head = fx + XF_RING + s[sx + XS_HEAD]  # ages 0..R-1 from the head (mirrored ring)
        drift.window[:] = F[head:head + r]
        drift.count, drift.onset = s[sx + XS_COUNT], s[sx + XS_ONSET]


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
        fg, sg = int(lay[L_FG]) + j * glrt_f_size(n), int(lay[L_SG]) + j * GLRT_S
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
    if lay[L_V2]:
        _unpack_v2(d, lay, F, S)
        return
    logic, fd, sd = d._logic, int(lay[L_FD]), int(lay[L_SD])
    logic.normal_time, logic.alarm_time = f[fd + D_NORMAL_TIME], f[fd + D_ALARM_TIME]
    alarm, fault, hold_ekf, hold_obs, restored, fired, count = s[sd:sd + LOGIC_S]
    logic.alarm, logic.fault_code = bool(alarm), fault
    logic.hold_ekf, logic.hold_observer = bool(hold_ekf), bool(hold_obs)
    logic.normal_restored, logic.alarm_count = bool(restored), count
    logic.fired.clear()
    logic.fired.update(i for i in (1, 2, 3) if fired >> i & 1)

