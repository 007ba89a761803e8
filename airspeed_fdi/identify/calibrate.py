"""``calibrate_config``: thresholds for a stated false-alarm rate from fault-free flights.

The library's design method, as ``airspeed-fdi calibrate`` applies it to simulated flights
(:mod:`airspeed_fdi.campaign.calibrate`): the diagnoser runs over every flight with the alarm
off, the settled statistics of each threshold field ``gamma<i>`` (statistic ``g<i>``) are cut
into blocks (``BLOCK_S``, a minute, by default), and the Weibull law (43) of the block maxima
of ln g, pooled over flights by scale, gives (44) the threshold for the rate
(:func:`airspeed_fdi.thresholds.design_threshold_blocks`, "worst" flight condition).

The report says what the design rests on:

* the threshold's uncertainty: (44) at the corners of the 95 % confidence box of the pooled
  Weibull fit (b_w, k_w) of the block maxima (:func:`airspeed_fdi.thresholds.weibull_fit_ci`);
* how many fault-free hours the rate needs to be *shown*: with zero false alarms in H hours,
  the one-sided 95 % upper bound on the rate is -ln(0.05)/H = 3.0/H, so H = 3.0/rate
  (300 h for 0.01/h); the flights given are usually far fewer, and the threshold then rests on
  the Weibull tail's extrapolation;
* how often each statistic crossed its threshold on the calibration flights themselves.

A diagnoser v2 configuration (``detection = "v2"``, the shipped design) is calibrated by the
campaign's tail design instead (:mod:`airspeed_fdi.identify.v2thresholds`): every detector's
threshold ``threshold_<channel>_<detector>`` [nats] from the upper tail of the block maxima
of its floated statistic at (rate / number of detectors), and ``hold_fraction``; the report
says the same for it (value, bootstrap interval, blocks, largest block, crossings, hours).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import EllipsisType
from typing import Any

import numpy as np

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.identify.passes import gamma_fields, run_free, settled
from airspeed_fdi.identify.telemetry import prepare

BLOCK_S = 60.0  #: block length [s] of the maxima (as the campaign's calibration)
CONDITION = "worst"  #: b_w of the worst flight, as the paper
CI_LEVEL = 0.95
ZERO_EVENT_FACTOR = -math.log(0.05)  #: 3.0: hours x rate for a 95 % bound with no event


class CalibrationWarning(UserWarning):
    """A calibration that rests on thin data (too few blocks, flights left out)."""


@dataclass
class ThresholdReport:
    """One threshold's design."""

    field: str
    statistic: str
    gamma: float
    gamma_lo: float  #: (44) at the low corner of the confidence box
    gamma_hi: float
    b_w: float  #: scale of the ln-maxima Weibull used (worst flight x pooled)
    k_w: float
    flights: int  #: flights that entered the fit
    blocks: int  #: block maxima that entered
    crossings: int  #: calibration flights on which g crossed gamma
    max_stat: float  #: largest settled statistic seen
    flight_b_w: list[float] = field(default_factory=list)
    #: "weibull" (the paper's gamma_i, (43)-(44)) or the tail model of a v2 threshold
    #: ("gpd", "gumbel"); for v2, gamma is the threshold [nats] and gamma_lo/hi its 95 %
    #: bootstrap interval (NaN with one flight)
    model: str = "weibull"
    point: float = math.nan  #: v2: the tail fit's point estimate [nats]
    blocks_above: int = 0  #: v2: calibration block maxima at or above the threshold


@dataclass
class CalibrationReport:
    """What :func:`calibrate_config` designed and on how much data."""

    config: DiagnoserConfig
    false_alarms_per_hour: float
    hours: float  #: settled fault-free hours used
    hours_needed: float  #: hours with zero false alarms that show the rate (95 %)
    block_s: float  #: block length of the maxima [s]
    thresholds: list[ThresholdReport]
    flights: list[dict[str, Any]]
    warnings: list[str] = field(default_factory=list)
    #: per statistic, per flight, the settled statistic (thinned; v2: the block maxima),
    #: for the figures
    samples: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)
    #: "weibull" (detection "paper") or "tail" (detection "v2": :mod:`.v2thresholds`)
    design: str = "weibull"
    #: tail design: detectors_n, per_detector_per_hour, p_block, threshold_confidence, hold
    tail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {"design": self.design, "false_alarms_per_hour": self.false_alarms_per_hour,
               "hours": self.hours, "hours_needed": self.hours_needed,
               "block_s": self.block_s, "flights": self.flights,
               "thresholds": [t.__dict__ for t in self.thresholds],
               "warnings": self.warnings,
               "gammas": {t.field: t.gamma for t in self.thresholds}}
        if self.design == "tail":
            return {**out, **self.tail, "ci_level": CI_LEVEL,
                    "hold_fraction": self.config.hold_fraction}
        return {**out, "ci_level": CI_LEVEL, "condition": CONDITION}

    def _hours_line(self) -> str:
        return (f"showing {self.false_alarms_per_hour:g}/h takes {self.hours_needed:.0f} "
                f"fault-free hours without a false alarm (95 % upper bound "
                f"{ZERO_EVENT_FACTOR:.1f}/H); these flights are {self.hours:.2f} h, "
                f"{100 * self.hours / self.hours_needed:.2g} % of it")

    def _tail_text(self) -> list[str]:
        d = self.tail
        conf = d["threshold_confidence"]
        which = (f"the {100 * conf:.0f} % quantile of its bootstrap over flights"
                 if conf is not None else "the point estimate of its tail fit")
        lines = [f"v2 thresholds for {self.false_alarms_per_hour:g} false alarms/h "
                 f"({d['per_detector_per_hour']:.3g}/h for each of {d['detectors_n']} "
                 f"detectors, p = {d['p_block']:.3g} per {self.block_s:g}-s block) from "
                 f"{len(self.flights)} flight(s), {self.hours:.2f} settled fault-free hours "
                 f"(tail fit of the block maxima of each detector's floated statistic; "
                 f"threshold = {which})"]
        for t in self.thresholds:
            box = ("no bootstrap interval" if not math.isfinite(t.gamma_lo) else
                   f"{100 * CI_LEVEL:.0f} % bootstrap {t.gamma_lo:.3g} .. {t.gamma_hi:.3g}")
            lines.append(f"  {t.field} = {t.gamma:.4g} nats ({t.model}, point "
                         f"{t.point:.3g}; {box}; {t.blocks} blocks of {t.flights} flights, "
                         f"largest {t.max_stat:.3g}; crossed on {t.crossings} flight(s), "
                         f"{t.blocks_above} block(s))")
        h = d["hold"]
        lines.append(f"  hold_fraction = {self.config.hold_fraction:.4g} (the "
                     f"{100 * (1 - h['hold_blocks']):.0f} % quantile of the channels' block "
                     "maxima over their thresholds, at least 0.5)")
        return lines

    def text(self) -> str:
        if self.design == "tail":
            lines = self._tail_text() + [self._hours_line()]
            return "\n".join(lines + [f"warning: {w}" for w in self.warnings])
        lines = [f"thresholds for {self.false_alarms_per_hour:g} false alarms/h from "
                 f"{len(self.flights)} flight(s), {self.hours:.2f} settled fault-free hours "
                 f"({self.block_s:g}-s block maxima, Weibull (43)-(44), {CONDITION} flight)"]
        for t in self.thresholds:
            lines.append(f"  {t.field} = {t.gamma:.4g} ({100 * CI_LEVEL:.0f} % box "
                         f"{t.gamma_lo:.3g} .. {t.gamma_hi:.3g}; {t.blocks} blocks of "
                         f"{t.flights} flights; largest {t.statistic} {t.max_stat:.3g}; "
                         f"crossed on {t.crossings} flight(s))")
        lines.append(self._hours_line())
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _gamma_box(maxima: list[np.ndarray], p_hour: float, block_s: float) -> tuple[float, float]:
    """(44) at the corners of the confidence box of the pooled ln-maxima fit."""
    from airspeed_fdi.thresholds import (
        per_hour_to_per_sample,
        pool_scaled,
        weibull_fit_ci,
        weibull_threshold,
    )

    pooled, bs, _ = pool_scaled(maxima)
    ci = weibull_fit_ci(pooled, CI_LEVEL)
    b_cond = float(bs.max())
    p_block = per_hour_to_per_sample(p_hour, block_s)
    corners = [weibull_threshold(b_cond * b, k, p_block) for b in (ci.b_lo, ci.b_hi)
               for k in (ci.k_lo, ci.k_hi) if b > 0 and k > 0]
    cap = math.log(1e300)
    lo, hi = min(corners), max(corners)
    return math.exp(min(lo, cap)), math.exp(min(hi, cap))


def calibrate_config_report(config: DiagnoserConfig, telemetries: Sequence[Mapping[str, Any]],
                            false_alarms_per_hour: float, dt: float = 0.1, *,
                            block_s: float = BLOCK_S, names: Sequence[str] | None = None,
                            threshold_confidence: float | None | EllipsisType = ...,
                            ) -> tuple[DiagnoserConfig, CalibrationReport]:
    """:func:`calibrate_config` and its :class:`CalibrationReport` (``names`` label the
    flights in messages; ``threshold_confidence``: see :func:`calibrate_config`)."""
    from airspeed_fdi.identify.v2thresholds import THRESHOLD_CONFIDENCE

    v2 = config.detection == "v2"
    if threshold_confidence is ...:
        threshold_confidence = THRESHOLD_CONFIDENCE if v2 else None
    elif not v2:
        raise ValueError("threshold_confidence: applies to detection = 'v2' (the tail "
                         "design); the paper's gamma_i are designed by the Weibull law (44)")
    elif threshold_confidence is not None and not (
            isinstance(threshold_confidence, (int, float))
            and not isinstance(threshold_confidence, bool)
            and 0.0 < threshold_confidence < 1.0):
        raise ValueError(f"threshold_confidence: expected a probability in (0, 1) or None "
                         f"(the point estimate), got {threshold_confidence!r}")
    if config.detection not in ("paper", "v2"):
        raise ValueError(f"detection: {config.detection!r} is neither 'paper' nor 'v2'")
    rate = false_alarms_per_hour
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 < rate < 3600:
        raise ValueError(f"false_alarms_per_hour: expected a rate in (0, 3600) per hour, "
                         f"got {rate!r}")
    if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt: expected a positive sample time in s, got {dt!r}")
    if not (isinstance(block_s, (int, float)) and block_s >= 2 * dt):
        raise ValueError(f"block_s: expected a block length of at least two samples [s], "
                         f"got {block_s!r}")
    flights = prepare(telemetries, config, names, dt)
    if v2:
        return _calibrate_tail(config, flights, float(rate), float(block_s),
                               threshold_confidence)
    return _calibrate_weibull(config, flights, float(rate), float(dt), float(block_s))


def _calibrate_tail(config: DiagnoserConfig, flights: list[Any], rate: float, block_s: float,
                    threshold_confidence: float | None
                    ) -> tuple[DiagnoserConfig, CalibrationReport]:
    """The v2 thresholds and hold level by the tail design (:mod:`.v2thresholds`)."""
    import warnings

    from airspeed_fdi.identify.v2thresholds import calibrate_v2

    warn: list[str] = []
    changes, rows, design, blocks, hours = calibrate_v2(config, flights, rate, block_s,
                                                        threshold_confidence, warn)
    for w in warn:
        warnings.warn(CalibrationWarning(w), stacklevel=3)
    new = config.replace(**changes)
    report = CalibrationReport(
        new, rate, float(sum(hours)), ZERO_EVENT_FACTOR / rate, block_s,
        [ThresholdReport(**r) for r in rows],
        [{"name": f.name, "duration_s": f.duration_s, "settled_s": 3600.0 * h}
         for f, h in zip(flights, hours, strict=True)], warn, blocks, "tail", design)
    return new, report


def _calibrate_weibull(config: DiagnoserConfig, flights: list[Any], rate: float, dt: float,
                       block_s: float) -> tuple[DiagnoserConfig, CalibrationReport]:
    """The paper's gamma_i by the Weibull law (43)-(44) of the block maxima of ln g_i."""
    import warnings

    from airspeed_fdi.thresholds import block_log_maxima, design_from_log_maxima

    outs = run_free(config, flights)
    block = int(round(block_s / dt))
    warn: list[str] = []
    hours = 0.0
    masks = []
    for f, o in zip(flights, outs, strict=True):
        m = settled(config, f, o)
        masks.append(m)
        hours += float(m.sum()) * dt / 3600.0
        if m.sum() < 2 * block:
            warn.append(f"{f.name}: {m.sum() * dt:.0f} s after settle_time "
                        f"{config.settle_time:g} s, less than two {block_s:g}-s blocks: left "
                        "out of the threshold fits")
    reports, gammas, samples = [], {}, {}
    for gname, stat in gamma_fields(config).items():
        if stat not in outs[0]:
            raise ValueError(f"{gname}: the diagnoser has no statistic {stat!r} to calibrate")
        maxima, used, per_flight = [], [], []
        for o, m in zip(outs, masks, strict=True):
            x = np.asarray(o[stat], float)[m]
            x = x[np.isfinite(x)]
            per_flight.append(x[:: max(1, x.size // 2000)])
            if x.size < 2 * block or np.ptp(x) <= 0.0:
                continue
            mx = block_log_maxima(np.maximum(x, 1e-300), block)
            if np.ptp(mx) <= 0.0:
                continue
            maxima.append(mx)
            used.append(x)
        samples[stat] = per_flight
        if not maxima:
            raise ValueError(f"{gname}: no flight has two {block_s:g}-s blocks of varying "
                             f"settled {stat} after settle_time {config.settle_time:g} s; "
                             "give longer fault-free flights")
        if sum(mx.size for mx in maxima) < 10:
            warn.append(f"{gname}: only {sum(mx.size for mx in maxima)} block maxima: the "
                        "Weibull tail fit is weak, the threshold uncertain (see its box)")
        design = design_from_log_maxima(maxima, rate, block_s, CONDITION)
        g = max(float(design.gamma), 1.0)
        lo, hi = _gamma_box(maxima, rate, block_s)
        crossings = sum(int(np.any(x >= g)) for x in used)
        gammas[gname] = g
        reports.append(ThresholdReport(gname, stat, g, max(lo, 1.0), max(hi, 1.0),
                                       float(design.b_w), float(design.k_w), len(maxima),
                                       int(sum(mx.size for mx in maxima)), crossings,
                                       float(max(x.max() for x in used)),
                                       [float(b) for b in design.b_ws]))
    for w in warn:
        warnings.warn(CalibrationWarning(w), stacklevel=3)
    new = config.replace(**gammas)
    report = CalibrationReport(
        new, float(rate), hours, ZERO_EVENT_FACTOR / rate, float(block_s), reports,
        [{"name": f.name, "duration_s": f.duration_s, "settled_s": float(m.sum()) * dt}
         for f, m in zip(flights, masks, strict=True)], warn, samples)
    return new, report


def calibrate_config(config: DiagnoserConfig, telemetries: Sequence[Mapping[str, Any]],
                     false_alarms_per_hour: float, dt: float = 0.1, *,
                     block_s: float = BLOCK_S,
                     threshold_confidence: float | None | EllipsisType = ...
                     ) -> DiagnoserConfig:
    """``config`` with its thresholds set for ``false_alarms_per_hour`` (module docstring).

    Args:
        config: the aircraft's configuration (e.g. from :func:`fit_config`).
            ``detection = "paper"``: every ``gamma<i>`` field is designed;
            ``detection = "v2"``: every ``threshold_<channel>_<detector>`` and
            ``hold_fraction``; everything else is kept.
        telemetries: fault-free flights (telemetry dicts as :meth:`Diagnoser.run` takes),
            each at least ``settle_time`` + two blocks long.
        false_alarms_per_hour: the stated rate, e.g. 0.01 (v2: split over its detectors).
        dt: sample time of the telemetry [s].
        block_s: block length of the maxima [s]; the default minute makes them nearly
            independent; shorter only for flights too short for two minutes of blocks.
        threshold_confidence: v2 only: each threshold is this quantile of its bootstrap
            over flights (default 0.95, as the shipped Banshee file; None: the point
            estimate); the point estimate, with a warning, when fewer than two flights
            allow no bootstrap.  Given for a paper configuration: ValueError.

    :func:`calibrate_config_report` also returns the :class:`CalibrationReport` (threshold
    uncertainty, hours needed to show the rate).  ValueError names what is wrong.
    """
    return calibrate_config_report(config, telemetries, false_alarms_per_hour, dt,
                                   block_s=block_s,
                                   threshold_confidence=threshold_confidence)[0]
