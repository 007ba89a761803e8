"""Run both autopilot baselines over one flight's telemetry.

:func:`run_baselines` runs the whole flight in one compiled loop
(:mod:`airspeed_fdi.campaign.baselines.kernel`) when numba is installed;
:func:`run_baselines_reference` calls the estimator and check classes sample by sample and
is the tested reference (equal to 1e-9 relative, flags exactly).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from airspeed_fdi.campaign.baselines.ardupilot import ArduPilotHealth, ArduPilotParams
from airspeed_fdi.campaign.baselines.px4 import PX4Params, PX4Validator
from airspeed_fdi.campaign.baselines.wind import NEWindEstimator

BASELINES = ("px4", "ardupilot")


def _wind_estimators() -> tuple[NEWindEstimator, NEWindEstimator]:
    # PX4: its own wind estimator (ASPD_WIND_NSD 0.1, ASPD_SCALE_NSD 1e-4, ASPD_TAS_NOISE 1.4,
    # ASPD_TAS_GATE 3); ArduPilot: EKF3 wind (EK3_WIND_P_NSE 0.2, EK3_EAS_M_NSE 1.4,
    # EK3_EAS_I_GATE 400 = 4 SD), no scale state.
    px4_wind = NEWindEstimator(wind_nsd=0.1, scale_nsd=1e-4, tas_noise=1.4, gate=3.0)
    ap_wind = NEWindEstimator(wind_nsd=0.2, tas_noise=1.4, gate=4.0, estimate_scale=False)
    return px4_wind, ap_wind


def run_baselines(telemetry: Mapping[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Failure flags and scores of the PX4 and ArduPilot checks, one value per sample.

    ``telemetry`` needs ``v_pitot`` [m/s], ``v_gps`` [m/s], ``psi_gps`` [rad] and optionally
    ``gps_valid``; ``dt`` [s] is the sample time. Returns ``{px4_failed, px4_score,
    px4_innov, ardupilot_failed, ardupilot_score}``; scores reach 1 where the check trips
    (see each class's ``score``).
    """
    try:
        from airspeed_fdi.campaign.baselines import kernel
    except ImportError:  # numba not installed
        return run_baselines_reference(telemetry, dt)
    v_pitot = np.ascontiguousarray(telemetry["v_pitot"], dtype=float)
    valid = telemetry.get("gps_valid")
    valid = np.ones(len(v_pitot), bool) if valid is None else valid
    return kernel.run_compiled(v_pitot, np.ascontiguousarray(telemetry["v_gps"], dtype=float),
                               np.ascontiguousarray(telemetry["psi_gps"], dtype=float),
                               np.ascontiguousarray(valid, dtype=bool), dt,
                               *_wind_estimators(), PX4Params(), ArduPilotParams())


def run_baselines_reference(telemetry: Mapping[str, np.ndarray], dt: float,
                            px4_params: PX4Params | None = None,
                            ardupilot_params: ArduPilotParams | None = None
                            ) -> dict[str, np.ndarray]:
    """:func:`run_baselines` with the estimator and check classes called per sample
    (``px4_params``/``ardupilot_params``: the checks' parameters, defaults if None)."""
    px4_wind, ap_wind = _wind_estimators()
    px4, ap = PX4Validator(px4_params), ArduPilotHealth(ardupilot_params)
    v_pitot = np.asarray(telemetry["v_pitot"], dtype=float).tolist()
    v_gps = np.asarray(telemetry["v_gps"], dtype=float).tolist()
    psi = np.asarray(telemetry["psi_gps"], dtype=float).tolist()
    valid = np.asarray(telemetry.get("gps_valid", np.ones(len(v_pitot), bool)), bool).tolist()
    n = len(v_pitot)
    out = {name: np.zeros(n) for name in ("px4_score", "px4_innov", "ardupilot_score")}
    px4_failed = np.zeros(n, dtype=bool)
    ap_failed = np.zeros(n, dtype=bool)
    for i in range(n):
        if valid[i] and math.isfinite(v_pitot[i]) and math.isfinite(v_gps[i]):
            innov = px4_wind.update(v_pitot[i], v_gps[i], psi[i], dt)
            px4_failed[i] = px4.update(innov, dt)
            ap_wind.update(v_pitot[i], v_gps[i], psi[i], dt)
            ap_failed[i] = ap.update(ap_wind.innov, ap_wind.innov_var, dt)
            out["px4_innov"][i] = innov
        else:
            px4_failed[i], ap_failed[i] = px4.failed, ap.disabled
        out["px4_score"][i] = px4.score
        out["ardupilot_score"][i] = ap.score
    out["px4_failed"] = px4_failed
    out["ardupilot_failed"] = ap_failed
    return out
