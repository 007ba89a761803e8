"""Drift of an adapted model parameter against its own frozen past (slow faults).

An adaptive estimator absorbs a slow fault into its parameters: the thrust observer's
Theta_uu (33)/(36) integrates the gate-clipped innovation R2 weighted by F1 = rho S u^2 /
(2 m), so a force error that persists is stored in Theta_uu for good, while R2 itself
returns to zero within the adaptation time constant tau_a = (L + lambda) / (gamma_a F1^2)
(~30 s for the Banshee: L = 0.5 1/s, gamma_a = 1e-5, F1 ~ 43 1/s at 50 m/s).  A 30 % thrust
loss, which the speed hold answers with ~20 % more shaft speed, leaves the thrust model
~43 % of the drag too strong: Theta_uu (a lumped -C_D) must move by about -0.43 C_D; a
pitot that over-reads by b [m/s] while the autopilot holds the reading makes the aircraft fly
b slower on less shaft speed, and Theta_uu moves the other way (docs/v2-design.md section 9
measures both).

The test compares the mean of the ``average`` newest samples of the parameter with the mean
of a ``reference`` span that ended ``horizon`` samples ago (a slow reference frozen in the
past, so that what the estimator absorbed since then shows):

    d = mean(x[k-average+1 .. k]) - mean(x[k-horizon-reference+1 .. k-horizon])    [unit of x]
    statistic = (d / sigma)^2 / 2                                                  [nats]

``sigma`` is the H0 standard deviation of d (from fault-free flights; for white input of
standard deviation s it is s sqrt(1/average + 1/reference)), so under H0 with Gaussian d the
statistic is chi2(1)/2 distributed.  Until ``horizon + reference`` samples have been seen
the statistic is 0.  ``estimate`` is d, ``onset`` = ``horizon`` (the change lies between
the reference's end and now).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param


@dataclass(frozen=True)
class AdaptationDriftParams:
    """Windows in samples; ``sigma`` in the unit of the monitored parameter."""

    average: int = param(100, "", "newest samples averaged (the current value)", 1)
    horizon: int = param(600, "", "samples between the reference span's end and now", 1)
    reference: int = param(600, "", "samples of the frozen reference span", 1)
    sigma: float = param(1e-3, "1", "H0 standard deviation of the difference d", 0.0,
                         strict_lo=True)

    def __post_init__(self) -> None:
        validate(self)
        if self.average > self.horizon:
            raise ValueError(f"AdaptationDriftParams.average: must be <= horizon "
                             f"({self.horizon}), got {self.average}")


class AdaptationDrift:
    """Streaming drift test of one adapted parameter (module docstring)."""

    name = "adaptation_drift"

    def __init__(self, params: AdaptationDriftParams | None = None) -> None:
        self.params = params if params is not None else AdaptationDriftParams()
        self.reset()

    def reset(self) -> None:
        p = self.params
        self.window = np.zeros(p.horizon + p.reference)  # newest first
        self.count = 0
        self.statistic = 0.0
        self.estimate = 0.0
        self.onset = 0

    def update(self, x: float) -> float:
        """One sample of the parameter; returns the statistic [nats]."""
        value = finite_sample(x, "AdaptationDrift")
        p, w = self.params, self.window
        w[1:] = w[:-1]
        w[0] = value
        self.count = min(self.count + 1, w.size)
        if self.count < w.size:
            return self.statistic  # 0: the reference span is not complete yet
        d = float(w[:p.average].mean() - w[p.horizon:].mean())
        z = d / p.sigma
        self.statistic = 0.5 * z * z
        self.estimate = d
        self.onset = p.horizon
        return self.statistic
