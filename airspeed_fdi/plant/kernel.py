"""The whole flight in one compiled loop: autopilot, dynamics, sensors, faults, envelope.

:func:`run_compiled` is :func:`airspeed_fdi.plant.flight.simulate_flight` without Python per
sample. It reproduces the step loop of :class:`~airspeed_fdi.plant.flight.AircraftSim` bit
for bit (tested):

* every random number is drawn beforehand in Python with the same ``numpy.random.Generator``
  calls, in the same order and block sizes, as the step loop draws them (Dryden turbulence
  and its patches in 600-sample blocks, sensor noise in 600-row blocks, the spike draws of
  the fault generator as one stream of uniforms walked in the same order);
* the 1-cos gusts are evaluated block by block with the same numpy code;
* the per-sample code below mirrors autopilot.py, sensors.py, faults.py, envelope.py, isa.py
  and ``AircraftSim._measure`` operation for operation. Two Python operations are not what
  LLVM makes of the same text and are reproduced explicitly: ``x ** 2`` is C ``pow(x, 2.0)``
  in CPython (it differs from ``x * x`` in the last bit for ~0.1 % of arguments), so the
  exponent is a run-time value the compiler cannot fold; ``math.hypot`` is CPython's own
  compensated algorithm (3.10/3.11 ``vector_norm``), not the C library's ``hypot``, so it is
  ported (:func:`py_hypot`).

The dynamics are the very functions the numba backend compiles (:mod:`.backend`). Physical
constants reach the kernel in the ``cfg`` array (not as frozen globals), and the cached
machine code is keyed on the source of :mod:`.dynamics`, so an edit there recompiles it.
"""

from __future__ import annotations

import hashlib
import math
import types
from pathlib import Path
from typing import Any

import numba
import numpy as np

from airspeed_fdi import atmosphere
from airspeed_fdi.plant import backend as backends
from airspeed_fdi.plant import dynamics as dyn
from airspeed_fdi.plant import isa
from airspeed_fdi.plant import sensors as sens
from airspeed_fdi.plant.faults import FAULT_TYPES
from airspeed_fdi.plant.wind import gust_block

#: the per-sample helpers: compiled into the cached loops that call them, not cached on
#: their own (a cached helper would not notice an edit of the constants it reads elsewhere)
jit = numba.njit(cache=False, fastmath=False)

#: loss-of-control reasons by code (0 = none), as envelope.loss_of_control spells them
REASONS = ("", "non-finite state", "ground impact", "stall", "overspeed", "roll departure",
           "pitch departure", "roll limit cycle")
R_NONFINITE = 1

#: fault type codes (index in faults.FAULT_TYPES)
(F_NONE, F_STEP, F_RAMP, F_CLOG, F_ICING, F_SPIKES, F_GPS_BIAS, F_GPS_COURSE, F_THRUST,
 F_PROP, F_ENGINE) = range(len(FAULT_TYPES))

#: output rows, in this order (telemetry first, then truth without its repeated time)
OUT_KEYS = ("time", "v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p",
            "gps_valid", "throttle", "v_air_true", "wind_speed_true", "wind_dir_true",
            "fault_active", "fault_value", "v_pitot_healthy", "wind_speed_mean",
            "wind_dir_mean", "north", "east", "altitude", "airspeed_mean_air", "gamma",
            "heading", "bank", "alpha_true", "beta_true", "theta_true", "n_prop_true",
            "thrust", "drag", "advance_ratio", "mass", "v_ground", "course",
            "throttle_effective", "autopilot_mode", "roll_rate", "roll_rate_rms")
(O_TIME, O_V_PITOT, O_V_GPS, O_PSI_GPS, O_THETA, O_N_PROP, O_ALPHA, O_H_P, O_GPS_VALID,
 O_THROTTLE, O_V_AIR, O_WS_TRUE, O_WD_TRUE, O_F_ACTIVE, O_F_VALUE, O_V_HEALTHY, O_WS_MEAN,
 O_WD_MEAN, O_NORTH, O_EAST, O_ALT, O_V_MEAN_AIR, O_GAMMA, O_HEADING, O_BANK, O_ALPHA_T,
 O_BETA, O_THETA_T, O_N_PROP_T, O_THRUST, O_DRAG, O_J, O_MASS, O_V_GROUND, O_COURSE,
 O_THR_EFF, O_MODE, O_ROLL_RATE, O_ROLL_RMS) = range(len(OUT_KEYS))

#: entries of the ``cfg`` array (scalars of the scenario, the set-up and the constants)
CFG_KEYS = (
    # flight, constants
    "sample_time", "dt", "nsub", "duration", "g", "two",
    "rho0", "lapse", "t0", "exp_rho", "exp_p", "p0", "atm_t0", "atm_lapse", "atm_p0",
    "atm_exp",
    # airframe and the autopilot's alpha estimate
    "mass_nominal", "alpha_0", "wing_area", "cl_alpha", "alpha_stall",
    # autopilot
    "airspeed_cmd", "altitude_cmd", "bank_max", "gamma_max", "k_course", "k_path", "chi_inf",
    "k_altitude", "speed_kp", "speed_ki", "speed_filter_s", "schedule_v_min", "trim_throttle",
    "failsafe_throttle", "v_design", "turn_radius", "wp0", "wp_n0", "wp_e0", "wp_n1", "wp_e1",
    "wp_n2", "wp_e2", "wp_n3", "wp_e3",
    # mean wind
    "wind_speed", "wind_dir", "wind_ref_alt", "wind_exponent",
    # sensors
    "pitot_noise", "pitot_flow_noise", "pitot_flow_lambda", "pitot_lag_s", "pitot_quantum",
    "pitot_scale", "gps_noise", "gps_position_noise", "gps_outage_per_hour", "gps_outage_s",
    "theta_noise", "n_prop_noise", "h_p_noise", "h_p_quantum", "alpha_noise", "theta_bias",
    "h_p_bias", "p_t0", "gps_every", "gps_delay",
    # fault
    "fault_type", "onset", "magnitude", "rate", "fault_duration", "recovery", "leak_tc",
    "probability", "fault_end", "clog_close",
    # envelope
    "v_max", "v_min", "env_bank_max", "env_gamma_max", "h_min", "roll_rms_max", "roll_alpha",
)
_C = {k: i for i, k in enumerate(CFG_KEYS)}
(C_TS, C_DT, C_NSUB, C_DURATION, C_G, C_TWO, C_RHO0, C_LAPSE, C_T0, C_EXP_RHO, C_EXP_P,
 C_P0, C_ATM_T0, C_ATM_LAPSE, C_ATM_P0, C_ATM_EXP, C_MASS_NOM, C_ALPHA_0, C_WING_AREA,
 C_CL_ALPHA, C_ALPHA_STALL, C_V_CMD, C_H_CMD, C_BANK_MAX, C_GAMMA_MAX, C_K_COURSE, C_K_PATH,
 C_CHI_INF, C_K_ALT, C_SPEED_KP, C_SPEED_KI, C_SPEED_FILTER, C_SCHED_V_MIN, C_TRIM_THR,
 C_FAILSAFE_THR, C_V_DESIGN, C_TURN_RADIUS, C_WP0, C_WPS, _WP_E0, _WP_N1, _WP_E1, _WP_N2,
 _WP_E2, _WP_N3, _WP_E3, C_WIND_SPEED, C_WIND_DIR, C_WIND_REF, C_WIND_EXP, C_PITOT_NOISE,
 C_FLOW_NOISE, C_FLOW_LAMBDA, C_PITOT_LAG, C_PITOT_Q, C_PITOT_SCALE, C_GPS_NOISE, C_GPS_POS,
 C_OUTAGE_RATE, C_OUTAGE_S, C_THETA_NOISE, C_NPROP_NOISE, C_HP_NOISE, C_HP_Q, C_ALPHA_NOISE,
 C_THETA_BIAS, C_HP_BIAS, C_P_T0, C_GPS_EVERY, C_GPS_DELAY, C_FTYPE, C_ONSET, C_MAG, C_RATE,
 C_FDUR, C_RECOVERY, C_LEAK_TC, C_PROB, C_FEND, C_CLOG_CLOSE, C_V_MAX, C_V_MIN,
 C_ENV_BANK, C_ENV_GAMMA, C_H_MIN, C_ROLL_RMS_MAX, C_ROLL_ALPHA) = range(len(CFG_KEYS))

T27 = 134217729.0  #: 2**27 + 1, Veltkamp's splitter
TWO_PI = 2.0 * math.pi
DBL_MIN = 2.2250738585072014e-308


# ---------------------------------------------------------------------------- arithmetic
@jit
def py_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` exactly as CPython 3.10/3.11 computes it (``vector_norm``).

    Squares split exactly (Veltkamp), sums kept with their rounding errors, one Newton
    correction of the square root; the C library's ``hypot`` differs in the last bit for
    ~0.5 % of arguments.
    """
    x = abs(x)
    y = abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    mx = x if x > y else y
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    if max_e < -1023:  # subnormal: scale to normal first (lossless)
        return DBL_MIN * py_hypot(x / DBL_MIN, y / DBL_MIN)
    scale = math.ldexp(1.0, -max_e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    for v in (x, y):
        v = v * scale
        t = v * T27
        hi = t - (t - v)
        lo = v - hi
        sq = hi * hi
        old = csum
        csum += sq
        frac1 += (old - csum) + sq
        sq = 2.0 * hi * lo
        old = csum
        csum += sq
        frac2 += (old - csum) + sq
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * T27
    hi = t - (t - h)
    lo = h - hi
    sq = -hi * hi
    old = csum
    csum += sq
    frac1 += (old - csum) + sq
    sq = -2.0 * hi * lo
    old = csum
    csum += sq
    frac2 += (old - csum) + sq
    sq = -lo * lo
    old = csum
    csum += sq
    frac3 += (old - csum) + sq
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@jit
def _quantise(x: float, q: float) -> float:
    return q * round(x / q) if q > 0.0 else x


@jit
def _clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


# ---------------------------------------------------------------------------- isa.py
@jit
def _density(c, h: float) -> float:
    h = min(max(h, 0.0), 11000.0)
    return c[C_RHO0] * (1.0 - c[C_LAPSE] * h / c[C_T0]) ** c[C_EXP_RHO]


@jit
def _pressure(c, h: float) -> float:
    h = min(max(h, -500.0), 11000.0)
    return c[C_P0] * (1.0 - c[C_LAPSE] * h / c[C_T0]) ** c[C_EXP_P]


@jit
def _pressure_altitude(c, p: float) -> float:
    p = max(p, 1.0)
    if not (p > 0.0 and math.isfinite(p)):
        return math.nan
    return c[C_ATM_T0] / c[C_ATM_LAPSE] * (1.0 - (p / c[C_ATM_P0]) ** (1.0 / c[C_ATM_EXP]))


@jit
def _density_at_pressure(c, p: float) -> float:
    return c[C_RHO0] * (max(p, 1.0) / c[C_P0]) ** (c[C_EXP_RHO] / c[C_EXP_P])


# ---------------------------------------------------------------------------- faults.py
@jit
def _ramp(t: float, onset: float, amplitude: float, slope: float) -> float:
    if t < onset:
        return 0.0
    if slope <= 0.0:
        return amplitude
    f = slope * (t - onset)
    return amplitude if f >= abs(amplitude) else (f if amplitude >= 0.0 else -f)


@jit
def _icing(t: float, onset: float, depth: float, rate: float, hold_s: float,
           recovery_s: float) -> float:
    if t < onset:
        return 0.0
    t_rec = onset + hold_s
    if t < t_rec:
        return -_ramp(t, onset, abs(depth), rate)
    at_rec = -_ramp(t_rec, onset, abs(depth), rate)
    if recovery_s <= 0.0 or t >= t_rec + recovery_s:
        return 0.0
    return at_rec * (1.0 - (t - t_rec) / recovery_s)


@jit
def _fault_active(c, t: float) -> bool:
    return c[C_FTYPE] != F_NONE and c[C_ONSET] <= t < c[C_FEND]


@jit
def _propulsion(c, t: float) -> tuple[float, float, float]:
    ft = c[C_FTYPE]
    if (ft != F_THRUST and ft != F_PROP and ft != F_ENGINE) or t < c[C_ONSET]:
        return 1.0, 1.0, 1.0
    if ft == F_ENGINE:
        if c[C_FDUR] > 0:
            return 1.0, 1.0, max(0.0, 1.0 - (t - c[C_ONSET]) / c[C_FDUR])
        return 1.0, 1.0, 0.0
    loss = _ramp(t, c[C_ONSET], c[C_MAG], c[C_RATE])
    if ft == F_THRUST:
        return 1.0 - loss, 1.0, 1.0
    return 1.0 - loss, 1.0 - 0.6 * loss, 1.0


@jit
def _pitot_line(c, t: float) -> tuple[float, float]:
    if c[C_FTYPE] != F_CLOG or t < c[C_ONSET]:
        return 1.0, 0.0
    frac = max(0.0, 1.0 - (t - c[C_ONSET]) / c[C_CLOG_CLOSE])
    leak = 1.0 / c[C_LEAK_TC] if c[C_LEAK_TC] > 0 else 0.0
    return frac, leak


@jit
def _pitot_additive(c, t: float, reading: float, fault_u, j: int) -> tuple[float, int]:
    """(faulty reading, next index into the fault generator's uniforms)."""
    ft = c[C_FTYPE]
    if ft == F_STEP:
        return reading + (c[C_MAG] if t >= c[C_ONSET] else 0.0), j
    if ft == F_RAMP:
        return reading + _ramp(t, c[C_ONSET], c[C_MAG], c[C_RATE]), j
    if ft == F_ICING:
        return reading + _icing(t, c[C_ONSET], c[C_MAG], c[C_RATE], c[C_FDUR],
                                c[C_RECOVERY]), j
    if ft == F_SPIKES and _fault_active(c, t):
        u = fault_u[j]
        j += 1
        if u < c[C_PROB]:
            if u < 0.5 * c[C_PROB]:
                return 0.0, j
            u2 = fault_u[j]
            j += 1
            return reading + (c[C_MAG] if u2 < 0.5 else -c[C_MAG]), j
    return reading, j


@jit
def _fault_gps(c, t: float, v_gps: float, psi_gps: float) -> tuple[float, float]:
    ft = c[C_FTYPE]
    if ft == F_GPS_BIAS:
        return max(v_gps + _ramp(t, c[C_ONSET], c[C_MAG], c[C_RATE]), 0.0), psi_gps
    if ft == F_GPS_COURSE:
        return v_gps, psi_gps + _ramp(t, c[C_ONSET], c[C_MAG], c[C_RATE])
    return v_gps, psi_gps


# ---------------------------------------------------------------------------- wind.py
@jit
def _mean_wind(c, h: float) -> tuple[float, float, float, float]:
    if c[C_WIND_EXP] > 0.0:
        hh = max(h, 1.0)
        ratio = hh / c[C_WIND_REF]
        w = c[C_WIND_SPEED] * ratio ** c[C_WIND_EXP]
        dw = c[C_WIND_EXP] * w / hh
    else:
        w, dw = c[C_WIND_SPEED], 0.0
    co, si = math.cos(c[C_WIND_DIR]), math.sin(c[C_WIND_DIR])
    return (w * co, w * si, dw * co, dw * si)


# ---------------------------------------------------------------------------- autopilot.py
@jit
def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@jit
def _course(c, north: float, east: float, an: float, ae: float, qn: float,
            qe: float) -> float:
    chi_leg = math.atan2(qe, qn)
    e_y = -qe * (north - an) + qn * (east - ae)
    return chi_leg - c[C_CHI_INF] * (2.0 / math.pi) * math.atan(c[C_K_PATH] * e_y)


@jit
def _leg(c, wp: int) -> tuple[float, float, float, float, float]:
    """(a_n, a_e, leg_n, leg_e, leg_len) of the leg that ends at waypoint ``wp``."""
    ia = (wp - 1) % 4
    an, ae = c[C_WPS + 2 * ia], c[C_WPS + 2 * ia + 1]
    leg_n, leg_e = c[C_WPS + 2 * wp] - an, c[C_WPS + 2 * wp + 1] - ae
    return an, ae, leg_n, leg_e, py_hypot(leg_n, leg_e)


@jit
def _guidance(c, wp: int, north: float, east: float) -> tuple[float, int]:
    """(chi_d, waypoint index) as Autopilot.guidance."""
    an, ae, leg_n, leg_e, leg_len = _leg(c, wp)
    qn, qe = leg_n / leg_len, leg_e / leg_len
    along = (north - an) * qn + (east - ae) * qe
    if along >= leg_len - c[C_TURN_RADIUS]:
        wp = (wp + 1) % 4
        an, ae, leg_n, leg_e, leg_len = _leg(c, wp)
        return _course(c, north, east, an, ae, leg_n / leg_len, leg_e / leg_len), wp
    return _course(c, north, east, an, ae, qn, qe), wp


@jit
def _command(c, ap, v_pitot: float, h_p: float, v_gps: float, psi_gps: float, north: float,
             east: float, speed_hold: bool) -> tuple[float, float, float, float]:
    """Autopilot.command; ``ap`` = [waypoint index, integral, v_filt] is updated."""
    chi_d, wp = _guidance(c, int(ap[0]), north, east)
    ap[0] = wp
    turn_rate = c[C_K_COURSE] * _wrap_pi(chi_d - psi_gps)
    phi_c = math.atan(turn_rate * max(v_gps, 10.0) / c[C_G])
    phi_c = min(max(phi_c, -c[C_BANK_MAX]), c[C_BANK_MAX])
    gamma_c = min(max(c[C_K_ALT] * (c[C_H_CMD] - h_p), -c[C_GAMMA_MAX]), c[C_GAMMA_MAX])
    if c[C_SPEED_FILTER] > 0.0:
        ap[2] += (v_pitot - ap[2]) * (1.0 - math.exp(-c[C_TS] / c[C_SPEED_FILTER]))
    else:
        ap[2] = v_pitot
    if speed_hold:
        err = c[C_V_CMD] - ap[2]
        base = c[C_TRIM_THR] + c[C_SPEED_KP] * err
        new_int = ap[1] + c[C_SPEED_KI] * err * c[C_TS]
        thr = base + new_int
        if (thr < 1.0 or err < 0.0) and (thr > 0.0 or err > 0.0):
            ap[1] = new_int
        thr = min(max(base + ap[1], 0.0), 1.0)
        v_sched = max(ap[2], c[C_SCHED_V_MIN])
    else:
        thr = c[C_FAILSAFE_THR]
        v_sched = c[C_V_DESIGN]
    sched = (c[C_V_DESIGN] / v_sched) ** c[C_TWO]
    return gamma_c, phi_c, thr, sched


# ---------------------------------------------------------------------------- sensors.py
@jit
def _pneumatic(p: float, p_t: float, p_s: float, k_in: float, k_leak: float,
               dt: float) -> float:
    k = k_in + k_leak
    if k <= 0.0:
        return p
    p_eq = (k_in * p_t + k_leak * p_s) / k
    return p_eq + (p - p_eq) * math.exp(-k * dt)


@jit
def _gps(c, st, buf, v_n: float, v_e: float, pos_n: float, pos_e: float,
         row) -> tuple[float, float, float, float, bool]:
    """Sensors.gps; ``st`` = [count appended, outage_left, sample_index, hold 0..3]."""
    depth = buf.shape[0]  # gps_delay + 1
    count = int(st[0])
    slot = count % depth
    buf[slot, 0], buf[slot, 1], buf[slot, 2], buf[slot, 3] = v_n, v_e, pos_n, pos_e
    count += 1
    st[0] = count
    if st[1] > 0:
        st[1] -= 1
    elif c[C_OUTAGE_RATE] > 0.0 and \
            row[sens.N_OUTAGE] < c[C_OUTAGE_RATE] * c[C_TS] / 3600.0:
        st[1] = max(1, round(c[C_OUTAGE_S] / c[C_TS]))
    valid = st[1] == 0
    if valid and int(st[2]) % int(c[C_GPS_EVERY]) == 0:
        oldest = max(0, count - depth) % depth
        dn = buf[oldest, 0] + c[C_GPS_NOISE] * row[sens.N_GPS_N]
        de = buf[oldest, 1] + c[C_GPS_NOISE] * row[sens.N_GPS_E]
        st[3] = py_hypot(dn, de)
        st[4] = math.atan2(de, dn) % (2.0 * math.pi)
        st[5] = buf[oldest, 2] + c[C_GPS_POS] * row[sens.N_POS_N]
        st[6] = buf[oldest, 3] + c[C_GPS_POS] * row[sens.N_POS_E]
    return st[3], st[4], st[5], st[6], valid


# ---------------------------------------------------------------------------- envelope.py
@jit
def _loss_of_control(c, v_air: float, alpha: float, phi: float, gamma: float, h: float,
                     roll_rms: float) -> int:
    """Code of envelope.loss_of_control's reason (index in REASONS), 0 inside."""
    if not (math.isfinite(v_air) and math.isfinite(alpha) and math.isfinite(phi)
            and math.isfinite(gamma) and math.isfinite(h)):
        return 1
    if h <= c[C_H_MIN]:
        return 2
    if alpha >= c[C_ALPHA_STALL] or v_air <= c[C_V_MIN]:
        return 3
    if v_air >= c[C_V_MAX]:
        return 4
    if abs(phi) >= c[C_ENV_BANK]:
        return 5
    if abs(gamma) >= c[C_ENV_GAMMA]:
        return 6
    if roll_rms >= c[C_ROLL_RMS_MAX]:
        return 7
    return 0


# ---------------------------------------------------------------------------- one sample
@jit
def _measure(c, out, n: int, t: float, y, u, a, thr_cmd: float, speed_hold: bool, row,
             pit, gst, buf, fault_u, j: int) -> int:
    """AircraftSim._measure into column ``n`` of ``out``; returns the next fault draw index.

    ``pit`` = [p_ts, p_ts_faulty, roll mean square, gps north, gps east] is updated.
    """
    h = y[dyn.X_H]
    rho = u[dyn.U_RHO]
    p_s = _pressure(c, h)
    vrel, alpha_t, beta = a[dyn.A_VREL], a[dyn.A_ALPHA_T], a[dyn.A_BETA]
    u_body = vrel * math.cos(alpha_t) * math.cos(beta)  # (6)
    k_in, leak = _pitot_line(c, t)
    # Sensors.pitot_noise, Sensors.pitot
    lam = c[C_FLOW_LAMBDA]
    scale = math.exp(lam * row[sens.N_FLOW_SCALE] - lam * lam)
    e = c[C_PITOT_NOISE] * row[sens.N_PITOT] + c[C_FLOW_NOISE] * scale * row[sens.N_FLOW]
    p_t = p_s + 0.5 * rho * u_body * abs(u_body)
    k0 = 1.0 / c[C_PITOT_LAG]
    pit[0] = _pneumatic(pit[0], p_t, p_s, k0, 0.0, c[C_TS])
    pit[1] = _pneumatic(pit[1], p_t, p_s, k0 * k_in, leak, c[C_TS])
    rho_adc = _density_at_pressure(c, p_s)
    healthy = c[C_PITOT_SCALE] * math.sqrt(2.0 * max(pit[0] - p_s, 0.0) / rho_adc) + e
    lined = c[C_PITOT_SCALE] * math.sqrt(2.0 * max(pit[1] - p_s, 0.0) / rho_adc) + e
    healthy = _quantise(healthy, c[C_PITOT_Q])
    lined = _quantise(lined, c[C_PITOT_Q])
    v_pitot, j = _pitot_additive(c, t, lined, fault_u, j)
    # ground velocity: air-relative velocity plus the mean wind
    v, gam, psi, phi = y[dyn.X_V], y[dyn.X_GAM], y[dyn.X_PSI], y[dyn.X_PHI]
    wn = u[dyn.U_WN] + u[dyn.U_DWN_DH] * (h - u[dyn.U_H0])
    we = u[dyn.U_WE] + u[dyn.U_DWE_DH] * (h - u[dyn.U_H0])
    cg, sg, cp, spsi = math.cos(gam), math.sin(gam), math.cos(psi), math.sin(psi)
    v_n, v_e = v * cg * cp + wn, v * cg * spsi + we
    v_gps, psi_gps, gps_n, gps_e, gps_valid = _gps(c, gst, buf, v_n, v_e, y[dyn.X_N],
                                                   y[dyn.X_E], row)
    v_gps, psi_gps = _fault_gps(c, t, v_gps, psi_gps)
    pit[3], pit[4] = gps_n, gps_e
    gst[2] += 1  # sample_index
    alpha_b = a[dyn.A_ALPHA_B]
    theta_true = gam + alpha_b * math.cos(phi)
    theta = theta_true + c[C_THETA_BIAS] + c[C_THETA_NOISE] * row[sens.N_THETA]
    n_prop = y[dyn.X_NPROP] + c[C_NPROP_NOISE] * row[sens.N_NPROP]
    h_p = _quantise(_pressure_altitude(c, p_s) + c[C_HP_BIAS] + c[C_HP_NOISE]
                    * row[sens.N_HP], c[C_HP_Q])
    g = c[C_G]
    n_z = a[dyn.A_FUP] / (a[dyn.A_MASS] * g)
    q_meas = 0.5 * rho_adc * max(v_pitot, 15.0) ** c[C_TWO]  # density_at_pressure(p_s)
    alpha_hat = c[C_ALPHA_0] + n_z * c[C_MASS_NOM] * g / (q_meas * c[C_WING_AREA]
                                                          * c[C_CL_ALPHA])
    alpha_hat = min(max(alpha_hat + c[C_ALPHA_NOISE] * row[sens.N_ALPHA], -0.5), 0.5)
    wx, wy, wz = a[dyn.A_WX], a[dyn.A_WY], a[dyn.A_WZ]
    w_n = wn + wx * cg * cp - wy * spsi + wz * sg * cp
    w_e = we + wx * cg * spsi + wy * cp + wz * sg * spsi
    ft = c[C_FTYPE]
    if ft == F_GPS_BIAS or ft == F_GPS_COURSE:
        fault_value = _ramp(t, c[C_ONSET], c[C_MAG], c[C_RATE])
    elif ft == F_THRUST or ft == F_PROP or ft == F_ENGINE:
        kt, kq, eng = _propulsion(c, t)
        fault_value = 1.0 - (eng if ft == F_ENGINE else kt)
    else:
        fault_value = v_pitot - healthy
    pit[2] += (y[dyn.X_P] * y[dyn.X_P] - pit[2]) * c[C_ROLL_ALPHA]  # RollMonitor.update
    o = out
    o[O_TIME, n] = t
    o[O_V_PITOT, n] = v_pitot
    o[O_V_GPS, n] = v_gps
    o[O_PSI_GPS, n] = psi_gps
    o[O_THETA, n] = theta
    o[O_N_PROP, n] = n_prop
    o[O_ALPHA, n] = alpha_hat
    o[O_H_P, n] = h_p
    o[O_GPS_VALID, n] = 1.0 if gps_valid else 0.0
    o[O_THROTTLE, n] = thr_cmd
    o[O_V_AIR, n] = vrel
    o[O_WS_TRUE, n] = py_hypot(w_n, w_e)
    o[O_WD_TRUE, n] = math.atan2(w_e, w_n) % (2.0 * math.pi)
    o[O_F_ACTIVE, n] = 1.0 if _fault_active(c, t) else 0.0
    o[O_F_VALUE, n] = fault_value
    o[O_V_HEALTHY, n] = healthy
    o[O_WS_MEAN, n] = py_hypot(wn, we)
    o[O_WD_MEAN, n] = math.atan2(we, wn) % (2.0 * math.pi)
    o[O_NORTH, n] = y[dyn.X_N]
    o[O_EAST, n] = y[dyn.X_E]
    o[O_ALT, n] = h
    o[O_V_MEAN_AIR, n] = v
    o[O_GAMMA, n] = gam
    o[O_HEADING, n] = psi % (2.0 * math.pi)
    o[O_BANK, n] = phi
    o[O_ALPHA_T, n] = alpha_t
    o[O_BETA, n] = beta
    o[O_THETA_T, n] = theta_true
    o[O_N_PROP_T, n] = y[dyn.X_NPROP]
    o[O_THRUST, n] = a[dyn.A_THRUST]
    o[O_DRAG, n] = a[dyn.A_DRAG]
    o[O_J, n] = a[dyn.A_J]
    o[O_MASS, n] = a[dyn.A_MASS]
    o[O_V_GROUND, n] = py_hypot(v_n, v_e)
    o[O_COURSE, n] = math.atan2(v_e, v_n) % (2 * math.pi)
    o[O_THR_EFF, n] = y[dyn.X_THR]
    o[O_MODE, n] = 1.0 if speed_hold else 0.0
    o[O_ROLL_RATE, n] = y[dyn.X_P]
    o[O_ROLL_RMS, n] = math.sqrt(pit[2])
    return j


@jit
def _inputs(c, y, t: float, gam_c: float, phi_c: float, thr_c: float, sched: float):
    """AircraftSim._inputs: the 13 inputs held over the next sample."""
    kt, kq, eng = _propulsion(c, t)
    h = y[dyn.X_H]
    wn, we, dwn, dwe = _mean_wind(c, h)
    return (gam_c, phi_c, thr_c, sched, kt, kq, eng, _density(c, h), wn, we, dwn, dwe, h)


# ---------------------------------------------------------------------------- the loop
def _flight_loop(c, p, y, n_steps, enable, tu, tv, tw, gn, ge, gd, noise, fault_u, ap,
                 out):
    """The step loop of simulate_flight; returns (samples, reason code, time of loss).

    ``ap`` = [waypoint, integral, v_filt] of the autopilot after ``start_leg``; ``out`` has
    one column per sample (rows ``OUT_KEYS``), ``noise`` one row per sample.
    """
    nsub = int(c[C_NSUB])
    dt = c[C_DT]
    ts = c[C_TS]
    pit = np.zeros(5)
    pit[0] = c[C_P_T0]
    pit[1] = c[C_P_T0]
    gst = np.zeros(7)  # count, outage_left, sample_index, hold (speed, course, n, e)
    buf = np.zeros((int(c[C_GPS_DELAY]) + 1, 4))
    gam_c, phi_c, thr_c, sched = 0.0, 0.0, c[C_TRIM_THR], 1.0
    speed_hold = True
    t = 0.0
    u = _inputs(c, y, t, gam_c, phi_c, thr_c, sched)
    a = aero(y, u, p, tu[0], tv[0], tw[0], gn[0], ge[0], gd[0])  # noqa: F821 (bound)
    j = _measure(c, out, 0, t, y, u, a, thr_c, speed_hold, noise[0], pit, gst, buf,
                 fault_u, 0)
    n = 1
    reason = _loss_of_control(c, a[dyn.A_VREL], a[dyn.A_ALPHA_T], y[dyn.X_PHI],
                              y[dyn.X_GAM], y[dyn.X_H], out[O_ROLL_RMS, 0])
    lost_t = t if reason else math.nan
    done = reason != 0
    for i in range(n_steps):
        if done:
            break
        speed_hold = enable[i]
        gam_c, phi_c, thr_c, sched = _command(
            c, ap, out[O_V_PITOT, n - 1], out[O_H_P, n - 1], out[O_V_GPS, n - 1],
            out[O_PSI_GPS, n - 1], pit[3], pit[4], speed_hold)
        u = _inputs(c, y, t, gam_c, phi_c, thr_c, sched)
        y_new = advance(y, u, p, tu, tv, tw, gn, ge, gd, i * nsub, nsub, dt)  # noqa: F821
        t = (i + 1) * ts
        finite = True
        for v in y_new:
            finite = finite and math.isfinite(v)
        if not finite:
            reason, lost_t = R_NONFINITE, t
            break
        y = y_new
        k = (i + 1) * nsub - 1
        a = aero(y, u, p, tu[k], tv[k], tw[k], gn[k], ge[k], gd[k])  # noqa: F821
        j = _measure(c, out, n, t, y, u, a, thr_c, speed_hold, noise[n], pit, gst, buf,
                     fault_u, j)
        reason = _loss_of_control(c, a[dyn.A_VREL], a[dyn.A_ALPHA_T], y[dyn.X_PHI],
                                  y[dyn.X_GAM], y[dyn.X_H], out[O_ROLL_RMS, n])
        if reason == R_NONFINITE:  # simulate_flight drops a non-finite sample
            lost_t = t
            break
        n += 1
        if reason:
            lost_t = t
            done = True
        elif t >= c[C_DURATION] - 1e-9:
            done = True
    return n, reason, lost_t


#: the step-able state array of :func:`_one_step`: autopilot [wp, integral, v_filt], pitot
#: line etc. [p_ts, p_ts_faulty, roll mean square, gps north, gps east], GPS [count,
#: outage_left, sample_index, hold speed, course, north, east]
S_AP, S_PIT, S_GPS, N_S = 0, 3, 8, 15


def _first_sample(c, p, y, dist, row, fault_u, st, buf, out):
    """AircraftSim's initial sample (t = 0) into ``out[:, 1]``; returns (fault draws used,
    reason code). ``dist`` = the (6, n) disturbances of the first block."""
    u = _inputs(c, y, 0.0, 0.0, 0.0, c[C_TRIM_THR], 1.0)
    a = aero(y, u, p, dist[0, 0], dist[1, 0], dist[2, 0], dist[3, 0], dist[4, 0],  # noqa: F821
             dist[5, 0])
    j = _measure(c, out, 1, 0.0, y, u, a, c[C_TRIM_THR], True, row, st[S_PIT:S_GPS],
                 st[S_GPS:N_S], buf, fault_u, 0)
    return j, _loss_of_control(c, a[dyn.A_VREL], a[dyn.A_ALPHA_T], y[dyn.X_PHI],
                               y[dyn.X_GAM], y[dyn.X_H], out[O_ROLL_RMS, 1])


def _one_step(c, p, y, i, speed_hold, dist, k0, noise, row, fault_u, j, st, buf, out):
    """Step ``i`` of :func:`_flight_loop` (sample i -> i + 1) on its own.

    ``out[:, 1]`` (the previous sample) moves to ``out[:, 0]`` and the new sample is
    written to ``out[:, 1]``; ``dist`` (6, n) is the current block of disturbances, from
    column ``k0`` on; ``noise[row]`` the sensor noise of the sample; ``st`` the state array
    (S_*). Returns (new state, fault draws used, reason code); on a non-finite state the
    state is the old one and nothing is measured (as AircraftSim.step).
    """
    for r in range(out.shape[0]):
        out[r, 0] = out[r, 1]
    nsub = int(c[C_NSUB])
    ts = c[C_TS]
    pit = st[S_PIT:S_GPS]
    gam_c, phi_c, thr_c, sched = _command(
        c, st[S_AP:S_PIT], out[O_V_PITOT, 0], out[O_H_P, 0], out[O_V_GPS, 0],
        out[O_PSI_GPS, 0], pit[3], pit[4], speed_hold)
    u = _inputs(c, y, i * ts, gam_c, phi_c, thr_c, sched)
    y_new = advance(y, u, p, dist[0], dist[1], dist[2], dist[3], dist[4],  # noqa: F821
                    dist[5], k0, nsub, c[C_DT])
    finite = True
    for v in y_new:
        finite = finite and math.isfinite(v)
    if not finite:
        return y, j, R_NONFINITE
    k = k0 + nsub - 1
    a = aero(y_new, u, p, dist[0, k], dist[1, k], dist[2, k], dist[3, k],  # noqa: F821
             dist[4, k], dist[5, k])
    j = _measure(c, out, 1, (i + 1) * ts, y_new, u, a, thr_c, speed_hold, noise[row], pit,
                 st[S_GPS:N_S], buf, fault_u, j)
    return y_new, j, _loss_of_control(c, a[dyn.A_VREL], a[dyn.A_ALPHA_T], y_new[dyn.X_PHI],
                                      y_new[dyn.X_GAM], y_new[dyn.X_H], out[O_ROLL_RMS, 1])


def keyed_jit(func: Any, modules: tuple[types.ModuleType, ...], **names: Any) -> Any:
    """``func`` compiled by numba and cached on disk under a name hashing ``modules``' source.

    numba's cache only watches the file of the function itself; naming the entry after the
    source of the modules whose code or constants it compiles in makes an edit there
    recompile it. ``names``: globals to bind (compiled helpers).
    """
    digest = hashlib.sha1(b"".join(Path(m.__file__).read_bytes()
                                   for m in modules)).hexdigest()[:12]
    glb = dict(func.__globals__)
    glb.update(names)
    name = f"{func.__name__}_{digest}"
    new = types.FunctionType(func.__code__, glb, name)
    new.__module__ = func.__module__
    new.__qualname__ = name
    return numba.njit(cache=True, fastmath=False)(new)


_compiled: dict[str, Any] = {}


def compiled(name: str = "_flight_loop") -> Any:
    """The compiled ``_flight_loop`` (or ``_first_sample``, ``_one_step``), bound to the
    numba dynamics and cached on disk, keyed on dynamics.py, sensors.py and backend.py."""
    if name not in _compiled:
        advance, aero = backends.functions("numba")
        _compiled[name] = keyed_jit(globals()[name], (dyn, sens, backends), advance=advance,
                                    aero=aero)
    return _compiled[name]


def compiled_loop() -> Any:
    """The compiled whole-flight loop (see :func:`compiled`)."""
    return compiled("_flight_loop")


# ---------------------------------------------------------------------------- feeding it
def config_array(sim: Any) -> np.ndarray:
    """The ``cfg`` array of a set-up :class:`~airspeed_fdi.plant.flight.AircraftSim`."""
    sc = sim.scenario
    af, ctl, sp, env = (sc.aircraft.airframe, sc.aircraft.control, sc.aircraft.sensors,
                        sc.aircraft.envelope)
    ap, wind, fs = sc.autopilot, sc.wind, sc.fault
    pilot, sensors, faults = sim.autopilot, sim.sensors, sim.faults
    values = {
        "sample_time": sim.sample_time, "dt": sim.dt, "nsub": sim.nsub,
        "duration": sc.flight.duration_s, "g": sim.g, "two": 2.0,
        "rho0": isa.RHO0, "lapse": isa.LAPSE, "t0": isa.T0, "exp_rho": isa.EXP_RHO,
        "exp_p": isa.EXP_P, "p0": isa.P0, "atm_t0": atmosphere.T0_K,
        "atm_lapse": atmosphere.LAPSE_K_M, "atm_p0": atmosphere.P0_PA,
        "atm_exp": atmosphere._EXP,
        "mass_nominal": sim.mass_nominal, "alpha_0": af.alpha_0, "wing_area": af.wing_area,
        "cl_alpha": af.cl_alpha, "alpha_stall": af.alpha_stall,
        "airspeed_cmd": ap.airspeed_cmd, "altitude_cmd": ap.altitude_cmd,
        "bank_max": ctl.bank_max, "gamma_max": ctl.gamma_max, "k_course": ctl.k_course,
        "k_path": ctl.k_path, "chi_inf": ctl.chi_inf, "k_altitude": ctl.k_altitude,
        "speed_kp": ctl.speed_kp, "speed_ki": ctl.speed_ki,
        "speed_filter_s": ctl.speed_filter_s, "schedule_v_min": ctl.schedule_v_min,
        "trim_throttle": pilot.trim_throttle, "failsafe_throttle": pilot.failsafe_throttle,
        "v_design": pilot.v_design, "turn_radius": pilot.turn_radius, "wp0": pilot.wp,
        "wind_speed": wind.speed, "wind_dir": wind.direction,
        "wind_ref_alt": wind.reference_altitude, "wind_exponent": wind.profile_exponent,
        "pitot_noise": sp.pitot_noise, "pitot_flow_noise": sp.pitot_flow_noise,
        "pitot_flow_lambda": sp.pitot_flow_intermittency, "pitot_lag_s": sp.pitot_lag_s,
        "pitot_quantum": sp.pitot_quantum, "pitot_scale": sp.pitot_scale,
        "gps_noise": sp.gps_noise, "gps_position_noise": sp.gps_position_noise,
        "gps_outage_per_hour": sp.gps_outage_per_hour, "gps_outage_s": sp.gps_outage_s,
        "theta_noise": sp.theta_noise, "n_prop_noise": sp.n_prop_noise,
        "h_p_noise": sp.h_p_noise, "h_p_quantum": sp.h_p_quantum,
        "alpha_noise": sp.alpha_noise, "theta_bias": sensors.theta_bias,
        "h_p_bias": sensors.h_p_bias, "p_t0": sensors.p_ts,
        "gps_every": sensors.gps_every, "gps_delay": sensors.gps_delay,
        "fault_type": FAULT_TYPES.index(fs.type), "onset": fs.onset_s,
        "magnitude": fs.magnitude, "rate": fs.rate, "fault_duration": fs.duration_s,
        "recovery": fs.recovery_s, "leak_tc": fs.time_constant_s,
        "probability": fs.probability, "fault_end": faults.end,
        "clog_close": faults.clog_close_s,
        "v_max": env.v_max, "v_min": env.v_min, "env_bank_max": env.bank_max,
        "env_gamma_max": env.gamma_max, "h_min": env.h_min,
        "roll_rms_max": env.roll_rate_rms_max, "roll_alpha": sim.roll_monitor.alpha,
    }
    for i, (wn, we) in enumerate(pilot.waypoints):
        values[f"wp_n{i}"], values[f"wp_e{i}"] = wn, we
    assert set(values) == set(CFG_KEYS), set(CFG_KEYS) ^ set(values)
    return np.array([float(values[k]) for k in CFG_KEYS])


def disturbances(sim: Any, n_steps: int) -> tuple[np.ndarray, ...]:
    """Turbulence and gusts of the whole flight, drawn block by block as the step loop does."""
    return disturbances_with_envelope(sim, n_steps)[0]


def disturbances_with_envelope(sim: Any, n_steps: int
                               ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """(:func:`disturbances`, the patch envelope at the same internal steps)."""
    from airspeed_fdi.plant.flight import BLOCK_SAMPLES

    n_block = BLOCK_SAMPLES * sim.nsub
    n_blocks = max(1, -(-n_steps // BLOCK_SAMPLES))
    dist = np.empty((6, n_blocks * n_block))
    env = np.empty(n_blocks * n_block)
    gusts = sim.gusts
    for b in range(n_blocks):
        part = dist[:, b * n_block:(b + 1) * n_block]
        part[0], part[1], part[2], env[b * n_block:(b + 1) * n_block] = \
            sim.turbulence.block_with_envelope(n_block)
        t = (b * n_block + np.arange(n_block)) * sim.dt
        # gusts that cannot touch this block add nothing (gust_block skips them too)
        near = gusts[(gusts[:, 0] <= t[-1]) & (gusts[:, 0] + gusts[:, 1] >= t[0])]
        part[3], part[4], part[5] = gust_block(near, t)
    return tuple(dist), env


def sensor_noise(sim: Any, n_rows: int) -> np.ndarray:
    """(rows, N_ROWS) sensor noise drawn in Sensors._next_noise's blocks."""
    s = sim.sensors
    blocks = []
    for _ in range(max(1, -(-n_rows // sens.BLOCK_SAMPLES))):
        block = s.rng.standard_normal((sens.N_ROWS, sens.BLOCK_SAMPLES))
        block[sens.N_OUTAGE] = s.rng.random(sens.BLOCK_SAMPLES)
        blocks.append(block.T)
    return np.ascontiguousarray(np.concatenate(blocks))


def fault_uniforms(sim: Any, n_steps: int) -> np.ndarray:
    """The uniforms the spike fault draws (at most two per active sample), in order."""
    f = sim.faults
    if f.type != "pitot_spikes":
        return np.zeros(1)
    t = np.arange(n_steps + 1) * sim.sample_time
    n_active = int(np.count_nonzero((f.spec.onset_s <= t) & (t < f.end)))
    return f.rng.random(2 * n_active + 1)


def run_compiled(sim: Any, n_steps: int, enable: np.ndarray
                 ) -> tuple[np.ndarray, int, str | None, float | None,
                            tuple[np.ndarray, ...]]:
    """Run a freshly set-up sim's whole flight: (out[key, sample], samples, reason, time,
    (u_g, v_g, w_g, patch envelope) per internal step)."""
    loop = compiled_loop()
    dist, env = disturbances_with_envelope(sim, n_steps)
    noise = sensor_noise(sim, n_steps + 1)
    fault_u = fault_uniforms(sim, n_steps)
    cfg = config_array(sim)
    ap = np.array([float(sim.autopilot.wp), sim.autopilot.integral, sim.autopilot.v_filt])
    out = np.empty((len(OUT_KEYS), n_steps + 1))
    n, code, lost_t = loop(cfg, sim.params, sim.y, n_steps,
                           np.ascontiguousarray(enable, dtype=np.bool_), *dist, noise,
                           fault_u, ap, out)
    reason = REASONS[code] if code else None
    return (out, int(n), reason, (float(lost_t) if code else None),
            (dist[0], dist[1], dist[2], env))
