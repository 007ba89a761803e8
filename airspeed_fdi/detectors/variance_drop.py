"""GLR for a drop of the variance of a signal: a clogging pitot stops seeing the gusts.

A blocked pitot line traps its pressure: the reading no longer follows the gusts that the
GPS and the thrust model still see, so the high-frequency power of the pitot reading
falls to the sensor's noise floor.  With d_t the tested samples (first differences of the
reading when ``difference`` is true: the gust-driven high-frequency content, free of the
slow airspeed level), zero mean and reference power P_ref = sigma_ref^2 under H0, the GLR
of "power P_1 < P_ref since L samples" with P_1 unknown is the chi-square closed form

    rho(L) = sum_{k<L} d_{t-k}^2 / (L P_ref),
    l(L)   = L/2 (rho - 1 - ln rho)   for rho < 1 (else 0),

maximised over L in [min_samples, window] (Basseville & Nikiforov 1993, Section 2.2 for the
variance change of a Gaussian sequence).  The reference P_ref is an exponentially weighted
mean of d^2 with time constant ``reference_tau``, fed only with samples that leave the
window (so the onset cannot lower it) and frozen while the statistic is at or above
``freeze_llr`` (the hold of the paper's gamma/2 rule, generalised).  ``estimate`` is
rho at the best window (the surviving fraction of the power), ``onset`` its length - 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param


@dataclass(frozen=True)
class VarianceDropParams:
    """Parameters of :class:`VarianceDrop`."""

    window: int = param(300, "samples", "longest window tested (largest onset age + 1)", lo=3)
    min_samples: int = param(20, "samples", "shortest window tested", lo=3)
    sigma_ref: float = param(1.0, "unit of d", "initial reference std of the tested samples "
                             "(fault-free data)", lo=0.0, strict_lo=True)
    reference_tau: float = param(3000.0, "samples", "time constant of the reference power",
                                 lo=1.0)
    freeze_llr: float = param(10.0, "nats", "reference frozen while statistic >= this",
                              lo=0.0)
    difference: bool = param(True, "", "test first differences of the input (true) or the "
                             "input itself")

    def __post_init__(self) -> None:
        validate(self)
        if self.min_samples > self.window:
            raise ValueError(f"VarianceDropParams.min_samples: must be <= window "
                             f"({self.window}), got {self.min_samples}")


@dataclass
class VarianceDrop:
    """Streaming variance-drop GLR (module docstring)."""

    params: VarianceDropParams = field(default_factory=VarianceDropParams)
    name: str = "variance_drop"
    statistic: float = field(init=False, default=0.0)
    estimate: float = field(init=False, default=1.0)
    onset: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self._lengths = np.arange(1.0, self.params.window + 1.0)
        self.reset()

    def reset(self) -> None:
        """Forget the window and return the reference to ``sigma_ref``."""
        p = self.params
        self._sq = np.zeros(p.window)  # d^2, newest first
        self._count = 0
        self._last: float | None = None
        self.reference_power = p.sigma_ref * p.sigma_ref
        self.statistic, self.estimate, self.onset = 0.0, 1.0, 0

    def update(self, x: float) -> float:
        """Add one sample of the monitored signal; returns the statistic (nats)."""
        x = finite_sample(x, self.name)
        p = self.params
        if p.difference:
            last, self._last = self._last, x
            if last is None:
                return self.statistic
            d = x - last
        else:
            d = x
        if self._count == p.window and self.statistic < p.freeze_llr:
            leaving = self._sq[-1]
            self.reference_power += (leaving - self.reference_power) / p.reference_tau
        self._sq[1:] = self._sq[:-1]
        self._sq[0] = d * d
        self._count = min(self._count + 1, p.window)
        n = self._count
        if n < p.min_samples:
            return self.statistic
        lengths = self._lengths[:n]
        rho = np.cumsum(self._sq[:n]) / (lengths * self.reference_power)
        rho = np.maximum(rho, 1e-300)
        llr = np.where(rho < 1.0, 0.5 * lengths * (rho - 1.0 - np.log(rho)), 0.0)
        llr[: p.min_samples - 1] = 0.0
        a = int(np.argmax(llr))
        self.statistic = float(llr[a])
        self.onset = a
        self.estimate = float(rho[a]) if self.statistic > 0.0 else 1.0
        return self.statistic

    @property
    def reference_std(self) -> float:
        """Current reference std sqrt(P_ref) of the tested samples (unit of d)."""
        return math.sqrt(self.reference_power)
