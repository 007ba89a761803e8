"""GLR for an additive step of unknown size b and onset in an AR-whitened residual.

After the whitening e_t = r_t - a_1 r_{t-1} - a_2 r_{t-2}, a step b from onset t0 adds
b s_k with s_0 = 1, s_1 = 1 - a_1, s_k = 1 - a_1 - a_2 (k >= 2) (Basseville & Nikiforov
1993, Section 7.2.1): the onset keeps the full size b although whitening keeps only
1 - a_1 - a_2 of the persistent offset.  Statistic, size and onset as in
:mod:`airspeed_fdi.detectors.matched_glr`; ``estimate`` is b in the residual's unit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airspeed_fdi.detectors.matched_glr import MatchedGLR, MatchedGLRParams, whiten_signature


def step_signature(ar: tuple[float, ...] | list[float], n: int) -> np.ndarray:
    """s_0..s_{n-1} of a unit step through whitening with coefficients ``ar``."""
    return whiten_signature(np.ones(n), ar)


@dataclass
class StepGLR(MatchedGLR):
    """Step GLR (module docstring); build with ``StepGLR(MatchedGLRParams(...))``."""

    name: str = "step_glr"

    def __post_init__(self) -> None:
        self.shape = tuple(np.ones(self.params.window))
        super().__post_init__()


__all__ = ["MatchedGLRParams", "StepGLR", "step_signature"]
