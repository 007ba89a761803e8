"""GLR for an additive change of known shape, unknown size and unknown onset.

Willsky & Jones (1976); Basseville & Nikiforov (1993), Section 7.2 (additive changes in
AR / state-space models).  A residual r passes through the AR(p) whitening of
:mod:`airspeed_fdi.whitening`, e_t = r_t - a_1 r_{t-1} - ... - a_p r_{t-p}, white with scale
sigma under H0.  An additive fault b f_k (k = 0, 1, ... samples after the onset) adds
b s_k to e, with the *signature* s = A(q) f (:func:`whiten_signature`).  For an onset ``a``
samples ago the log-likelihood ratio, maximised over b, is (Gaussian e)

    b_hat(a) = sum_{k=0}^{a} e_{t-a+k} s_k / sum_{k=0}^{a} s_k^2
    l(a)     = (sum_{k=0}^{a} e_{t-a+k} s_k)^2 / (2 sigma^2 sum_{k=0}^{a} s_k^2)

and the statistic is max_{0 <= a < M} l(a) over a window of M candidate onsets.  For a
fixed onset l(a) is chi2(1)/2 under H0.

Heavy tails (intermittent pitot flow noise) enter through the score psi of each sample
(a Rao / locally optimal form with the same signature):

    l(a) = (sum psi(e_{t-a+k} / sigma) s_k)^2 / (2 I sum s_k^2),   I = E[psi(z)^2]

``robust = "gauss"``: psi(z) = z, I = 1 (the formula above);
``"huber"``: psi(z) = clip(z, -c, c), I = 2 Phi(c) - 1 - 2 c phi(c) + 2 c^2 (1 - Phi(c))
for standard normal z (Huber 1964), so H0 stays chi2(1)/2 on Gaussian data while one wild
sample adds at most c;
``"cauchy"``: psi(z) = 2 z / (1 + z^2), the Cauchy score with scale sigma, I = 1/2 under a
Cauchy H0.  It redescends: a fault much larger than sigma adds almost nothing (measured in
docs/v2-design.md).

The size estimate is the least-squares b_hat of the best onset (unit of r per unit of f).
Streaming cost O(M) per sample: the M running sums are shifted by one age and the new
sample added with its signature weight.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param

ROBUST = ("gauss", "huber", "cauchy")


def whiten_signature(shape: Sequence[float] | np.ndarray,
                     ar: Sequence[float]) -> np.ndarray:
    """Signature s = A(q) f of a fault shape f_0, f_1, ... through AR whitening.

    s_k = f_k - sum_i a_i f_{k-i} with f_{k} = 0 before the onset (k < 0).  A step
    (f_k = 1) gives 1, 1 - a_1, 1 - a_1 - a_2, ...
    """
    f = np.asarray(shape, dtype=float)
    s = f.copy()
    for i, a in enumerate(ar, start=1):
        s[i:] -= float(a) * f[:-i] if i < f.size else 0.0
    return s


def kalman_innovation_signature(gain: float, n: int) -> np.ndarray:
    """Innovation of a scalar steady-state Kalman filter after a unit step in its measurement.

    For a random-walk state observed directly, x_hat_{k+1} = x_hat_k + K nu_k and
    nu_k = y_k - x_hat_k; a step of 1 in y at k = 0 gives nu_k = (1 - K)^k: the part of the
    step the filter has not absorbed yet.  ``gain`` K in [0, 1].
    """
    if not (0.0 <= gain <= 1.0):
        raise ValueError(f"gain: the Kalman gain must lie in [0, 1], got {gain!r}")
    if n < 1:
        raise ValueError(f"n: need at least one sample, got {n!r}")
    return (1.0 - gain) ** np.arange(n, dtype=float)


def huber_information(c: float) -> float:
    """E[clip(z, -c, c)^2] for z ~ N(0, 1)."""
    phi = math.exp(-0.5 * c * c) / math.sqrt(2.0 * math.pi)
    upper = 0.5 * math.erfc(c / math.sqrt(2.0))  # 1 - Phi(c)
    return (1.0 - 2.0 * upper) - 2.0 * c * phi + 2.0 * c * c * upper


@dataclass(frozen=True)
class MatchedGLRParams:
    """Parameters of a matched (signature) GLR; ``signature`` empty = from shape and ``ar``."""

    window: int = param(100, "samples", "M: candidate onsets kept (oldest = M-1 samples ago)",
                        lo=3)
    sigma: float = param(1.0, "unit of x", "scale of the whitened residual under H0 "
                         "(Gaussian std; Cauchy scale for robust = cauchy)", lo=0.0,
                         strict_lo=True)
    ar: tuple = param((0.0, 0.0), "-", "whitening coefficients a_1..a_p the residual passed "
                      "through (airspeed_fdi.whitening)")
    robust: str = param("gauss", "", "sample score: gauss, huber or cauchy", choices=ROBUST)
    huber_c: float = param(1.345, "sigma", "Huber clip c (robust = huber); 1.345: 95 % "
                           "Gaussian efficiency", lo=0.0, strict_lo=True)
    signature: tuple = param((), "-", "explicit signature s_0..s_{M-1} (e.g. through an "
                             "estimator's gain); empty: derived from the fault shape and ar")

    def __post_init__(self) -> None:
        validate(self)
        if self.signature and len(self.signature) < self.window:
            raise ValueError(f"{type(self).__name__}.signature: needs window = "
                             f"{self.window} entries, got {len(self.signature)}")
        if self.signature and self.signature[0] == 0.0:
            raise ValueError(f"{type(self).__name__}.signature: s_0 must be non-zero "
                             f"(the onset sample carries the change)")


@dataclass
class MatchedGLR:
    """Streaming GLR for b f_k added to a whitened residual (module docstring).

    Args:
        params: window, sigma, whitening and score.
        shape: fault shape f_0..f_{M-1} before whitening (ignored when
            ``params.signature`` is given).
    """

    params: MatchedGLRParams = field(default_factory=MatchedGLRParams)
    shape: tuple = field(default=(), repr=False)
    name: str = "matched_glr"
    statistic: float = field(init=False, default=0.0)
    estimate: float = field(init=False, default=0.0)
    onset: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        p = self.params
        m = p.window
        if p.signature:
            sig = np.asarray(p.signature[:m], dtype=float)
        else:
            if len(self.shape) < m:
                raise ValueError(f"{self.name}: the fault shape needs {m} samples, got "
                                 f"{len(self.shape)}")
            sig = whiten_signature(np.asarray(self.shape[:m], dtype=float), p.ar)
        self._sig = sig
        self._den = np.cumsum(sig * sig)  # sum_{k<=a} s_k^2 per age a
        if not np.all(self._den > 0.0):
            raise ValueError(f"{self.name}: the signature must not start with zeros")
        info = {"gauss": 1.0, "huber": huber_information(p.huber_c), "cauchy": 0.5}[p.robust]
        self._scale = 1.0 / (2.0 * info * self._den)  # l(a) = num^2 * scale[a]
        self.reset()

    def reset(self) -> None:
        """Forget every candidate onset."""
        m = self.params.window
        self._num = np.zeros(m)  # sum psi(e/sigma) s_k per age (onset a samples ago)
        self._ls = np.zeros(m)  # sum e s_k per age (least-squares size)
        self._count = 0
        self.statistic, self.estimate, self.onset = 0.0, 0.0, 0

    def _psi(self, z: float) -> float:
        p = self.params
        if p.robust == "gauss":
            return z
        if p.robust == "huber":
            return min(max(z, -p.huber_c), p.huber_c)
        return 2.0 * z / (1.0 + z * z)

    def update(self, x: float) -> float:
        """Add one whitened residual sample ``x``; returns the statistic (nats)."""
        x = finite_sample(x, self.name)
        sig = self._sig
        psi = self._psi(x / self.params.sigma)
        self._num[1:] = self._num[:-1] + psi * sig[1:]
        self._num[0] = psi * sig[0]
        self._ls[1:] = self._ls[:-1] + x * sig[1:]
        self._ls[0] = x * sig[0]
        self._count = min(self._count + 1, sig.size)
        n = self._count
        llr = self._num[:n] * self._num[:n] * self._scale[:n]
        a = int(np.argmax(llr))
        self.statistic = float(llr[a])
        self.onset = a
        self.estimate = float(self._ls[a] / self._den[a])
        return self.statistic

    @property
    def llr(self) -> np.ndarray:
        """l(a) for every candidate onset age a seen so far (a copy)."""
        n = self._count
        return self._num[:n] * self._num[:n] * self._scale[:n]
