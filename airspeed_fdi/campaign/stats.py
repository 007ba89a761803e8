"""Small statistics helpers of the campaign: episodes, edges, rates and their intervals."""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter1d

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
    from scipy.stats import chi2  # here: a worker flying flights never needs scipy.stats

    if exposure <= 0.0:
        return math.nan, math.nan, math.nan
    a = 1.0 - level
    lo = 0.0 if count == 0 else chi2.ppf(a / 2, 2 * count) / 2
    hi = chi2.ppf(1 - a / 2, 2 * count + 2) / 2
    return count / exposure, lo / exposure, hi / exposure


def binomial_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """Proportion ``k / n`` with its exact (Clopper-Pearson) two-sided interval."""
    from scipy.stats import beta

    if n == 0:
        return math.nan, math.nan, math.nan
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return k / n, lo, hi


def episode_peaks(x: np.ndarray, mask: np.ndarray | None = None,
                  flag: np.ndarray | None = None, level: float = EPISODE_LEVEL
                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`episode_maxima` and, per episode, ``flag`` at its peak sample (False if None).

    Used to split false alarms by a per-sample condition (inside a turbulence patch): an
    alarm at threshold ``s`` belongs to the episode whose maximum reaches ``s``, and it is
    counted where that maximum lies.
    """
    x = np.asarray(x, dtype=float)
    above = x > level
    if mask is not None:
        above &= np.asarray(mask, dtype=bool)
    if not above.any():
        return np.zeros(0), np.zeros(0, dtype=bool)
    edges = np.diff(above.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(edges == 1)
    lengths = np.flatnonzero(edges == -1) - starts
    # the episodes' samples back to back: each episode's maximum, then its first sample
    # holding it (= argmax within the episode; no NaN is above the level)
    idx = np.flatnonzero(above)
    vals = x[idx]
    episode = np.repeat(np.arange(starts.size), lengths)
    maxima = np.maximum.reduceat(vals, np.cumsum(lengths) - lengths)
    at_max = np.flatnonzero(vals == maxima[episode])
    first = np.ones(at_max.size, dtype=bool)
    first[1:] = episode[at_max[1:]] != episode[at_max[:-1]]
    peaks = idx[at_max[first]]
    flags = (np.zeros(peaks.size, dtype=bool) if flag is None
             else np.asarray(flag, dtype=bool)[peaks])
    return x[peaks], flags


def dilate(flag: np.ndarray, n: int) -> np.ndarray:
    """``flag`` widened by ``n`` samples on both sides (True within n samples of a True)."""
    flag = np.asarray(flag, dtype=bool)
    if n <= 0 or flag.size == 0:
        return flag.copy()
    return maximum_filter1d(flag.astype(np.uint8), size=2 * n + 1, mode="constant") > 0


def wilson_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """Proportion ``k / n`` with its Wilson score interval (Wilson 1927)."""
    from scipy.stats import norm

    if n == 0:
        return math.nan, math.nan, math.nan
    z = float(norm.ppf(0.5 + level / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return p, max(0.0, centre - half), min(1.0, centre + half)


def poisson_upper(count: int, exposure: float, level: float = 0.95) -> float:
    """One-sided upper ``level`` bound of a Poisson rate: chi2(level, 2k + 2) / 2 / exposure
    (3.0 / exposure for no event at 95 %, the rule of three)."""
    from scipy.stats import chi2

    if exposure <= 0.0:
        return math.nan
    return float(chi2.ppf(level, 2 * count + 2)) / 2 / exposure


def smallest_magnitude(p_by_size: dict[float, float], required: float) -> float | None:
    """The smallest fault magnitude |size| [unit of the sizes] from which every flown size,
    of either sign, is detected with probability >= ``required``; None if the largest is not.

    Magnitudes are walked from the largest down until one of the sizes of that magnitude
    falls short.  With one sign only this is the smallest size whose larger sizes all
    qualify (as a magnitude: an under-reading ramp of -6 m/s gives 6)."""
    by_magnitude: dict[float, list[float]] = {}
    for size, p in p_by_size.items():
        by_magnitude.setdefault(abs(size), []).append(p)
    smallest = None
    for magnitude in sorted(by_magnitude, reverse=True):
        if min(by_magnitude[magnitude]) >= required:
            smallest = magnitude
        else:
            break
    return smallest
