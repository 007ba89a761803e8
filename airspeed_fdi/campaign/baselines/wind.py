"""A north/east wind estimator fusing true airspeed, as in the autopilots' own checks.

State ``x = [w_n, w_e, k]`` (wind towards north and east [m/s], airspeed scale k, as PX4's
``WindEstimator``; ArduPilot's EKF3 has no scale, ``estimate_scale=False`` freezes k = 1).
Measurement model: ``tas = k * |v_ground - w|`` with the GPS ground velocity
``v_ground = v_gps [cos psi_gps, sin psi_gps]``.  Random-walk process noise on the wind
(spectral density ``wind_nsd`` [m/s^2/sqrt(Hz)]) and on k (``scale_nsd`` [1/s/sqrt(Hz)]).
Samples whose innovation exceeds ``gate`` standard deviations are not fused (the innovation
and its variance are still reported: that is what the health checks look at).
"""

from __future__ import annotations

import math


class NEWindEstimator:
    """Three-state EKF of the wind (north, east) and the airspeed scale.

    Args:
        wind_nsd: wind process noise spectral density [m/s^2/sqrt(Hz)] (PX4 ASPD_WIND_NSD).
        scale_nsd: scale process noise spectral density [1/s/sqrt(Hz)] (PX4 ASPD_SCALE_NSD).
        tas_noise: airspeed measurement noise [m/s] (PX4 ASPD_TAS_NOISE, ArduPilot
            EK3_EAS_M_NSE: both 1.4).
        gate: innovation gate for fusion [SD].
        estimate_scale: False freezes the scale at 1.
    """

    INDEX_W_N, INDEX_W_E, INDEX_SCALE = 0, 1, 2

    def __init__(self, wind_nsd: float = 0.1, scale_nsd: float = 1e-4, tas_noise: float = 1.4,
                 gate: float = 3.0, estimate_scale: bool = True) -> None:
        self.wind_nsd = float(wind_nsd)
        self.scale_nsd = float(scale_nsd) if estimate_scale else 0.0
        self.r = float(tas_noise) ** 2
        self.gate = float(gate)
        self.estimate_scale = bool(estimate_scale)
        self.x = [0.0, 0.0, 1.0]
        self.P = [[25.0, 0.0, 0.0], [0.0, 25.0, 0.0],
                  [0.0, 0.0, 1e-4 if estimate_scale else 0.0]]
        self.initialised = False
        self.innov = 0.0  #: last airspeed innovation (measured - predicted) [m/s]
        self.innov_var = self.r  #: its variance S = H P H' + R [m^2/s^2]

    def update(self, tas: float, v_gps: float, psi_gps: float, dt: float) -> float:
        """Predict over ``dt`` [s], fuse one airspeed ``tas`` [m/s]; returns the innovation."""
        vn, ve = v_gps * math.cos(psi_gps), v_gps * math.sin(psi_gps)
        if not self.initialised:  # PX4 initialises the wind from the first airspeed sample
            self.initialised = True
            speed = math.hypot(vn, ve)
            if speed > 1.0:  # assume zero sideslip: air velocity along the ground track
                self.x[0] = vn - tas * vn / speed
                self.x[1] = ve - tas * ve / speed
        p = self.P
        qw = self.wind_nsd ** 2 * dt
        p[0][0] += qw
        p[1][1] += qw
        p[2][2] += self.scale_nsd ** 2 * dt
        wn, we, k = self.x
        an, ae = vn - wn, ve - we
        v_air = math.hypot(an, ae)
        if v_air < 1e-3:
            self.innov, self.innov_var = 0.0, self.r
            return 0.0
        # h(x) = k |v - w|; H = [-k an/|a|, -k ae/|a|, |a|]
        h = (-k * an / v_air, -k * ae / v_air, v_air if self.estimate_scale else 0.0)
        ph = [p[i][0] * h[0] + p[i][1] * h[1] + p[i][2] * h[2] for i in range(3)]
        s = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + self.r  # S = H P H' + R
        innov = tas - k * v_air
        self.innov, self.innov_var = innov, s
        if innov * innov > self.gate ** 2 * s:  # rejected by the innovation gate
            return innov
        gain = [ph[i] / s for i in range(3)]  # K = P H' S^-1
        for i in range(3):
            self.x[i] += gain[i] * innov
        for i in range(3):  # P = P - K H P
            for j in range(3):
                p[i][j] -= gain[i] * ph[j]
        return innov
