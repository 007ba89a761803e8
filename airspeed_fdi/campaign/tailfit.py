"""Thresholds from the upper tail of block maxima: GPD over a high quantile, or Gumbel.

The fault-free statistic of a detector is strongly dependent from sample to sample, so its
threshold is designed on the maxima M of consecutive blocks of ``block_s`` (60 s): a false
alarm per hour of ``rate`` is, at most one per block, a per-block exceedance probability

    p = rate * block_s / 3600.

The upper tail of M is modelled (Coles 2001, ch. 3-4) either as

* **GPD** (peaks over threshold): above u = the ``quantile``-th quantile of M,
  P(M > x) = zeta_u (1 + xi (x - u) / sigma)^(-1/xi), zeta_u = P(M > u), so the threshold
  is x_p = u + sigma / xi ((p / zeta_u)^(-xi) - 1) (u + sigma ln(zeta_u / p) for xi = 0);
* **Gumbel** (block maxima, all of them): P(M > x) = 1 - exp(-exp(-(x - mu) / beta)),
  x_p = mu - beta ln(-ln(1 - p)), the maximum-likelihood (mu, beta) of
  :func:`airspeed_fdi.thresholds.gumbel_fit`.

The fit check is a Kolmogorov-Smirnov distance of each model's conditional distribution
above u against the blocks above u (the part of the tail that sets the threshold); "auto"
takes the model with the smaller distance.  (Its p-value treats the fitted parameters as
known, so it is optimistic: a small p-value is a clear misfit, a large one no proof.)

The threshold's 95 % interval is a bootstrap over whole flights (the blocks of one flight
are dependent: patches last minutes), refitting the chosen model each time.  With
``confidence`` the threshold used is that quantile of the bootstrap distribution instead of
the point estimate: a one-sided upper confidence bound on the level of the target rate (the
point estimate of a tail fit to ~50 h of blocks, extrapolated to a return period of
thousands of hours, is as likely too low as too high; too low is a false-alarm rate above
its target).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MODELS = ("gpd", "gumbel")
MIN_EXCESSES = 10  #: fewer blocks above u than this: GPD not fitted


def block_probability(rate_per_hour: float, block_s: float) -> float:
    """Per-block exceedance probability of ``rate_per_hour`` false alarms (one per block
    at most) with blocks of ``block_s`` seconds."""
    if not (rate_per_hour > 0 and block_s > 0):
        raise ValueError(f"block_probability: rate {rate_per_hour!r}/h and block {block_s!r}"
                         " s must be > 0")
    return min(rate_per_hour * block_s / 3600.0, 0.5)


def gpd_fit(excesses: np.ndarray) -> tuple[float, float]:
    """Maximum-likelihood (xi, sigma) of the generalized Pareto distribution of ``excesses``
    (x - u > 0), location 0."""
    from scipy.stats import genpareto

    y = np.asarray(excesses, float)
    if y.size < MIN_EXCESSES or not np.ptp(y) > 0:
        raise ValueError(f"gpd_fit: needs >= {MIN_EXCESSES} distinct excesses, got {y.size}")
    xi, _, sigma = genpareto.fit(y, floc=0.0)
    return float(xi), float(sigma)


def gpd_quantile(u: float, xi: float, sigma: float, zeta: float, p: float) -> float:
    """The level exceeded with probability ``p`` by a GPD tail above ``u`` (``zeta`` =
    P(M > u))."""
    if abs(xi) < 1e-9:
        return u + sigma * math.log(zeta / p)
    return u + sigma / xi * ((p / zeta) ** (-xi) - 1.0)


def gpd_survival(x: np.ndarray, u: float, xi: float, sigma: float, zeta: float
                 ) -> np.ndarray:
    """P(M > x) of the GPD tail (for x >= u)."""
    y = np.maximum(np.asarray(x, float) - u, 0.0)
    if abs(xi) < 1e-9:
        return zeta * np.exp(-y / sigma)
    z = np.maximum(1.0 + xi * y / sigma, 0.0)
    with np.errstate(divide="ignore"):
        return zeta * np.where(z > 0, z ** (-1.0 / xi), 0.0)


def gumbel_quantile(mu: float, beta: float, p: float) -> float:
    """The level exceeded with probability ``p`` by a Gumbel (maximum) distribution."""
    return mu - beta * math.log(-math.log1p(-p))


def gumbel_survival(x: np.ndarray, mu: float, beta: float) -> np.ndarray:
    return -np.expm1(-np.exp(-(np.asarray(x, float) - mu) / beta))


@dataclass
class TailFit:
    """One detector's tail fit and the threshold it gives (see the module docstring)."""

    model: str  #: "gpd" or "gumbel": the model the threshold comes from
    threshold: float  #: level exceeded with per-block probability ``p``
    p_block: float
    u: float  #: the GPD threshold (quantile of the block maxima)
    zeta: float  #: P(M > u)
    n_blocks: int
    params: dict[str, dict[str, float]] = field(default_factory=dict)  #: model -> params
    ks: dict[str, dict[str, float]] = field(default_factory=dict)  #: model -> {D, p}
    thresholds: dict[str, float] = field(default_factory=dict)  #: model -> x_p
    ci95: tuple[float, float] = (math.nan, math.nan)
    empirical_max: float = math.nan
    point: float = math.nan  #: the point estimate x_p of the chosen model
    confidence: float | None = None  #: the bootstrap quantile taken as threshold, if any

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "threshold": self.threshold, "p_block": self.p_block,
                "u": self.u, "zeta": self.zeta, "n_blocks": self.n_blocks,
                "params": self.params, "ks": self.ks, "thresholds": self.thresholds,
                "ci95": list(self.ci95), "empirical_max": self.empirical_max,
                "point": self.point, "confidence": self.confidence}


def _ks(tail: np.ndarray, survival: Any, s_u: float) -> dict[str, float]:
    """KS distance of the blocks above u against a model's conditional distribution."""
    from scipy.stats import kstest

    if tail.size < 2 or not s_u > 0:
        return {"D": math.nan, "p": math.nan}
    res = kstest(tail, lambda x: 1.0 - np.asarray(survival(x)) / s_u)
    return {"D": float(res.statistic), "p": float(res.pvalue)}


def _fit_models(m: np.ndarray, p: float, quantile: float) -> tuple[dict, dict, dict, float,
                                                                   float]:
    from airspeed_fdi.thresholds import gumbel_fit

    u = float(np.quantile(m, quantile))
    tail = m[m > u]
    zeta = tail.size / m.size
    params: dict[str, dict[str, float]] = {}
    thresholds: dict[str, float] = {}
    ks: dict[str, dict[str, float]] = {}
    if tail.size >= MIN_EXCESSES and np.ptp(tail) > 0:
        xi, sigma = gpd_fit(tail - u)
        params["gpd"] = {"xi": xi, "sigma": sigma}
        thresholds["gpd"] = gpd_quantile(u, xi, sigma, zeta, p)
        ks["gpd"] = _ks(tail, lambda x: gpd_survival(x, u, xi, sigma, zeta), zeta)
    if m.size >= 2 and np.ptp(m) > 0:
        mu, beta = gumbel_fit(m)
        params["gumbel"] = {"mu": mu, "beta": beta}
        thresholds["gumbel"] = gumbel_quantile(mu, beta, p)
        s_u = float(gumbel_survival(np.array([u]), mu, beta)[0])
        ks["gumbel"] = _ks(tail, lambda x: gumbel_survival(x, mu, beta), s_u)
    return params, thresholds, ks, u, zeta


def _choose(model: str, ks: dict[str, dict[str, float]], name: str) -> str:
    if model != "auto":
        if model not in ks:
            raise ValueError(f"{name}: the {model} tail cannot be fitted (too few distinct "
                             "block maxima)")
        return model
    usable = {k: v["D"] for k, v in ks.items() if math.isfinite(v["D"])}
    if not usable:
        raise ValueError(f"{name}: no tail model could be fitted (too few distinct block "
                         "maxima)")
    return min(usable, key=usable.get)


def fit_tail(maxima_per_flight: Sequence[np.ndarray], p_block: float, model: str = "auto",
             quantile: float = 0.9, bootstrap: int = 200, seed: int = 0,
             name: str = "statistic", confidence: float | None = None) -> TailFit:
    """Tail fit of pooled block maxima and the threshold exceeded with ``p_block``.

    ``maxima_per_flight``: each flight's block maxima (pooled over the flights: the
    mixture of their conditions, weighted by their blocks); ``model``: "auto", "gpd" or
    "gumbel"; ``quantile``: the GPD threshold u; ``bootstrap``: resamples of whole flights
    for the 95 % interval (0: none); ``name`` names the statistic in errors;
    ``confidence``: the threshold is this quantile of the bootstrap thresholds (never below
    the point estimate), else the point estimate.  ValueError when ``confidence`` is given
    and fewer than half the resamples (or fewer than 10) could be fitted.
    """
    if model not in ("auto", *MODELS):
        raise ValueError(f"{name}: tail model {model!r} is not auto, gpd or gumbel")
    if not 0.0 < p_block < 1.0:
        raise ValueError(f"{name}: p_block {p_block!r} must lie in (0, 1)")
    flights = [np.asarray(x, float)[np.isfinite(np.asarray(x, float))]
               for x in maxima_per_flight]
    flights = [x for x in flights if x.size]
    if not flights:
        raise ValueError(f"{name}: no finite block maxima")
    m = np.concatenate(flights)
    params, thresholds, ks, u, zeta = _fit_models(m, p_block, quantile)
    chosen = _choose(model, ks, name)
    fit = TailFit(model=chosen, threshold=float(thresholds[chosen]), p_block=p_block, u=u,
                  zeta=zeta, n_blocks=int(m.size), params=params, ks=ks,
                  thresholds=thresholds, empirical_max=float(m.max()),
                  point=float(thresholds[chosen]), confidence=confidence)
    if bootstrap > 0 and len(flights) >= 2:
        rng = np.random.default_rng(seed)
        draws = []
        for _ in range(bootstrap):
            pick = rng.integers(0, len(flights), len(flights))
            mb = np.concatenate([flights[i] for i in pick])
            try:
                _, tb, _, _, _ = _fit_models(mb, p_block, quantile)
            except (ValueError, FloatingPointError):
                continue
            if chosen in tb and math.isfinite(tb[chosen]):
                draws.append(tb[chosen])
        if len(draws) >= max(10, bootstrap // 2):
            lo, hi = np.percentile(draws, [2.5, 97.5])
            fit.ci95 = (float(lo), float(hi))
            if confidence is not None:
                bound = float(np.percentile(draws, 100.0 * confidence))
                fit.threshold = max(fit.point, bound)
    if confidence is not None and not math.isfinite(fit.ci95[0]):
        raise ValueError(f"{name}: threshold confidence {confidence:g} needs a bootstrap "
                         f"of >= 2 flights with >= half of {bootstrap} resamples fitted")
    return fit
