"""Small statistics helpers of the campaign: episodes, edges, rates and their intervals."""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.stats import beta, chi2

from airspeed_fdi.faults import rising_edges  # noqa: F401 - re-exported (the old home)

#: statistics below this fraction of their threshold do not start an episode
EPISODE_LEVEL = 0.05


def running_max(x: np.ndarray, n: int) -> np.ndarray:
    """Causal running maximum: ``out[i] = max(x[i-n+1 .. i])``."""
    x = np.asarray(x, dtype=float)
    if n <= 1 or x.size == 0:
        return x.copy()
    # maximum_filter1d centres the window; shift it so that it ends at i
    return maximum_filter1d(x, size=n, origin=(n - 1) // 2, mode="nearest")


def episode_maxima(x: np.ndarray, mask: np.ndarray | None = None,
                   level: float = EPISODE_LEVEL) -> np.ndarray:
    """Maxima of the excursions of ``x`` above ``level`` (within ``mask``).

    For any threshold above ``level``, the number of episode maxima at or above it counts
    the separate crossings of that threshold (one alarm per excursion, as the latch makes it).
    """
    x = np.asarray(x, dtype=float)
    above = x > level
    if mask is not None:
        above &= np.asarray(mask, dtype=bool)
    if not above.any():
        return np.zeros(0)
    edges = np.diff(above.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return np.array([x[a:b].max() for a, b in zip(starts, stops, strict=True)])


def poisson_rate_ci(count: int, exposure: float, level: float = 0.95) -> tuple[float, float,
                                                                               float]:
    """Rate ``count / exposure`` with its exact (Garwood) two-sided interval."""
    if exposure <= 0.0:
        return math.nan, math.nan, math.nan
    a = 1.0 - level
    lo = 0.0 if count == 0 else chi2.ppf(a / 2, 2 * count) / 2
    hi = chi2.ppf(1 - a / 2, 2 * count + 2) / 2
    return count / exposure, lo / exposure, hi / exposure


def binomial_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """Proportion ``k / n`` with its exact (Clopper-Pearson) two-sided interval."""
    if n == 0:
        return math.nan, math.nan, math.nan
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return k / n, lo, hi
