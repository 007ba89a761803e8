"""Threshold design from fault-free GLRT statistics, Section VIII-B, equations (43)-(44).

The fault-free (H0) statistic L_G is modelled by the two-parameter Weibull distribution (43)
``P(x; b_w, k_w) = 1 - exp(-(x / b_w)^k_w)`` (location 0); the threshold for a false-alarm
probability per sample follows from the right tail (44)
``gamma = b_w (-ln P_FA)^(1 / k_w)``.  Per-hour rates assume independent samples:
``p_hour = 1 - (1 - p_sample)^(3600 / dt)``.  Flights are pooled by dividing each flight's
statistics by its own ``b_w`` (Fig. 10 discussion).  Detection probability under H1 is
estimated with a right-skewed Gumbel fit (Section VIII-B of the paper's H1 analysis) or
empirically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

SECONDS_PER_HOUR = 3600.0
CONDITIONS = ("worst", "mean")
DETECTION_METHODS = ("gumbel", "empirical")


def _positive_samples(samples: object, name: str = "samples") -> np.ndarray:
    x = np.asarray(samples, dtype=float).ravel()
    if x.size == 0:
        raise ValueError(f"{name}: empty sample")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: values must be finite")
    if np.any(x <= 0.0):
        raise ValueError(f"{name}: values must be > 0 (Weibull with location 0)")
    if x.size < 2 or np.all(x == x[0]):
        raise ValueError(f"{name}: need at least two distinct values")
    return x


def _probability(p: float, name: str) -> float:
    p = float(p)
    if not 0.0 < p < 1.0:
        raise ValueError(f"{name}: must be in (0, 1), got {p!r}")
    return p


def _weibull_profile(k: float, logx: np.ndarray, mean_logx: float) -> float:
    """Profile score for k: sum x^k ln x / sum x^k - 1/k - mean(ln x) (increasing in k)."""
    a = k * (logx - logx.max())  # x^k / max(x)^k, overflow-safe
    w = np.exp(a)
    return float(np.dot(w, logx) / np.sum(w)) - 1.0 / k - mean_logx


def weibull_fit(samples: object) -> tuple[float, float]:
    """Maximum-likelihood (b_w, k_w) of the two-parameter Weibull (43), location 0.

    Solves the profile likelihood equation for the shape k_w with a bracketed root finder
    (Brent), then ``b_w = (mean x^k_w)^(1/k_w)``.

    Args:
        samples: positive observations (e.g. fault-free GLRT statistics, dimensionless).

    Returns:
        (b_w, k_w): scale (unit of ``samples``) and shape (dimensionless).

    Raises:
        ValueError: empty, non-finite, non-positive or constant ``samples``.
    """
    x = _positive_samples(samples)
    logx = np.log(x)
    mean_logx = float(logx.mean())
    lo, hi = 1.0, 1.0
    while _weibull_profile(lo, logx, mean_logx) > 0.0:
        lo *= 0.5
    while _weibull_profile(hi, logx, mean_logx) < 0.0:
        hi *= 2.0
    k = brentq(_weibull_profile, lo, hi, args=(logx, mean_logx), xtol=1e-14, rtol=1e-14)
    lmax = float(logx.max())
    # b = (mean x^k)^(1/k), computed relative to max(x)
    b = math.exp(lmax + math.log(float(np.mean(np.exp(k * (logx - lmax))))) / k)
    return b, float(k)


class WeibullFitCI(NamedTuple):
    """Weibull MLE with Wald confidence intervals (log-parameter scale)."""

    b_w: float
    k_w: float
    b_lo: float
    b_hi: float
    k_lo: float
    k_hi: float
    level: float


def _weibull_observed_info(x: np.ndarray, b: float, k: float) -> np.ndarray:
    """Observed information of (43)'s log-likelihood in (b, k)."""
    n = x.size
    lr = np.log(x / b)
    zk = np.exp(k * lr)  # (x / b)^k
    s_z, s_zl, s_zll = float(zk.sum()), float(np.dot(zk, lr)), float(np.dot(zk, lr * lr))
    h_bb = k / b**2 * (n - (k + 1.0) * s_z)
    h_kk = -n / k**2 - s_zll
    h_bk = -n / b + s_z / b + k / b * s_zl
    return -np.array([[h_bb, h_bk], [h_bk, h_kk]])


def weibull_fit_ci(samples: object, level: float = 0.99) -> WeibullFitCI:
    """Weibull MLE (43) with confidence intervals (Fig. 10 shows 99 % bounds).

    Wald intervals on ``log b_w`` and ``log k_w`` from the observed information (delta
    method), mapped back with ``exp``; the same construction as MATLAB's ``wblfit``.

    Args:
        samples: positive observations.
        level: two-sided confidence level in (0, 1).

    Returns:
        :class:`WeibullFitCI` (b in the unit of ``samples``).
    """
    level = _probability(level, "level")
    x = _positive_samples(samples)
    b, k = weibull_fit(x)
    from scipy.stats import norm  # here: scipy.stats takes 0.4 s to import

    cov = np.linalg.inv(_weibull_observed_info(x, b, k))
    zq = float(norm.ppf(0.5 + 0.5 * level))
    se_logb = math.sqrt(cov[0, 0]) / b  # delta method: var(log b) = var(b) / b^2
    se_logk = math.sqrt(cov[1, 1]) / k
    return WeibullFitCI(b, k, b * math.exp(-zq * se_logb), b * math.exp(zq * se_logb),
                        k * math.exp(-zq * se_logk), k * math.exp(zq * se_logk), level)


def _positive_param(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
    return value


def weibull_threshold(b_w: float, k_w: float, p_fa: float) -> float:
    """Threshold gamma for a per-sample false-alarm probability, (44).

    ``gamma = b_w (-ln P_FA)^(1 / k_w)`` (unit of b_w, i.e. of the statistic).
    """
    b_w = _positive_param(b_w, "b_w")
    k_w = _positive_param(k_w, "k_w")
    p_fa = _probability(p_fa, "p_fa")
    return b_w * (-math.log(p_fa)) ** (1.0 / k_w)  # (44)


def weibull_false_alarm(b_w: float, k_w: float, gamma: float) -> float:
    """Right tail Q(gamma; b_w, k_w) = exp(-(gamma / b_w)^k_w): P_FA per sample, (43)-(44)."""
    b_w = _positive_param(b_w, "b_w")
    k_w = _positive_param(k_w, "k_w")
    gamma = _positive_param(gamma, "gamma")
    return math.exp(-((gamma / b_w) ** k_w))


def _dt(dt: float) -> float:
    return _positive_param(dt, "dt")


def per_hour_to_per_sample(p_hour: float, dt: float) -> float:
    """Per-sample false-alarm probability from a per-hour one.

    Model: independent samples every ``dt`` seconds, at least one false alarm in an hour with
    probability ``p_hour = 1 - (1 - p)^(3600 / dt)``, so ``p = 1 - (1 - p_hour)^(dt / 3600)``.
    """
    p_hour = _probability(p_hour, "p_hour")
    return -math.expm1(math.log1p(-p_hour) * _dt(dt) / SECONDS_PER_HOUR)


def per_sample_to_per_hour(p_sample: float, dt: float) -> float:
    """Per-hour false-alarm probability ``1 - (1 - p_sample)^(3600 / dt)`` (dt in s)."""
    p_sample = _probability(p_sample, "p_sample")
    return -math.expm1(math.log1p(-p_sample) * SECONDS_PER_HOUR / _dt(dt))


def pool_scaled(samples_per_flight: Sequence[object]) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
    """Pool fault-free statistics of several flights by b_w scaling (Fig. 10).

    Each flight's statistics are divided by that flight's Weibull scale b_w, which leaves
    a homogeneous set when the shapes k_w agree.

    Returns:
        (pooled scaled samples, b_w per flight, k_w per flight).
    """
    if len(samples_per_flight) == 0:
        raise ValueError("samples_per_flight: no flights")
    scaled, bs, ks = [], [], []
    for i, s in enumerate(samples_per_flight):
        x = _positive_samples(s, f"samples_per_flight[{i}]")
        b, k = weibull_fit(x)
        scaled.append(x / b)
        bs.append(b)
        ks.append(k)
    return np.concatenate(scaled), np.array(bs), np.array(ks)


class ThresholdDesign(NamedTuple):
    """Result of :func:`design_threshold`."""

    gamma: float  #: threshold on the statistic
    b_w: float  #: scale used (worst or mean flight, times the pooled scale)
    k_w: float  #: shape of the pooled, scaled statistics
    p_sample: float  #: per-sample false-alarm probability
    b_ws: np.ndarray  #: per-flight scales
    k_ws: np.ndarray  #: per-flight shapes


def design_threshold(samples_per_flight: Sequence[object], p_hour: float, dt: float,
                     condition: str = "worst") -> ThresholdDesign:
    """Threshold for a per-hour false-alarm probability from several flights.

    The flights are pooled by b_w scaling (:func:`pool_scaled`); the pooled, scaled data give
    ``(b_p, k_p)`` (``b_p`` close to 1), and the threshold is (44) with scale
    ``b_cond * b_p``, ``b_cond`` the largest per-flight b_w (``"worst"``) or their mean
    (``"mean"``).

    Args:
        samples_per_flight: one sequence of fault-free statistics per flight.
        p_hour: false-alarm probability per hour of flight, in (0, 1).
        dt: sampling period T_s in s.
        condition: ``"worst"`` or ``"mean"``.
    """
    if condition not in CONDITIONS:
        raise ValueError(f"condition: {condition!r} is not one of {', '.join(CONDITIONS)}")
    p_sample = per_hour_to_per_sample(p_hour, dt)
    pooled, bs, ks = pool_scaled(samples_per_flight)
    b_p, k_p = weibull_fit(pooled)
    b_cond = float(bs.max() if condition == "worst" else bs.mean())
    b = b_cond * b_p
    return ThresholdDesign(weibull_threshold(b, k_p, p_sample), b, k_p, p_sample, bs, ks)


def _gumbel_profile(beta: float, x: np.ndarray, mean_x: float) -> float:
    """Profile score for the Gumbel scale: beta - mean(x) + sum x w / sum w (increasing)."""
    w = np.exp(-(x - x.min()) / beta)
    return beta - mean_x + float(np.dot(w, x) / np.sum(w))


def gumbel_fit(samples: object) -> tuple[float, float]:
    """Maximum-likelihood (mu, beta) of the right-skewed Gumbel (maximum-value) distribution.

    ``F(x) = exp(-exp(-(x - mu) / beta))``.  The profile equation
    ``beta = mean(x) - sum x exp(-x/beta) / sum exp(-x/beta)`` is solved with Brent's method
    (its left side minus right side is increasing in beta), then
    ``mu = -beta ln(mean exp(-x / beta))``.

    Returns:
        (mu, beta) in the unit of ``samples``.
    """
    x = np.asarray(samples, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("samples: empty sample")
    if not np.all(np.isfinite(x)):
        raise ValueError("samples: values must be finite")
    if x.size < 2 or np.all(x == x[0]):
        raise ValueError("samples: need at least two distinct values")
    mean_x = float(x.mean())
    hi = mean_x - float(x.min())  # profile(hi) >= 0
    lo = hi
    while _gumbel_profile(lo, x, mean_x) >= 0.0:
        lo *= 0.5
    beta = brentq(_gumbel_profile, lo, hi, args=(x, mean_x), xtol=1e-14 * hi, rtol=1e-14)
    xmin = float(x.min())
    mu = xmin - beta * math.log(float(np.mean(np.exp(-(x - xmin) / beta))))
    return float(mu), float(beta)


def detection_probability(h1_stats: object, threshold: float, method: str = "gumbel",
                          log_scale: bool = False) -> float:
    """Probability that the statistic exceeds ``threshold`` under H1 (decision L_G > gamma).

    Args:
        h1_stats: statistics observed while the fault is present.
        threshold: gamma (unit of the statistic).
        method: ``"gumbel"`` (right tail of a Gumbel fit, as Fig. 11) or ``"empirical"``
            (fraction of ``h1_stats`` above ``threshold``).
        log_scale: fit/compare ``ln(statistic)`` instead (useful when the statistic spans
            decades; requires positive values).

    Returns:
        P_D in [0, 1].
    """
    if method not in DETECTION_METHODS:
        raise ValueError(f"method: {method!r} is not one of {', '.join(DETECTION_METHODS)}")
    x = np.asarray(h1_stats, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("h1_stats: empty sample")
    if not np.all(np.isfinite(x)):
        raise ValueError("h1_stats: values must be finite")
    threshold = float(threshold)
    if not math.isfinite(threshold):
        raise ValueError(f"threshold: must be finite, got {threshold!r}")
    if log_scale:
        if np.any(x <= 0.0):
            raise ValueError("h1_stats: values must be > 0 with log_scale=True")
        threshold = math.log(_positive_param(threshold, "threshold"))
        x = np.log(x)
    if method == "empirical":
        return float(np.mean(x > threshold))
    mu, beta = gumbel_fit(x)
    return float(-math.expm1(-math.exp(-(threshold - mu) / beta)))  # 1 - F(gamma)


def block_log_maxima(samples: object, block: int) -> np.ndarray:
    """Maxima of ln L_G over consecutive blocks of ``block`` samples (full blocks only).

    Fault-free statistics of successive samples are strongly dependent (the GLRT windows
    overlap and the residuals are coloured), so the per-sample model behind
    :func:`per_hour_to_per_sample` over-counts the independent chances of an alarm.  Block
    maxima over about a minute are close to independent; a small floor (1e-3) keeps them
    positive for the Weibull fit.
    """
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
        raise ValueError(f"block: must be a positive integer, got {block!r}")
    x = np.asarray(samples, dtype=float).ravel()
    if x.size < 2 * block:
        raise ValueError(f"samples: need at least two blocks of {block} samples, got {x.size}")
    if not np.all(np.isfinite(x)) or np.any(x <= 0.0):
        raise ValueError("samples: statistics must be finite and > 0")
    full = x[: x.size // block * block].reshape(-1, block)
    return np.log(full).max(axis=1) + 1e-3


def design_threshold_blocks(samples_per_flight: Sequence[object], p_hour: float, dt: float,
                            block_s: float = 60.0,
                            condition: str = "worst") -> ThresholdDesign:
    """Threshold for a per-hour false-alarm probability from block maxima of ln L_G.

    (43)-(44) applied to the maxima of ln g over ``block_s`` seconds (one nearly independent
    sample per block, pooled over flights by b_w scaling as :func:`design_threshold`):
    ln gamma = b (-ln p_block)^(1/k) with p_block the per-block probability of ``p_hour``.
    The returned ``gamma`` is L_G itself (saturated at 1e300); ``b_w``, ``k_w`` describe the
    ln-maxima.  Measured on the simulated Banshee (docs/tuning.md), the per-sample design
    gave 1-3 false alarms in 1.8 held-out hours, this one none.
    """
    block = int(round(_positive_param(block_s, "block_s") / _dt(dt)))
    maxima = [block_log_maxima(s, block) for s in samples_per_flight]
    return design_from_log_maxima(maxima, p_hour, block * dt, condition)


def design_from_log_maxima(maxima_per_flight: Sequence[object], p_hour: float,
                           block_s: float, condition: str = "worst") -> ThresholdDesign:
    """:func:`design_threshold_blocks` from already computed :func:`block_log_maxima`."""
    design = design_threshold(maxima_per_flight, p_hour, block_s, condition)
    return design._replace(gamma=math.exp(min(design.gamma, math.log(1e300))))
