"""Persistent jump: a step fault's onset, which neither a gust nor a noise spike can make.

A pitot step of size b moves the residual R2 (pitot minus thrust-model airspeed) by b from
one sample to the next and keeps it there.  What else moves a residual quickly cannot do
both:

* a gust changes the airspeed continuously: by ~0.3 m/s per 0.1 s in moderate turbulence
  (a Dryden velocity changes by sigma sqrt(2 V dt / L) per sample), so a jump of several
  sigma within one sample is not a gust;
* intermittent pitot flow noise (heavy-tailed, Cauchy-like spikes) jumps as far, but does
  not stay: one sample later the reading is back.

The detector compares the ``persist`` newest samples A with the ``reference`` samples B
before them (Basseville & Nikiforov 1993, 2.4: a change between two windows) by the gap
between the two sets, so that one outlier in either window cannot make a jump:

    A = x[k-p+1 .. k],  B = x[k-p-n+1 .. k-p]                (p = persist, n = reference)
    up   = min(A) - max(B),   down = min(B) - max(A)
    J    = max(up, down) / sigma
    statistic = J^2 / 2  for J > 0, else 0               [nats]

(a spike in A raises max(A) and leaves min(A) to its neighbours; a spike in B likewise: a
window's mean instead of its extreme would turn a spike leaving the reference into a
persistent "jump" of a third of its size).

``statistic`` is the log-likelihood ratio of a jump of J sigma at a known onset with
Gaussian noise of std sigma; its fault-free distribution is not chi-square (extremes over
samples, correlated residuals), so thresholds come from fault-free data (the tail fit of
the campaign's calibration).  ``estimate`` is the signed gap (+up or -down, unit of x, a
lower bound of the jump's size); ``onset`` is p - 1 samples ago.  Before p + n samples
the statistic is 0.

The v2 channels feed it R2's raw residual, not its whitened innovation (whitening spreads a
step over its AR signature and makes a spike look like one), and the GPS ground speed, whose
true value the aircraft's inertia keeps from jumping (:data:`airspeed_fdi.v2_channels.INPUTS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param


@dataclass(frozen=True)
class PersistentJumpParams:
    """Parameters of :class:`PersistentJump`."""

    persist: int = param(3, "samples", "p: samples the jump must hold (each beyond the "
                         "reference)", lo=1)
    reference: int = param(3, "samples", "n: samples before the jump that it must clear "
                           "(the reference window)", lo=1)
    sigma: float = param(1.0, "unit of x", "noise scale of the residual (the channel's "
                         "sigma)", lo=0.0, strict_lo=True)

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class PersistentJump:
    """Streaming persistent-jump detector (module docstring)."""

    params: PersistentJumpParams = field(default_factory=PersistentJumpParams)
    name: str = "jump"
    statistic: float = field(init=False, default=0.0)
    estimate: float = field(init=False, default=0.0)
    onset: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        p = self.params
        self.window = np.zeros(p.persist + p.reference)  # oldest first
        self.count = 0
        self.statistic, self.estimate, self.onset = 0.0, 0.0, 0

    def update(self, x: float) -> float:
        """One residual sample [unit of x] -> statistic [nats]."""
        x = finite_sample(x, "PersistentJump")
        p = self.params
        w = self.window
        w[:-1] = w[1:]
        w[-1] = x
        self.count = min(self.count + 1, w.size)
        if self.count < w.size:
            return self.statistic
        b_lo = b_hi = float(w[0])
        for i in range(1, p.reference):
            b_lo = min(b_lo, float(w[i]))
            b_hi = max(b_hi, float(w[i]))
        a_lo = a_hi = float(w[p.reference])
        for i in range(p.reference + 1, w.size):
            a_lo = min(a_lo, float(w[i]))
            a_hi = max(a_hi, float(w[i]))
        up = a_lo - b_hi
        down = b_lo - a_hi
        size = up if up >= down else -down
        jump = max(up, down) / p.sigma
        self.statistic = 0.5 * jump * jump if jump > 0.0 else 0.0
        self.estimate = size if jump > 0.0 else 0.0
        self.onset = p.persist - 1
        return self.statistic
