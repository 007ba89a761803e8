"""ROC curves from compact per-flight summaries: P_D against false alarms per hour.

A method's thresholds are swept by one common scale ``c`` on its normalised score (for a
scheme: all of its thresholds ``gamma_i`` at once, i.e. ``c`` on the combined score of
:func:`airspeed_fdi.campaign.runner.scheme_scores`; for a baseline: ``c`` on its trip
score).  From the summaries alone:

* false alarms at ``c`` = the number of runs of consecutive 60-s fault-free blocks whose
  score maximum reaches ``c`` (an up-crossing of ``c`` at the blocks' resolution: one
  alarm per excursion, as the latch makes it; excursions less than a block apart merge),
  per fault-free hour (the older summaries: the fault-free score episodes above a low
  level whose maximum reaches ``c``);
* P_D at ``c`` = the fraction of fault flights whose score reaches ``c`` inside the
  detection window (``h1w``) and was below ``c`` just before the onset (``pre``: else the
  alarm is already up and nothing new is detected).

So 600 h cost a few kB per flight, however long.  The sweep is of the score recorded at the
shipped thresholds: it ignores the hold feedback (the estimators are held at
``hold_fraction * gamma_i``, so a scheme re-run at ``c * gamma_i`` would hold later, absorb
a little more of a slow fault and reach slightly lower scores for c > 1, higher for c < 1);
the shipped operating point (c = 1) is exact, the rest of the curve an approximation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from airspeed_fdi.campaign.stats import EPISODE_LEVEL

#: false-alarm rates [1/h] where the ROC curves are compared (the issue's 0.01 ... 1 per hour)
FA_GRID = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
MAX_POINTS = 400  #: fault-free thresholds kept per curve (exact below this, quantiles above)
TOP_EXACT = 200  #: the largest fault-free maxima always kept exactly


def crossing_floors(block_maxima: np.ndarray) -> np.ndarray:
    """For one flight's consecutive block maxima b_j: the floor f_j = b_{j-1} (-inf for
    the first block), so that the runs of blocks reaching a threshold c are the blocks
    with f_j < c <= b_j (an up-crossing at the blocks' resolution)."""
    b = np.asarray(block_maxima, float)
    return np.concatenate([[-np.inf], b[:-1]]) if b.size else np.zeros(0)


def _count(peaks: np.ndarray, floors: np.ndarray, values: np.ndarray) -> np.ndarray:
    """#{k: floors_k < c <= peaks_k} for every c in ``values``."""
    return ((peaks[None, :] >= values[:, None]) & (floors[None, :] < values[:, None])).sum(
        axis=1)


def roc_curve(episode_maxima: np.ndarray, hours: float, window_maxima: np.ndarray,
              pre_onset: np.ndarray | None = None, floors: np.ndarray | None = None
              ) -> dict[str, list[float]]:
    """The ROC of one method: threshold scale c, false alarms per hour and P_D at each c.

    ``episode_maxima``: pooled fault-free episode (or block) maxima of the score, each a
    false alarm at every c up to it, or only for c above its ``floors`` entry (blocks: the
    previous block's maximum, :func:`crossing_floors`); ``hours``: their
    fault-free exposure [h]; ``window_maxima``: one score maximum in the detection window
    per fault flight (NaN = no sample in the window: never detected); ``pre_onset``: each
    flight's score maximum just before the onset (a flight counts as detected at ``c`` only
    if ``pre_onset < c <= window maximum``: an alarm already up at the onset is no new
    detection; None = no such flight).  The thresholds are
    every distinct value of both sets (the curve's corners; only above ``EPISODE_LEVEL``,
    below which fault-free episodes are not recorded); the fault-free ones thinned to
    :data:`MAX_POINTS` quantiles if there are more, the :data:`TOP_EXACT` largest kept
    exactly.
    """
    ep = np.asarray(episode_maxima, float)
    fl = (np.full(ep.size, -np.inf) if floors is None
          else np.nan_to_num(np.asarray(floors, float), nan=-np.inf))
    keep = np.isfinite(ep)
    ep, fl = ep[keep], fl[keep]
    h1 = np.asarray(window_maxima, float)
    n = h1.size
    h1 = np.where(np.isfinite(h1), h1, -np.inf)
    pre = (np.full(n, -np.inf) if pre_onset is None else
           np.nan_to_num(np.asarray(pre_onset, float), nan=-np.inf))
    def usable(v: np.ndarray) -> np.ndarray:
        v = np.unique(v[np.isfinite(v)])
        return v[v > EPISODE_LEVEL]  # below it episodes are not recorded

    values = usable(np.concatenate([ep, fl]))
    if values.size > MAX_POINTS:
        # thinned to quantiles, but the largest fault-free values exactly: the low-rate
        # end of the curve (between the largest fault-free maxima, and above the largest,
        # no false alarm) is what the comparison at 0.01-1 per hour reads
        values = np.concatenate([np.quantile(values, np.linspace(0, 1, MAX_POINTS)),
                                 values[-TOP_EXACT:]])
    # the fault flights' values exactly: every corner of P_D
    values = usable(np.concatenate([values, h1, pre]))
    if values.size == 0 or hours <= 0:
        return {"threshold": [], "false_alarm_per_hour": [], "p_detect": [], "hours": hours,
                "flights": int(n)}
    fa = _count(ep, fl, values) / hours
    pd = _count(h1, pre, values) / n if n else np.full(values.size, np.nan)
    return {"threshold": values.tolist(), "false_alarm_per_hour": fa.tolist(),
            "p_detect": pd.tolist(), "hours": float(hours), "flights": int(n)}


def pd_at_fa(curve: dict[str, list[float]], fa_levels: Sequence[float] = FA_GRID
             ) -> list[float]:
    """The best P_D with at most each false-alarm rate (the ROC's upper envelope); 0 if no
    swept threshold gets that low, NaN without fault flights."""
    fa = np.asarray(curve["false_alarm_per_hour"], float)
    pd = np.asarray(curve["p_detect"], float)
    out = []
    for f in fa_levels:
        ok = fa <= f * (1 + 1e-12)
        out.append(float(np.nanmax(pd[ok])) if ok.any() and np.isfinite(pd[ok]).any()
                   else (float("nan") if curve.get("flights", 1) == 0 else 0.0))
    return out


def dominates(a: dict[str, list[float]], b: dict[str, list[float]],
              fa_levels: Sequence[float] = FA_GRID) -> bool:
    """True if curve ``a`` is at or above ``b`` at every false-alarm rate of ``fa_levels``."""
    pa, pb = pd_at_fa(a, fa_levels), pd_at_fa(b, fa_levels)
    return all(x >= y for x, y in zip(pa, pb, strict=True))


def roc_point(episode_maxima: np.ndarray, hours: float, window_maxima: np.ndarray,
              scale: float = 1.0, pre_onset: np.ndarray | None = None,
              floors: np.ndarray | None = None) -> tuple[float, float]:
    """(false alarms per hour, P_D) at one threshold scale (1 = the shipped thresholds)."""
    ep = np.asarray(episode_maxima, float)
    fl = (np.full(ep.size, -np.inf) if floors is None
          else np.nan_to_num(np.asarray(floors, float), nan=-np.inf))
    h1 = np.nan_to_num(np.asarray(window_maxima, float), nan=-np.inf)
    pre = (np.full(h1.size, -np.inf) if pre_onset is None else
           np.nan_to_num(np.asarray(pre_onset, float), nan=-np.inf))
    fa = float(np.sum((ep >= scale) & (fl < scale))) / hours if hours > 0 else float("nan")
    pd = float(np.mean((h1 >= scale) & (pre < scale))) if h1.size else float("nan")
    return fa, pd
