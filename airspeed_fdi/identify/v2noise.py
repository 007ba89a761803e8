"""The noise parameters of diagnoser v2 from fault-free residuals (docs/v2-design.md §6).

What ``detection = "v2"`` needs besides the AR(2) whitening ``r<i>_ar1, r<i>_ar2`` (Fig. 8),
from the residuals R1..R3 of a diagnoser run with no alarm and no hold and from the logged
airspeeds, on settled fault-free samples:

* ``r<i>_sigma`` [m/s]: the H0 scale of the Huber GLRs, 1.4826 MAD of the whitened residual
  e_k = r_k - a_1 r_{k-1} - a_2 r_{k-2} (the MAD of a Gaussian is 0.6745 sigma);
* ``v2_gust_p_ref`` [m/s]: the reference of the floating thresholds, a robust std of the
  pitot's first differences d, sqrt(median(d^2) / median(chi2_1)) (median(chi2_1) = 0.4549);
* ``clog_ratio`` [1]: the fault-free ratio of the pitot's to the GPS ground speed's
  variability in the clog channel, median |differences of 1-s means| of the pitot over
  that of the GPS ground speed (blocks of ``clog_block_s``).

:func:`fit_v2_noise` is the one home of this procedure: ``airspeed-fdi fit`` (a v2 base) and
``examples/calibrate_v2.py`` (the Banshee preset) both call it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

RESIDUALS = ("r1", "r2", "r3")
MAD_TO_SIGMA = 1.4826  #: 1 / Phi^-1(3/4): sigma of a Gaussian from its MAD
AR_ORDER = 2
MIN_SAMPLES = 100  #: fewer settled samples than this: a value is not fitted
MIN_BLOCKS = 20  #: fewer block-mean differences than this: clog_ratio is not fitted
DIGITS = 4  #: values are rounded to this many decimals (as the shipped file)


@dataclass
class V2NoiseFit:
    """The fitted values and what each rests on."""

    values: dict[str, float]  #: config field -> value (the AR fields only if fitted here)
    #: config field -> {"samples": n, "hours": h, "from": what it was computed from}
    basis: dict[str, dict[str, Any]] = field(default_factory=dict)

    def lines(self) -> list[str]:
        """One line per value (the fit report's text)."""
        unit = {"clog_ratio": ""}
        out = []
        for k, v in self.values.items():
            if "_ar" in k:
                continue
            b = self.basis[k]
            out.append(f"  {k} = {v:.4g}{unit.get(k, ' m/s')} ({b['from']}; {b['samples']} "
                       f"samples, {b['hours']:.2f} h)")
        return out


def contiguous_runs(mask: np.ndarray) -> list[slice]:
    """The runs of consecutive True samples of ``mask`` as slices."""
    m = np.concatenate(([False], np.asarray(mask, bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [slice(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def whiten(r: np.ndarray, ar: Sequence[float]) -> np.ndarray:
    """e_k = r_k - sum_i a_i r_{k-i}, the first ``len(ar)`` samples passed through (as
    :class:`airspeed_fdi.whitening.ARWhitener` run from its reset)."""
    r = np.asarray(r, float)
    e = r.copy()
    p = len(ar)
    for i, a in enumerate(ar):
        e[p:] = e[p:] - float(a) * r[p - i - 1:r.size - i - 1]
    return e


def _round(x: float) -> float:
    v = round(float(x), DIGITS)
    return v if v > 0.0 else float(f"{x:.{DIGITS}g}")


def fit_v2_noise(segments: Sequence[Mapping[str, np.ndarray]], dt: float, block_s: float,
                 ar: Mapping[str, Sequence[float]] | None = None) -> V2NoiseFit:
    """The v2 noise parameters (module docstring) from fault-free segments.

    Args:
        segments: runs of consecutive settled fault-free samples (alarm and hold off),
            each a dict of equal-length arrays ``r1, r2, r3`` [m/s] (the diagnoser's
            residuals), ``v_pitot``, ``v_gps`` [m/s]; differences are taken inside a
            segment only.
        dt: sample time [s] (for the hours reported).
        block_s: block of the clog channel's means [s] (``clog_block_s``).
        ar: residual -> its AR(2) whitening (a_1, a_2); a residual not given gets the
            least-squares fit of its pooled segments (:func:`airspeed_fdi.whitening.fit_ar`),
            returned among the values as ``r<i>_ar1, r<i>_ar2``.

    ValueError names the value that the segments are too short for.
    """
    from scipy import stats

    from airspeed_fdi.whitening import fit_ar

    segs = [{k: np.asarray(v, float) for k, v in s.items()} for s in segments]
    segs = [s for s in segs if s["v_pitot"].size]
    n = sum(s["v_pitot"].size for s in segs)
    hours = n * dt / 3600.0
    values: dict[str, float] = {}
    basis: dict[str, dict[str, Any]] = {}
    for r in RESIDUALS:
        x = np.concatenate([s[r] for s in segs]) if segs else np.zeros(0)
        if x.size < MIN_SAMPLES or not np.all(np.isfinite(x)):
            raise ValueError(f"{r}_sigma: needs {MIN_SAMPLES} finite settled fault-free "
                             f"samples of {r}, got {int(np.isfinite(x).sum())}")
        given = None if ar is None else ar.get(r)
        if given is None:
            a = [float(v) for v in fit_ar(x, AR_ORDER)]
            values[f"{r}_ar1"], values[f"{r}_ar2"] = round(a[0], DIGITS), round(a[1], DIGITS)
            for j in (1, 2):
                basis[f"{r}_ar{j}"] = {"samples": int(x.size), "hours": hours,
                                       "from": f"least-squares AR(2) of {r}"}
        else:
            a = [float(v) for v in given]
        e = np.concatenate([whiten(s[r], a) for s in segs])
        values[f"{r}_sigma"] = _round(MAD_TO_SIGMA * np.median(np.abs(e - np.median(e))))
        basis[f"{r}_sigma"] = {"samples": int(e.size), "hours": hours,
                               "from": f"1.4826 MAD of the AR(2)-whitened {r}"}
    d = np.concatenate([np.diff(s["v_pitot"]) for s in segs])
    d = d[np.isfinite(d)]
    if d.size < MIN_SAMPLES:
        raise ValueError(f"v2_gust_p_ref: needs {MIN_SAMPLES} first differences of v_pitot "
                         f"in settled fault-free stretches, got {d.size}")
    p_ref = math.sqrt(float(np.median(d * d)) / stats.chi2.median(1))
    if not p_ref > 0.0:
        raise ValueError("v2_gust_p_ref: the pitot's first differences are all zero (a "
                         "quantised or frozen airspeed?); give it with --known "
                         "v2_gust_p_ref=...")
    values["v2_gust_p_ref"] = _round(p_ref)
    basis["v2_gust_p_ref"] = {"samples": int(d.size), "hours": hours,
                              "from": "robust std of the pitot's first differences"}
    block = max(1, int(round(block_s / dt)))
    spread: dict[str, list[np.ndarray]] = {"v_pitot": [], "v_gps": []}
    for s in segs:
        nb = s["v_pitot"].size // block
        for name, parts in spread.items():
            means = s[name][:nb * block].reshape(nb, block).mean(axis=1)
            parts.append(np.diff(means))
    diffs = {k: np.concatenate(v) if v else np.zeros(0) for k, v in spread.items()}
    if diffs["v_gps"].size < MIN_BLOCKS:
        raise ValueError(f"clog_ratio: needs {MIN_BLOCKS} differences of {block_s:g}-s means "
                         f"in settled fault-free stretches, got {diffs['v_gps'].size}")
    num, den = (float(np.median(np.abs(diffs[k]))) for k in ("v_pitot", "v_gps"))
    if not (num > 0.0 and den > 0.0):
        raise ValueError(f"clog_ratio: the {block_s:g}-s means of "
                         f"{'v_pitot' if not num > 0 else 'v_gps'} do not change (a frozen "
                         "or quantised signal?); give it with --known clog_ratio=...")
    values["clog_ratio"] = _round(num / den)
    basis["clog_ratio"] = {"samples": int(diffs["v_gps"].size), "hours": hours,
                           "from": f"median |differences of {block_s:g}-s means| of "
                                   "v_pitot over v_gps"}
    return V2NoiseFit(values, basis)
