"""Where a flight's turbulence is: the patch truth of a flight and masks inside/outside patches.

The simulator's patchy turbulence (:class:`airspeed_fdi.plant.wind.Turbulence`) multiplies the
nominal Dryden components of the level by a common envelope e(t) = exp(lambda z - lambda^2),
z a unit Gauss-Markov process of correlation length ``patch_length_m``. Each flight's truth
carries, per telemetry sample (the disturbance the dynamics saw at that sample):

* ``turbulence_u``, ``turbulence_v``, ``turbulence_w`` [m/s]: the Dryden components (path
  axes, after the envelope; the 1-cos gusts are not included);
* ``turbulence_envelope`` [1]: e(t), 1 = the nominal intensity of the level (1 throughout
  without patches or without turbulence);
* ``turbulence_sigma_u`` [m/s]: the local longitudinal intensity e(t) sigma_u;
* ``in_patch`` (bool): **inside a patch = e(t) > 2**, the local intensity more than twice the
  nominal sigma of the level (:data:`PATCH_ENVELOPE`). With lambda = 0.8 that is z > 1.67,
  4.8 % of the time in the long run.

:func:`patch_masks` turns a truth table into the sample masks an evaluation reports figures
on ("inside patch" / "outside patch", optionally with a guard time around each patch kept
out of both); :func:`patch_intervals` lists the patches as (start, end) times;
:func:`envelope_exceedance` is the long-run fraction of time above an envelope value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: inside a patch: envelope above this (local intensity > 2 x the level's nominal sigma)
PATCH_ENVELOPE = 2.0
#: the per-sample disturbance truth added to every flight, in this order
DISTURBANCE_TRUTH_KEYS = ("turbulence_u", "turbulence_v", "turbulence_w",
                          "turbulence_envelope", "turbulence_sigma_u", "in_patch")


def disturbance_truth(tu: float, tv: float, tw: float, envelope: float,
                      sigma_u: float) -> dict[str, float | bool]:
    """The disturbance truth of one sample (see module docstring); ``sigma_u`` [m/s] is the
    level's nominal longitudinal intensity (scale included)."""
    return {"turbulence_u": tu, "turbulence_v": tv, "turbulence_w": tw,
            "turbulence_envelope": envelope, "turbulence_sigma_u": envelope * sigma_u,
            "in_patch": envelope > PATCH_ENVELOPE}


def disturbance_truth_columns(tu: np.ndarray, tv: np.ndarray, tw: np.ndarray,
                              envelope: np.ndarray, sigma_u: float) -> dict[str, np.ndarray]:
    """:func:`disturbance_truth` for whole columns (the same values element by element)."""
    env = np.asarray(envelope, dtype=float)
    return {"turbulence_u": np.asarray(tu, dtype=float),
            "turbulence_v": np.asarray(tv, dtype=float),
            "turbulence_w": np.asarray(tw, dtype=float),
            "turbulence_envelope": env, "turbulence_sigma_u": env * sigma_u,
            "in_patch": env > PATCH_ENVELOPE}


@dataclass(frozen=True)
class PatchMasks:
    """Sample masks of one flight: ``inside`` a patch, ``outside`` (beyond the guard time of
    every patch), and the ``guard`` samples that are neither. Together they cover the flight."""

    inside: np.ndarray
    outside: np.ndarray
    guard: np.ndarray

    @property
    def inside_fraction(self) -> float:
        """Fraction of the samples inside patches."""
        return float(np.mean(self.inside)) if self.inside.size else 0.0


def _column(truth: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    if key not in truth:
        raise ValueError(f"truth has no signal {key!r} (flights simulated by "
                         "airspeed_fdi.plant carry it; give a truth table with it)")
    return np.asarray(truth[key])


def patch_masks(truth: Mapping[str, np.ndarray], threshold: float = PATCH_ENVELOPE,
                guard_s: float = 0.0) -> PatchMasks:
    """Masks inside / outside turbulence patches from a flight's truth.

    ``truth`` needs ``time`` [s] and ``turbulence_envelope`` [1]; inside = envelope >
    ``threshold`` (default 2: intensity more than twice the level's nominal sigma).
    ``guard_s`` [s]: samples within this time of an inside sample are left out of
    ``outside`` (they go to ``guard``), so "outside" figures are not those of a patch's edge.
    """
    if not (threshold > 0.0 and math.isfinite(threshold)):
        raise ValueError(f"patch_masks threshold: must be a positive envelope factor, got "
                         f"{threshold!r}")
    if not (guard_s >= 0.0 and math.isfinite(guard_s)):
        raise ValueError(f"patch_masks guard_s: must be >= 0 s, got {guard_s!r}")
    env = _column(truth, "turbulence_envelope").astype(float)
    t = _column(truth, "time").astype(float)
    if env.shape != t.shape:
        raise ValueError(f"truth signals 'time' and 'turbulence_envelope' differ in length "
                         f"({t.size} and {env.size})")
    inside = env > threshold
    near = inside.copy()
    if guard_s > 0.0 and inside.any():
        for start, end in _runs(t, inside):
            near |= (t >= start - guard_s) & (t <= end + guard_s)
    outside = ~near
    return PatchMasks(inside=inside, outside=outside, guard=near & ~inside)


def _runs(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(first, last) time of each maximal run of true samples."""
    if not mask.any():
        return []
    m = mask.astype(np.int8)
    edges = np.diff(np.concatenate(([0], m, [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def patch_intervals(time: np.ndarray, inside: np.ndarray, merge_gap_s: float = 0.0,
                    ) -> list[tuple[float, float]]:
    """Patches as (start, end) [s]: runs of ``inside`` samples, runs separated by less than
    ``merge_gap_s`` merged (the envelope is rough and chatters across its threshold).

    A patch of one sample has start == end; its duration is counted as one sample period
    by :func:`patch_durations`.
    """
    if merge_gap_s < 0.0:
        raise ValueError(f"patch_intervals merge_gap_s: must be >= 0 s, got {merge_gap_s!r}")
    runs = _runs(np.asarray(time, dtype=float), np.asarray(inside, dtype=bool))
    merged: list[tuple[float, float]] = []
    for start, end in runs:
        if merged and start - merged[-1][1] < merge_gap_s:
            merged[-1] = (merged[-1][0], end)
        else:
            merged.append((start, end))
    return merged


def envelope_exceedance(ratio: float, intermittency: float) -> float:
    """Long-run fraction of time the envelope exp(lambda z - lambda^2) exceeds ``ratio``
    (z unit Gaussian): P(z > (ln ratio + lambda^2) / lambda); lambda = 0 is the constant 1.

    E.g. ``envelope_exceedance(2.0, 0.8)`` = 0.048, the long-run time inside patches.
    """
    if not ratio > 0.0:
        raise ValueError(f"envelope_exceedance ratio: must be > 0, got {ratio!r}")
    if intermittency <= 0.0:
        return 1.0 if ratio < 1.0 else 0.0
    lam = intermittency
    return 0.5 * math.erfc((math.log(ratio) + lam * lam) / lam / math.sqrt(2.0))


def patch_durations(intervals: list[tuple[float, float]], sample_time_s: float
                    ) -> np.ndarray:
    """Durations [s] of ``intervals`` (end - start + one sample period)."""
    return np.array([end - start + sample_time_s for start, end in intervals], dtype=float)
