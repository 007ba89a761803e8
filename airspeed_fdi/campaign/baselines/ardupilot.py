"""ArduPilot-style airspeed health: ``AP_Airspeed`` consistency check with the EKF.

From ArduPilot's documented behaviour (``AP_Airspeed_Health.cpp``): every 200 ms (5 Hz) the
EKF's airspeed innovation is normalised, ``test_ratio = |innov| / sqrt(innov_var)``, and the
sample is inconsistent when it exceeds ``ARSPD_WIND_GATE`` (5 SD; 0.7 of it while the sensor is
disabled, so that re-enabling needs clearly consistent data).  The health probability decays
``h <- 0.90 h`` on an inconsistent sample and grows ``h <- 0.98 h + 0.02`` on a consistent one;
the sensor is disabled below 0.1 and (with the re-enable option) re-enabled above 0.95.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ArduPilotParams:
    """ArduPilot defaults of the airspeed health check."""

    wind_gate_sd: float = 5.0  #: ARSPD_WIND_GATE
    check_period_s: float = 0.2  #: the check runs at 5 Hz
    decay: float = 0.90  #: health factor on an inconsistent sample
    grow: float = 0.98  #: h <- grow h + (1 - grow) on a consistent sample
    disable_below: float = 0.1  #: DISABLE_PROB_THRESH_CRIT
    enable_above: float = 0.95  #: RE_ENABLE_PROB_THRESH_OK
    reenable: bool = True  #: ARSPD_OPTIONS bit ON_FAILURE_AHRS_WIND_MAX_RECOVERY_DO_REENABLE


class ArduPilotHealth:
    """Health probability of one airspeed sensor, fed with innovations at any rate."""

    def __init__(self, params: ArduPilotParams | None = None) -> None:
        self.params = params or ArduPilotParams()
        self.health = 1.0
        self.disabled = False
        self._since_check_s = math.inf  # first sample is checked

    def update(self, innov_m_s: float, innov_var: float, dt: float) -> bool:
        """Feed one innovation [m/s] with its variance; returns True while disabled."""
        p = self.params
        self._since_check_s += dt
        if self._since_check_s < p.check_period_s - 1e-9:
            return self.disabled  # slow the checking rate to 5 Hz
        self._since_check_s = 0.0
        gate = p.wind_gate_sd * (0.7 if self.disabled else 1.0)
        ratio = abs(innov_m_s) / math.sqrt(innov_var) if innov_var > 0.0 else math.inf
        if not math.isfinite(ratio) or ratio > gate:
            self.health = p.decay * self.health  # bad: decay fast
        else:
            self.health = p.grow * self.health + (1.0 - p.grow)  # good: grow slowly
        if not self.disabled and self.health < p.disable_below:
            self.disabled = True
        elif self.disabled and p.reenable and self.health > p.enable_above:
            self.disabled = False
        return self.disabled

    @property
    def score(self) -> float:
        """ln(health) / ln(disable level): 0 healthy, >= 1 at the disable level."""
        return math.log(max(self.health, 1e-300)) / math.log(self.params.disable_below)
