"""PX4-style airspeed validator: innovation check of the airspeed selector.

From PX4's documented behaviour (airspeed_selector, ``AirspeedValidator``): the wind estimator's
true-airspeed innovation is checked every sample; while its magnitude exceeds
``ASPD_FS_INNOV`` [m/s] the excess is integrated (``dt * (|innov| - ASPD_FS_INNOV)``, in m),
and the integrator resets on the first sample back below.  When the integral exceeds
``ASPD_FS_INTEG`` [m] the sensor stops passing, and the check fails once it has not passed for
``ASPD_FS_T_STOP`` [s].  With the default ``ASPD_FS_T_START < 0`` the sensor is never taken
back in flight; a positive value re-enables it after that many seconds of passing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PX4Params:
    """PX4 defaults of the airspeed failsafe parameters."""

    fs_innov_m_s: float = 5.0  #: ASPD_FS_INNOV: innovation level above which excess counts
    fs_integ_m: float = 10.0  #: ASPD_FS_INTEG: integral of the excess that fails the check
    fs_t_stop_s: float = 1.0  #: ASPD_FS_T_STOP: delay before declaring the sensor failed
    fs_t_start_s: float = -1.0  #: ASPD_FS_T_START: delay before re-enabling (< 0: never)


class PX4Validator:
    """Innovation check of PX4's airspeed validator, one sample at a time."""

    def __init__(self, params: PX4Params | None = None) -> None:
        self.params = params or PX4Params()
        self.integ_m = 0.0  #: integrated innovation excess [m]
        self.time_s = 0.0
        self.last_pass_s = 0.0
        self.failed = False
        self._good_since_s: float | None = None

    def update(self, innov_m_s: float, dt: float) -> bool:
        """Check one innovation sample [m/s] after ``dt`` [s]; returns True while failed."""
        p = self.params
        self.time_s += dt
        excess = abs(innov_m_s) - p.fs_innov_m_s
        if not math.isfinite(innov_m_s):
            excess = math.inf
        if excess > 0.0:
            self.integ_m += dt * excess  # integrate exceedance
        else:
            self.integ_m = 0.0
        if self.integ_m <= p.fs_integ_m:
            self.last_pass_s = self.time_s
        if not self.failed:
            self.failed = self.time_s - self.last_pass_s > p.fs_t_stop_s
            self._good_since_s = None
        elif p.fs_t_start_s >= 0.0:
            if self.integ_m <= p.fs_integ_m:
                if self._good_since_s is None:
                    self._good_since_s = self.time_s
                if self.time_s - self._good_since_s >= p.fs_t_start_s:
                    self.failed = False
            else:
                self._good_since_s = None
        return self.failed

    @property
    def score(self) -> float:
        """Integrator as a fraction of ``ASPD_FS_INTEG`` (>= 1: check about to fail)."""
        return self.integ_m / self.params.fs_integ_m
