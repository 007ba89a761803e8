"""Run both autopilot baselines over one flight's telemetry."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from airspeed_fdi.campaign.baselines.ardupilot import ArduPilotHealth
from airspeed_fdi.campaign.baselines.px4 import PX4Validator
from airspeed_fdi.campaign.baselines.wind import NEWindEstimator

BASELINES = ("px4", "ardupilot")


def run_baselines(telemetry: Mapping[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Failure flags and scores of the PX4 and ArduPilot checks, one value per sample.

    Returns ``{px4_failed, px4_score, px4_innov, ardupilot_failed, ardupilot_score}``;
    scores reach 1 where the check trips (see each class's ``score``).
    """
    # PX4: its own wind estimator (ASPD_WIND_NSD 0.1, ASPD_SCALE_NSD 1e-4, ASPD_TAS_NOISE 1.4,
    # ASPD_TAS_GATE 3); ArduPilot: EKF3 wind (EK3_WIND_P_NSE 0.2, EK3_EAS_M_NSE 1.4,
    # EK3_EAS_I_GATE 400 = 4 SD), no scale state.
    px4_wind = NEWindEstimator(wind_nsd=0.1, scale_nsd=1e-4, tas_noise=1.4, gate=3.0)
    ap_wind = NEWindEstimator(wind_nsd=0.2, tas_noise=1.4, gate=4.0, estimate_scale=False)
    px4, ap = PX4Validator(), ArduPilotHealth()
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
