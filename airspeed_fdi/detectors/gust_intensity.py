"""On-line gust intensity: the threshold factor of a floating limiter.

The "augmented floating limiter" of Balzano, Fravolini et al. (Int. J. Aerospace Eng.,
2018) raises a detector's threshold where the flight conditions raise its fault-free
level.  Here the condition is the gust intensity, measured on line as the power of the
high-frequency content d_t of a signal (first differences of the pitot reading, or a
residual itself) by an exponentially weighted mean with time constant tau samples:

    P_t = P_{t-1} + (min(d_t^2, c^2 P_{t-1}) - P_{t-1}) / tau

Each squared sample is clipped at c^2 times the current level, so one fault jump raises P
by at most (c^2 - 1) P / tau: a step fault cannot float its own threshold away, while a
turbulence patch (many large samples) raises P within a few tau.  With the fault-free
reference power P_ref = sigma_ref^2 (the median level of fault-free flights):

    rho_t  = P_t / P_ref
    factor = max(1, rho_t)                      (threshold multiplier, ``factor``)
    statistic = n_eff/2 (rho - 1 - ln rho) for rho > 1 (else 0),  n_eff = 2 tau - 1

A Gaussian (or Huber) GLR computed with scale sigma while the true scale is k sigma is k^2
times too large under H0, so its threshold floats as gamma * factor; ``statistic`` is the
chi-square LLR of "turbulence above the reference" (n_eff: the effective sample count of the
exponential window), for reporting "turbulence: threshold raised x factor".
``estimate`` is sqrt(P_t) (unit of d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param


@dataclass(frozen=True)
class GustIntensityParams:
    """Parameters of :class:`GustIntensity`."""

    tau: float = param(50.0, "samples", "time constant of the power estimate", lo=1.0)
    sigma_ref: float = param(1.0, "unit of d", "fault-free reference std of d (median level "
                             "of fault-free flights)", lo=0.0, strict_lo=True)
    clip: float = param(3.0, "-", "c: each d^2 clipped at c^2 times the current power",
                        lo=1.0)
    difference: bool = param(True, "", "use first differences of the input (true) or the "
                             "input itself")

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class GustIntensity:
    """Streaming gust-intensity estimate and floating-threshold factor (module docstring)."""

    params: GustIntensityParams = field(default_factory=GustIntensityParams)
    name: str = "gust_intensity"
    statistic: float = field(init=False, default=0.0)
    estimate: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Return the power to the reference level."""
        p = self.params
        self.power = p.sigma_ref * p.sigma_ref
        self._last: float | None = None
        self.statistic, self.estimate = 0.0, p.sigma_ref

    @property
    def ratio(self) -> float:
        """rho = P / P_ref."""
        return self.power / (self.params.sigma_ref * self.params.sigma_ref)

    @property
    def factor(self) -> float:
        """Threshold multiplier max(1, rho) for a sigma^2-scaled statistic."""
        return max(1.0, self.ratio)

    def update(self, x: float) -> float:
        """Add one sample; returns the statistic (nats)."""
        x = finite_sample(x, self.name)
        p = self.params
        if p.difference:
            last, self._last = self._last, x
            if last is None:
                return self.statistic
            d = x - last
        else:
            d = x
        sq = min(d * d, p.clip * p.clip * self.power)
        self.power += (sq - self.power) / p.tau
        self.power = max(self.power, 1e-300)
        rho = self.ratio
        n_eff = 2.0 * p.tau - 1.0
        self.statistic = 0.5 * n_eff * (rho - 1.0 - math.log(rho)) if rho > 1.0 else 0.0
        self.estimate = math.sqrt(self.power)
        return self.statistic
