"""Both autopilot baselines over a whole flight in one compiled loop (numba).

:func:`run_compiled` is :func:`~airspeed_fdi.campaign.baselines.run.run_baselines_reference`
(the classes :class:`~.wind.NEWindEstimator`, :class:`~.px4.PX4Validator` and
:class:`~.ardupilot.ArduPilotHealth` called sample by sample) without Python per sample.
The code below repeats their arithmetic operation for operation, with CPython's
``math.hypot`` and ``x ** 2`` (= C ``pow(x, 2.0)``) reproduced as in
:mod:`airspeed_fdi.plant.kernel`, so the outputs equal the reference's (tested to 1e-9
relative, flags exactly; in practice bit for bit).

Estimator state ``w`` (one float array per estimator)::

    0..2 x = [w_n, w_e, k],  3..11 P (row-major),  12 initialised,  13 innov,  14 innov_var
"""

from __future__ import annotations

import math

import numba
import numpy as np

from airspeed_fdi.campaign.baselines.ardupilot import ArduPilotParams
from airspeed_fdi.campaign.baselines.px4 import PX4Params
from airspeed_fdi.campaign.baselines.wind import NEWindEstimator
from airspeed_fdi.plant import kernel as plant_kernel
from airspeed_fdi.plant.kernel import keyed_jit, py_hypot

jit = numba.njit(cache=False, fastmath=False)  # compiled into the cached loop

W_X, W_P, W_INIT, W_INNOV, W_VAR = 0, 3, 12, 13, 14
N_W = 15
#: estimator parameters: wind_nsd, scale_nsd, r, gate, estimate_scale, 2.0 (the exponent)
E_WIND_NSD, E_SCALE_NSD, E_R, E_GATE, E_EST_SCALE, E_TWO = range(6)
#: PX4 parameters, then ArduPilot's, in one array
(Q_FS_INNOV, Q_FS_INTEG, Q_T_STOP, Q_T_START, A_GATE, A_PERIOD, A_DECAY, A_GROW, A_DISABLE,
 A_ENABLE, A_REENABLE) = range(11)


def estimator_arrays(est: NEWindEstimator) -> tuple[np.ndarray, np.ndarray]:
    """(state ``w``, parameters) of a freshly built estimator."""
    w = np.zeros(N_W)
    w[W_X:W_X + 3] = est.x
    w[W_P:W_P + 9] = np.array(est.P, dtype=float).ravel()
    w[W_INIT] = float(est.initialised)
    w[W_INNOV], w[W_VAR] = est.innov, est.innov_var
    e = np.array([est.wind_nsd, est.scale_nsd, est.r, est.gate, float(est.estimate_scale),
                  2.0])
    return w, e


def check_arrays(px4: PX4Params, ap: ArduPilotParams) -> np.ndarray:
    """The parameter array of both checks."""
    return np.array([px4.fs_innov_m_s, px4.fs_integ_m, px4.fs_t_stop_s, px4.fs_t_start_s,
                     ap.wind_gate_sd, ap.check_period_s, ap.decay, ap.grow, ap.disable_below,
                     ap.enable_above, float(ap.reenable)])


@jit
def _wind_update(w, e, tas: float, v_gps: float, psi_gps: float, dt: float) -> float:
    """NEWindEstimator.update on the state array ``w``; returns the innovation."""
    vn, ve = v_gps * math.cos(psi_gps), v_gps * math.sin(psi_gps)
    if w[W_INIT] == 0.0:
        w[W_INIT] = 1.0
        speed = py_hypot(vn, ve)
        if speed > 1.0:
            w[0] = vn - tas * vn / speed
            w[1] = ve - tas * ve / speed
    two = e[E_TWO]
    qw = e[E_WIND_NSD] ** two * dt
    w[W_P + 0] += qw
    w[W_P + 4] += qw
    w[W_P + 8] += e[E_SCALE_NSD] ** two * dt
    wn, we, k = w[0], w[1], w[2]
    an, ae = vn - wn, ve - we
    v_air = py_hypot(an, ae)
    if v_air < 1e-3:
        w[W_INNOV], w[W_VAR] = 0.0, e[E_R]
        return 0.0
    h0 = -k * an / v_air
    h1 = -k * ae / v_air
    h2 = v_air if e[E_EST_SCALE] != 0.0 else 0.0
    ph0 = w[W_P + 0] * h0 + w[W_P + 1] * h1 + w[W_P + 2] * h2
    ph1 = w[W_P + 3] * h0 + w[W_P + 4] * h1 + w[W_P + 5] * h2
    ph2 = w[W_P + 6] * h0 + w[W_P + 7] * h1 + w[W_P + 8] * h2
    s = h0 * ph0 + h1 * ph1 + h2 * ph2 + e[E_R]  # S = H P H' + R
    innov = tas - k * v_air
    w[W_INNOV], w[W_VAR] = innov, s
    if innov * innov > e[E_GATE] ** two * s:  # rejected by the innovation gate
        return innov
    g0, g1, g2 = ph0 / s, ph1 / s, ph2 / s  # K = P H' S^-1
    w[0] += g0 * innov
    w[1] += g1 * innov
    w[2] += g2 * innov
    for i in range(3):  # P = P - K H P
        gi = g0 if i == 0 else (g1 if i == 1 else g2)
        w[W_P + 3 * i + 0] -= gi * ph0
        w[W_P + 3 * i + 1] -= gi * ph1
        w[W_P + 3 * i + 2] -= gi * ph2
    return innov


def _baselines_loop(v_pitot, v_gps, psi, valid, dt: float, w_px4, e_px4, w_ap, e_ap, q,
                    px4_score, px4_innov, ap_score, px4_failed, ap_failed) -> None:
    """run_baselines_reference's loop; fills the five output arrays."""
    # PX4Validator state
    time_s = 0.0
    integ = 0.0
    last_pass = 0.0
    failed = False
    good_since = math.nan  # nan = None
    # ArduPilotHealth state
    health = 1.0
    disabled = False
    since = math.inf
    log_disable = math.log(q[A_DISABLE])
    for i in range(v_pitot.shape[0]):
        if valid[i] and math.isfinite(v_pitot[i]) and math.isfinite(v_gps[i]):
            innov = _wind_update(w_px4, e_px4, v_pitot[i], v_gps[i], psi[i], dt)
            # PX4Validator.update
            time_s += dt
            excess = abs(innov) - q[Q_FS_INNOV]
            if not math.isfinite(innov):
                excess = math.inf
            if excess > 0.0:
                integ += dt * excess
            else:
                integ = 0.0
            if integ <= q[Q_FS_INTEG]:
                last_pass = time_s
            if not failed:
                failed = time_s - last_pass > q[Q_T_STOP]
                good_since = math.nan
            elif q[Q_T_START] >= 0.0:
                if integ <= q[Q_FS_INTEG]:
                    if math.isnan(good_since):
                        good_since = time_s
                    if time_s - good_since >= q[Q_T_START]:
                        failed = False
                else:
                    good_since = math.nan
            # ArduPilotHealth.update on the EKF3-like estimator
            _wind_update(w_ap, e_ap, v_pitot[i], v_gps[i], psi[i], dt)
            since += dt
            if not since < q[A_PERIOD] - 1e-9:
                since = 0.0
                gate = q[A_GATE] * (0.7 if disabled else 1.0)
                var = w_ap[W_VAR]
                ratio = abs(w_ap[W_INNOV]) / math.sqrt(var) if var > 0.0 else math.inf
                if not math.isfinite(ratio) or ratio > gate:
                    health = q[A_DECAY] * health
                else:
                    health = q[A_GROW] * health + (1.0 - q[A_GROW])
                if not disabled and health < q[A_DISABLE]:
                    disabled = True
                elif disabled and q[A_REENABLE] != 0.0 and health > q[A_ENABLE]:
                    disabled = False
            px4_innov[i] = innov
        px4_failed[i] = failed
        ap_failed[i] = disabled
        px4_score[i] = integ / q[Q_FS_INTEG]
        ap_score[i] = math.log(max(health, 1e-300)) / log_disable


_loop: list = []


def _compiled_loop():
    """:func:`_baselines_loop` compiled, cached on disk keyed on plant/kernel.py (py_hypot)."""
    if not _loop:
        _loop.append(keyed_jit(_baselines_loop, (plant_kernel,)))
    return _loop[0]


def run_compiled(v_pitot: np.ndarray, v_gps: np.ndarray, psi: np.ndarray, valid: np.ndarray,
                 dt: float, px4_wind: NEWindEstimator, ap_wind: NEWindEstimator,
                 px4: PX4Params, ap: ArduPilotParams) -> dict[str, np.ndarray]:
    """The outputs of run_baselines for float64 signals and a boolean validity flag."""
    n = len(v_pitot)
    w_px4, e_px4 = estimator_arrays(px4_wind)
    w_ap, e_ap = estimator_arrays(ap_wind)
    out = {name: np.zeros(n) for name in ("px4_score", "px4_innov", "ardupilot_score")}
    px4_failed = np.zeros(n, dtype=bool)
    ap_failed = np.zeros(n, dtype=bool)
    _compiled_loop()(v_pitot, v_gps, psi, valid, float(dt), w_px4, e_px4, w_ap, e_ap,
                     check_arrays(px4, ap), out["px4_score"], out["px4_innov"],
                     out["ardupilot_score"], px4_failed, ap_failed)
    out["px4_failed"] = px4_failed
    out["ardupilot_failed"] = ap_failed
    return out
