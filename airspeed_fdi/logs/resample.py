"""Causal resampling of irregular log streams onto a uniform grid (zero-order hold).

A ground station sees each telemetry value when it arrives and keeps it until the next one:
the value at grid time t is the last source sample with time <= t (never a later one), and
it is dropped (NaN) once it is older than a hold limit.  Timestamps that do not increase
(duplicates, out-of-order records, a corrupt far-future stamp, clock resets) are dropped
before resampling (see :func:`increasing_mask`): one corrupt stamp costs one sample, not
the rest of the log.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TimestampIssue:
    """Samples dropped because their timestamp did not increase."""

    n_dropped: int  #: number of samples dropped
    first_index: int  #: index (in the source order) of the first dropped sample
    first_time_s: float  #: its timestamp [s]
    n_duplicates: int  #: how many of them repeat the previous timestamp exactly


def increasing_mask(t: np.ndarray) -> np.ndarray:
    """Mask of the timestamps to keep: each one later than all kept before it (greedy, the
    first of equal ones), unless a longer strictly increasing subsequence exists (a corrupt
    far-future stamp would make the greedy rule drop everything after it).

    ``t = [0, 1, 1, 0.5, 2]`` -> ``[True, True, False, False, True]``;
    ``t = [0, 1, 1e9, 2, 3]`` -> ``[True, True, False, True, True]``.
    """
    t = np.asarray(t, dtype=float)
    finite = np.isfinite(t)
    if t.size == 0:
        return finite
    if finite.all() and np.all(np.diff(t) > 0):
        return finite  # the usual case: nothing to drop
    running = np.maximum.accumulate(np.where(finite, t, -np.inf))
    greedy = finite & (t > np.concatenate(([-np.inf], running[:-1])))
    longest = _longest_increasing(t, finite)
    return longest if longest.sum() > greedy.sum() else greedy


def _longest_increasing(t: np.ndarray, finite: np.ndarray) -> np.ndarray:
    """Mask of a longest strictly increasing subsequence (patience sorting, O(n log n))."""
    # patience sorting: tails[j] = index of the smallest last element of an increasing
    # sequence of length j + 1; ties keep the earlier sample
    tails: list[int] = []
    tail_t: list[float] = []
    prev = np.full(t.size, -1, dtype=np.int64)
    for i in np.flatnonzero(finite):
        ti = t[i]
        j = bisect.bisect_left(tail_t, ti)
        if j < len(tails) and tail_t[j] == ti:
            continue  # equal to an existing tail: keep the earlier sample
        prev[i] = tails[j - 1] if j > 0 else -1
        if j == len(tails):
            tails.append(int(i))
            tail_t.append(ti)
        else:
            tails[j], tail_t[j] = int(i), ti
    keep = np.zeros(t.size, dtype=bool)
    k = tails[-1] if tails else -1
    while k >= 0:
        keep[k] = True
        k = prev[k]
    return keep


def clean_timestamps(t: np.ndarray) -> tuple[np.ndarray, TimestampIssue | None]:
    """Mask of samples to keep and a description of the dropped ones (None if none)."""
    t = np.asarray(t, dtype=float)
    keep = increasing_mask(t)
    dropped = np.flatnonzero(~keep)
    if dropped.size == 0:
        return keep, None
    prev = np.concatenate(([np.nan], t[:-1]))
    n_dup = int(np.count_nonzero(t[dropped] == prev[dropped]))
    first = int(dropped[0])
    return keep, TimestampIssue(int(dropped.size), first, float(t[first]), n_dup)


#: a source sample counts as "not later than t" up to this rounding slack [s]
TIME_SLACK_S = 1e-6


def resample_zoh(t_src: np.ndarray, x_src: np.ndarray, t_grid: np.ndarray,
                 max_age: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold of ``x_src(t_src)`` at ``t_grid``, causal.

    Args:
        t_src: strictly increasing source times [s] (see :func:`clean_timestamps`).
        x_src: source values, same length (float; booleans become 0.0/1.0).
        t_grid: times to sample at [s] (any order).
        max_age: a held value older than this [s] is dropped (NaN).

    A source sample is used at ``t`` when ``t_src <= t + TIME_SLACK_S`` (1 us, so that
    times written as decimals, 0.3 vs 0.30000000000000004, do not shift by a sample).

    Returns:
        ``(x, age)``: the held value (NaN before the first source sample or when stale) and
        its age ``t_grid - t_src[k]`` [s] (inf before the first sample).
    """
    t_src = np.asarray(t_src, dtype=float)
    x_src = np.asarray(x_src, dtype=float)
    t_grid = np.asarray(t_grid, dtype=float)
    if t_src.shape != x_src.shape or t_src.ndim != 1:
        raise ValueError(f"resample_zoh: t_src {t_src.shape} and x_src {x_src.shape} "
                         "must be 1-D of equal length")
    if t_src.size > 1 and not np.all(np.diff(t_src) > 0):
        raise ValueError("resample_zoh: t_src must be strictly increasing "
                         "(drop bad samples with clean_timestamps first)")
    k = np.searchsorted(t_src, t_grid + TIME_SLACK_S, side="right") - 1  # t_src <= t
    have = k >= 0
    kk = np.where(have, k, 0)
    x = np.full(t_grid.shape, np.nan)
    age = np.full(t_grid.shape, np.inf)
    if t_src.size:
        x[have] = x_src[kk[have]]
        age[have] = np.maximum(t_grid[have] - t_src[kk[have]], 0.0)
    x[age > max_age] = np.nan
    return x, age


def find_gaps(t_src: np.ndarray, max_age: float, t_start: float,
              t_stop: float) -> list[tuple[float, float]]:
    """Intervals ``(start, duration)`` [s] in ``[t_start, t_stop]`` where a hold of
    ``max_age`` leaves no valid value: before the first sample, between samples more than
    ``max_age`` apart, and after the last one."""
    t = np.asarray(t_src, dtype=float)
    t = t[(t >= t_start - max_age) & (t <= t_stop)]
    if t.size == 0:
        return [(t_start, t_stop - t_start)] if t_stop > t_start else []
    gaps = []
    if t[0] > t_start:
        gaps.append((t_start, float(t[0] - t_start)))
    d = np.diff(t)
    for i in np.flatnonzero(d > max_age):
        start = max(float(t[i] + max_age), t_start)
        gaps.append((start, float(t[i + 1] - start)))
    if t_stop - t[-1] > max_age:
        start = float(t[-1] + max_age)
        gaps.append((start, t_stop - start))
    return gaps


class CausalHold:
    """:func:`resample_zoh` one sample at a time, for a live stream.

    ``push`` source samples as they arrive (a time that does not increase is refused and
    counted, the greedy rule of :func:`increasing_mask`); ``sample(t)`` gives what
    ``resample_zoh`` gives at grid time ``t``: the last sample with ``t_src <= t +
    TIME_SLACK_S``, NaN when there is none or it is older than ``max_age`` [s].  The two
    newest samples are kept, so a grid time just before the newest sample is still answered
    causally.
    """

    __slots__ = ("max_age", "t", "x", "t_prev", "x_prev", "n_rejected")

    def __init__(self, max_age: float = math.inf) -> None:
        self.max_age = max_age
        self.t = self.t_prev = -math.inf  # newest / previous source time [s]
        self.x = self.x_prev = math.nan
        self.n_rejected = 0  #: samples refused for a time that did not increase

    def push(self, t: float, x: float) -> bool:
        """Add a source sample at time ``t`` [s]; False (and counted) if ``t`` is not later
        than the newest one or not finite."""
        if not (t > self.t and math.isfinite(t)):
            self.n_rejected += 1
            return False
        self.t_prev, self.x_prev = self.t, self.x
        self.t, self.x = t, float(x)
        return True

    def sample(self, t: float) -> tuple[float, float]:
        """``(x, age)`` at time ``t`` [s], as :func:`resample_zoh` (age inf before any
        sample)."""
        if self.t <= t + TIME_SLACK_S:
            t_k, x = self.t, self.x
        elif self.t_prev <= t + TIME_SLACK_S:
            t_k, x = self.t_prev, self.x_prev
        else:
            return math.nan, math.inf
        if t_k == -math.inf:
            return math.nan, math.inf
        age = max(t - t_k, 0.0)
        return (math.nan if age > self.max_age else x), age
