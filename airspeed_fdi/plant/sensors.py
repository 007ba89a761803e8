"""Sensor models sampled at the telemetry rate (10 Hz by default).

pitot        pneumatic line: sensed total pressure p_ts follows p_t = p_s + q_c with lag tau;
             v_pitot = a_p sqrt(2 (p_ts - p_s) / rho) + e, quantised; healthy, this is
             (6) v_pitot = cos(alpha) cos(beta) v_rel because q_c = rho (v_rel cos a cos b)^2/2.
             e = sigma_e n1 + sigma_f exp(lambda z - lambda^2) n2 (n1, n2, z white N(0,1)):
             electronic noise plus the flow unsteadiness the probe sees at scales the airframe
             does not (below ~5 m), intermittent as small-scale turbulence is (Kolmogorov's
             1962 log-normal refinement: Gaussian given a log-normal local intensity, whose
             mixture is heavy-tailed); E[exp(lambda z - lambda^2)^2] = 1 keeps rms sigma_f
GPS          ground velocity (north, east) delayed by the latency, updated at 5 Hz and held,
             white noise on each component -> v_gps, psi_gps; outages clear ``gps_valid``
IMU pitch    theta + constant bias + white noise
rpm          n + white noise
baro         pressure altitude of the static port + constant bias + noise, quantised
alpha        the autopilot's estimate from the lift balance on the MEASURED airspeed:
             alpha_hat = alpha_0 + n_z m_nom g / (q_pitot S C_La) + noise
throttle     the command in effect over the last sample

Noise is drawn in blocks ahead (one ``numpy.random.Generator``), consumed as plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from airspeed_fdi.params import param
from airspeed_fdi.plant import isa

# rows of the pre-drawn noise block
(N_PITOT, N_GPS_N, N_GPS_E, N_THETA, N_NPROP, N_HP, N_ALPHA, N_POS_N, N_POS_E,
 N_OUTAGE, N_FLOW, N_FLOW_SCALE) = range(12)
N_ROWS = 12
BLOCK_SAMPLES = 600


@dataclass(frozen=True)
class SensorParams:
    """Sensor noise, lags, rates and resolutions (SI units, angles in rad)."""

    pitot_noise: float = param(unit="m/s", description="electronic white noise on v_pitot",
                               lo=0.0)
    pitot_flow_noise: float = param(unit="m/s", description="rms of the intermittent flow "
                                    "noise at the probe", lo=0.0)
    pitot_flow_intermittency: float = param(unit="1", description="lambda of the log-normal "
                                            "intensity of the flow noise (0 = Gaussian)",
                                            lo=0.0, hi=2.0)
    pitot_lag_s: float = param(unit="s", description="pneumatic lag of the pitot line",
                               lo=0.0, strict_lo=True)
    pitot_quantum: float = param(unit="m/s", description="resolution of v_pitot", lo=0.0)
    pitot_scale: float = param(unit="1", description="installation/calibration factor a_p",
                               lo=0.5, hi=1.5)
    gps_noise: float = param(unit="m/s", description="white noise per velocity component",
                             lo=0.0)
    gps_position_noise: float = param(unit="m", description="white noise per position "
                                      "component", lo=0.0)
    gps_rate_hz: float = param(unit="Hz", description="GPS update rate (held between)",
                               lo=0.0, strict_lo=True)
    gps_latency_s: float = param(unit="s", description="GPS latency", lo=0.0)
    gps_outage_per_hour: float = param(unit="1/h", description="rate of GPS outages", lo=0.0)
    gps_outage_s: float = param(unit="s", description="length of one GPS outage", lo=0.0)
    theta_noise: float = param(unit="rad", description="white noise on IMU pitch", lo=0.0)
    theta_bias_std: float = param(unit="rad", description="std of the constant pitch bias "
                                  "(drawn per flight)", lo=0.0)
    n_prop_noise: float = param(unit="1/s", description="white noise on shaft speed", lo=0.0)
    h_p_noise: float = param(unit="m", description="white noise on pressure altitude", lo=0.0)
    h_p_bias_std: float = param(unit="m", description="std of the constant baro bias", lo=0.0)
    h_p_quantum: float = param(unit="m", description="resolution of h_p", lo=0.0)
    alpha_noise: float = param(unit="rad", description="white noise on the alpha estimate",
                               lo=0.0)


def quantise(x: float, q: float) -> float:
    return q * round(x / q) if q > 0.0 else x


def pneumatic_update(p: float, p_t: float, p_s: float, k_in: float, k_leak: float,
                     dt: float) -> float:
    """Exact step of dp/dt = k_in (p_t - p) + k_leak (p_s - p) over ``dt`` (inputs held)."""
    k = k_in + k_leak
    if k <= 0.0:
        return p
    p_eq = (k_in * p_t + k_leak * p_s) / k
    return p_eq + (p - p_eq) * math.exp(-k * dt)


class Sensors:
    """The aircraft's sensors; ``measure`` is called once per telemetry sample."""

    def __init__(self, params: SensorParams, sample_time: float, rng: np.random.Generator,
                 p_t0: float) -> None:
        self.p = params
        self.dt = sample_time
        self.rng = rng
        self.gps_every = max(1, round(1.0 / (params.gps_rate_hz * sample_time)))
        self.gps_delay = round(params.gps_latency_s / sample_time)
        self.theta_bias = float(rng.standard_normal()) * params.theta_bias_std
        self.h_p_bias = float(rng.standard_normal()) * params.h_p_bias_std
        self.p_ts = p_t0  #: sensed total pressure, healthy line [Pa]
        self.p_ts_faulty = p_t0  #: sensed total pressure, line as it is (clog) [Pa]
        self.gps_buffer: list[tuple[float, float, float, float]] = []
        self.gps_hold = (0.0, 0.0, 0.0, 0.0, True)
        self.outage_left = 0
        self.sample_index = 0
        self._noise: list[list[float]] = []
        self._ni = BLOCK_SAMPLES

    def _next_noise(self) -> list[float]:
        if self._ni >= BLOCK_SAMPLES:
            block = self.rng.standard_normal((N_ROWS, BLOCK_SAMPLES))
            block[N_OUTAGE] = self.rng.random(BLOCK_SAMPLES)
            self._noise = block.T.tolist()
            self._ni = 0
        row = self._noise[self._ni]
        self._ni += 1
        return row

    def pitot_noise(self, row: list[float]) -> float:
        """One sample of the pitot noise e [m/s] (see module docstring)."""
        sp = self.p
        lam = sp.pitot_flow_intermittency
        scale = math.exp(lam * row[N_FLOW_SCALE] - lam * lam)
        return sp.pitot_noise * row[N_PITOT] + sp.pitot_flow_noise * scale * row[N_FLOW]

    def pitot(self, u_body: float, rho: float, p_s: float, k_in: float, k_leak: float,
              e: float) -> tuple[float, float]:
        """(healthy, as-is) pitot readings [m/s] with noise ``e``, before additive faults and
        quantisation."""
        sp = self.p
        p_t = p_s + 0.5 * rho * u_body * abs(u_body)
        k0 = 1.0 / sp.pitot_lag_s
        self.p_ts = pneumatic_update(self.p_ts, p_t, p_s, k0, 0.0, self.dt)
        self.p_ts_faulty = pneumatic_update(self.p_ts_faulty, p_t, p_s, k0 * k_in, k_leak,
                                            self.dt)
        rho_adc = isa.density_at_pressure(p_s)
        healthy = sp.pitot_scale * math.sqrt(2.0 * max(self.p_ts - p_s, 0.0) / rho_adc) + e
        faulty = sp.pitot_scale * math.sqrt(2.0 * max(self.p_ts_faulty - p_s, 0.0) / rho_adc)
        return healthy, faulty + e

    def gps(self, v_n: float, v_e: float, pos_n: float, pos_e: float,
            row: list[float]) -> tuple[float, float, float, float, bool]:
        """(v_gps, psi_gps, north, east, valid): delayed, 5 Hz, held, noisy."""
        sp = self.p
        self.gps_buffer.append((v_n, v_e, pos_n, pos_e))
        if len(self.gps_buffer) > self.gps_delay + 1:
            self.gps_buffer.pop(0)
        if self.outage_left > 0:
            self.outage_left -= 1
        elif sp.gps_outage_per_hour > 0.0 and \
                row[N_OUTAGE] < sp.gps_outage_per_hour * self.dt / 3600.0:
            self.outage_left = max(1, round(sp.gps_outage_s / self.dt))
        valid = self.outage_left == 0
        if valid and self.sample_index % self.gps_every == 0:
            dn, de, pn, pe = self.gps_buffer[0]
            dn += sp.gps_noise * row[N_GPS_N]
            de += sp.gps_noise * row[N_GPS_E]
            speed = math.hypot(dn, de)
            course = math.atan2(de, dn) % (2.0 * math.pi)
            self.gps_hold = (speed, course, pn + sp.gps_position_noise * row[N_POS_N],
                             pe + sp.gps_position_noise * row[N_POS_E], True)
        v, c, pn, pe, _ = self.gps_hold
        return v, c, pn, pe, valid
