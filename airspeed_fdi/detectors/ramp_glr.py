"""GLR for an additive ramp of unknown rate and onset in an AR-whitened residual.

A ramp of rate rho (unit of r per sample) from onset t0 is f_k = rho (k + 1) (the first
sample after the onset carries one step of the ramp; :func:`airspeed_fdi.synthetic.pitot_fault`
with onset between two samples).  Through the whitening its signature is
s_k = (k + 1) - a_1 k - a_2 (k - 1) (k >= 2), s_0 = 1, s_1 = 2 - a_1: it grows linearly,
so sum s_k^2 ~ (1 - a_1 - a_2)^2 N^3 / 3 and the evidence of a ramp grows as N^3 against
the N of a step (Basseville & Nikiforov 1993, Section 7.2).  ``estimate`` is rho in the
residual's unit per sample (divide by the sample time for a rate per second).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airspeed_fdi.detectors.matched_glr import MatchedGLR, whiten_signature


def ramp_signature(ar: tuple[float, ...] | list[float], n: int) -> np.ndarray:
    """s_0..s_{n-1} of a unit-rate ramp (f_k = k + 1) through whitening ``ar``."""
    return whiten_signature(np.arange(1.0, n + 1.0), ar)


@dataclass
class RampGLR(MatchedGLR):
    """Ramp GLR (module docstring); build with ``RampGLR(MatchedGLRParams(...))``."""

    name: str = "ramp_glr"

    def __post_init__(self) -> None:
        self.shape = tuple(np.arange(1.0, self.params.window + 1.0))
        super().__post_init__()


__all__ = ["RampGLR", "ramp_signature"]
