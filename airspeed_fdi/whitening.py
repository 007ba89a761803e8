"""Prewhitening of a residual before its GLRT (Section VIII, Fig. 8).

The GLRT (42) assumes independent samples; the paper's R1 "has been prewhitened and is
uncorrelated with past samples".  Turbulence the estimators cannot follow makes the raw
residuals strongly correlated (lag-1 autocorrelation 0.7-0.98 on the simulated Banshee), and a
window of correlated samples looks like an offset, which inflates the fault-free statistic by
tens of decades.  An autoregressive model A(q) r_k = e_k fitted on fault-free data whitens it:

    e_k = r_k - a_1 r_{k-1} - ... - a_p r_{k-p}

A persistent offset A in r appears in e as A (1 - sum a_i): the price of whitening.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def fit_ar(x: Sequence[float] | np.ndarray, order: int = 2) -> np.ndarray:
    """Least-squares AR(``order``) coefficients a_1..a_p of a (fault-free) residual series.

    Raises ValueError when the series is too short or not finite.
    """
    x = np.asarray(x, dtype=float)
    if order < 1:
        raise ValueError(f"order: must be >= 1, got {order!r}")
    if x.ndim != 1 or x.size < 10 * order:
        raise ValueError(f"x: need a 1-D series of at least {10 * order} samples")
    if not np.all(np.isfinite(x)):
        raise ValueError("x: values must be finite")
    x = x - x.mean()
    lagged = np.column_stack([x[order - i - 1:x.size - i - 1] for i in range(order)])
    coeffs, *_ = np.linalg.lstsq(lagged, x[order:], rcond=None)
    return coeffs


class ARWhitener:
    """Streaming AR prewhitening filter e_k = r_k - sum_i a_i r_{k-i}.

    Args:
        coeffs: a_1..a_p (all zero: pass-through).
    """

    def __init__(self, coeffs: Sequence[float]) -> None:
        self.coeffs = tuple(float(a) for a in coeffs)
        if not all(np.isfinite(self.coeffs)):
            raise ValueError(f"coeffs: must be finite, got {coeffs!r}")
        self.reset()

    def reset(self) -> None:
        """Forget the past samples (the first outputs then equal the inputs)."""
        self._past = [0.0] * len(self.coeffs)  # r_{k-1}, r_{k-2}, ...
        self._count = 0

    def update(self, r: float) -> float:
        """Whitened sample e_k for residual sample ``r`` (same unit)."""
        e = r
        if self._count >= len(self.coeffs):
            for a, past in zip(self.coeffs, self._past, strict=True):
                e -= a * past
        else:
            self._count += 1
        if self._past:
            self._past.pop()
            self._past.insert(0, r)
        return e

    @property
    def step_gain(self) -> float:
        """How much of a persistent offset survives whitening: 1 - sum a_i."""
        return 1.0 - sum(self.coeffs)
