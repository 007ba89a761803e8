"""Thresholds and hold level of diagnoser v2 from fault-free flights: the campaign's tail design.

What ``airspeed-fdi calibrate --campaign models/campaigns/v2.toml`` does on simulated
flights (:func:`airspeed_fdi.campaign.calibrate.analyse_tail`), on the user's own flights:

1. each flight is run with the alarm and the hold off (every gamma at 1e300,
   :func:`airspeed_fdi.campaign.calibrate.calibration_config`), and every detector's
   statistic over the turbulence factor [nats] is kept (:meth:`Diagnoser.run_with_statistics`)
   on the settled samples (after ``settle_time``, inputs valid, every statistic finite);
2. the statistics are cut into blocks of ``block_s`` (60 s) and each block's maximum kept
   (:func:`airspeed_fdi.campaign.runner.statistic_block_maxima`);
3. the stated rate is split over the n detectors (``false_alarms_per_hour / n`` each) and
   each detector's threshold ``threshold_<channel>_<detector>`` is the level its block
   maxima, pooled over the flights, exceed with that per-block probability: a GPD above
   their 90 % quantile or a Gumbel law of all of them, whichever fits better (the Gumbel
   law alone below 100 blocks)
   (:func:`airspeed_fdi.campaign.calibrate.detector_tails`, :mod:`~airspeed_fdi.campaign.
   tailfit`); with ``threshold_confidence`` (0.95, as the shipped Banshee file) the
   threshold is that quantile of the bootstrap over whole flights, an upper confidence
   bound on the level;
4. a fitted level that the calibration flights themselves refute (crossed by more of their
   blocks, the last partial one included, than its p allows: binomial probability below
   5 %; a heavier tail than few blocks show, e.g. the turns of a circuit) is raised to
   1.25 x the largest settled statistic, and said so;
5. ``hold_fraction`` is the 99 % quantile of the channels' block maxima over their
   thresholds (a hold starts in at most 1 % of fault-free minutes), at least 0.5
   (:func:`airspeed_fdi.campaign.calibrate.hold_design`) and at most 1 (the field's bound;
   reached only at rates whose thresholds lie inside the fault-free blocks).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from airspeed_fdi.campaign.spec import CalibrateSpec
from airspeed_fdi.v2_channels import threshold_field

MIN_GPD_BLOCKS = 100  #: fewer block maxima: no GPD above the 90 % quantile (Gumbel only)
MIN_BLOCKS = 10  #: fewer: the tail is a guess
THRESHOLD_CONFIDENCE = 0.95  #: the bootstrap quantile taken as threshold (models/campaigns/v2.toml)
#: the campaign's tail design (airspeed_fdi.campaign.spec.CalibrateSpec): the share of
#: fault-free minutes in which a hold may start, the GPD's quantile, the bootstrap resamples
HOLD_BLOCKS = CalibrateSpec.hold_blocks
TAIL_QUANTILE = CalibrateSpec.tail_quantile
#: a fitted level is refuted when its crossings on the calibration blocks have a binomial
#: probability below this under the design's per-block p
REFUTED_P = 0.05
#: a refuted level is raised to this times the largest settled statistic (the margin of
#: examples/calibrate_v2.py's provisional thresholds)
FLOOR_MARGIN = 1.25
BOOTSTRAP = CalibrateSpec.bootstrap


def v2_block_maxima(config: Any, flights: Sequence[Any], block_s: float
                    ) -> tuple[list[str], list[np.ndarray], list[float], list[np.ndarray]]:
    """(detector names, per flight the (detectors, blocks) maxima, per flight the settled
    hours, per flight the settled statistics (detectors, samples)) of steps 1-2."""
    from airspeed_fdi.campaign.calibrate import calibration_config
    from airspeed_fdi.campaign.runner import statistic_block_maxima
    from airspeed_fdi.diagnoser import Diagnoser

    free = calibration_config(config)
    names: list[str] = []
    maxima, hours, settled = [], [], []
    for f in flights:
        out, stats = Diagnoser(free).run_with_statistics(f.telemetry, f.dt)
        names = list(stats)
        t = f.telemetry["time"]
        x = np.vstack([stats[k] for k in names])
        ok = (t - t[0] >= config.settle_time) & np.asarray(out["input_ok"], bool) & \
            np.all(np.isfinite(x), axis=0)
        block = int(round(block_s / f.dt))
        m, _ = statistic_block_maxima(stats, ok, None, block)
        maxima.append(m)
        hours.append(float(ok.sum()) * f.dt / 3600.0)
        settled.append(x[:, ok])
    return names, maxima, hours, settled


def calibrate_v2(config: Any, flights: Sequence[Any], rate: float, block_s: float,
                 threshold_confidence: float | None, warn: list[str]
                 ) -> tuple[dict[str, float], list[dict[str, Any]], dict[str, Any],
                            dict[str, list[np.ndarray]], list[float]]:
    """Steps 1-4 (module docstring) on checked flights
    (:class:`~airspeed_fdi.identify.telemetry.Flight`).

    Returns (config changes, per threshold a dict for
    :class:`~airspeed_fdi.identify.calibrate.ThresholdReport`, the design summary
    {detectors_n, per_detector_per_hour, p_block, threshold_confidence, hold}, per
    detector the per-flight block maxima of the flights used (the figure), per flight
    given its settled hours).
    Thin data are appended to ``warn``; ValueError names what cannot be designed.
    """
    from airspeed_fdi.campaign.calibrate import detector_tails, hold_design

    names, maxima, hours, settled = v2_block_maxima(config, flights, block_s)
    used = [k for k, m in enumerate(maxima) if m.shape[1] >= 2]
    for k, f in enumerate(flights):
        if k not in used:
            warn.append(f"{f.name}: {3600.0 * hours[k]:.0f} s of settled statistics after "
                        f"settle_time {config.settle_time:g} s, less than two {block_s:g}-s "
                        "blocks: left out of the threshold fits")
    if not used:
        longest = max(3600.0 * h for h in hours)
        raise ValueError(f"settle_time: no flight has two {block_s:g}-s blocks of settled "
                         f"fault-free statistics after settle_time {config.settle_time:g} s "
                         f"(the longest has {longest:.0f} s); give longer fault-free flights "
                         "or shorter blocks (block_s)")
    per_flight = [maxima[k] for k in used]
    n_blocks = sum(m.shape[1] for m in per_flight)
    # GPD needs MIN_EXCESSES blocks above the 90 % quantile; below that the Gumbel law of
    # all blocks ("auto" would pick it too, but needs two blocks above the quantile to score
    # its fit)
    model = "auto" if n_blocks >= MIN_GPD_BLOCKS else "gumbel"
    confidence = threshold_confidence
    if confidence is not None and len(used) < 2:
        warn.append(f"threshold_confidence {confidence:g}: needs a bootstrap over >= 2 "
                    "flights, these give one: each threshold is the point estimate of its "
                    "tail fit")
        confidence = None
    try:
        try:
            rate_d, p, fits = detector_tails(names, per_flight, rate, block_s, model=model,
                                             quantile=TAIL_QUANTILE, bootstrap=BOOTSTRAP,
                                             confidence=confidence)
        except ValueError as exc:
            if confidence is None or "threshold confidence" not in str(exc):
                raise
            warn.append(f"threshold_confidence {confidence:g}: {exc}; each threshold is the "
                        "point estimate of its tail fit")
            confidence = None
            rate_d, p, fits = detector_tails(names, per_flight, rate, block_s, model=model,
                                             quantile=TAIL_QUANTILE, bootstrap=BOOTSTRAP)
    except ValueError as exc:  # "<detector>: ..." -> the threshold field first
        name, _, why = str(exc).partition(": ")
        if name not in names:
            raise
        raise ValueError(f"{threshold_field(*name.split('.'))} ({name}): {why} in "
                         f"{n_blocks} {block_s:g}-s blocks of {len(used)} flight(s); give "
                         "longer fault-free flights") from None
    if n_blocks < MIN_BLOCKS:
        warn.append(f"only {n_blocks} {block_s:g}-s block maxima per detector: the tail fit "
                    "rests on too few blocks, the thresholds are a guess (see their "
                    "intervals); give more fault-free flights")
    elif n_blocks < MIN_GPD_BLOCKS:
        warn.append(f"only {n_blocks} {block_s:g}-s block maxima per detector (a GPD tail "
                    f"needs {MIN_GPD_BLOCKS}): the Gumbel law of all blocks is extrapolated "
                    f"to p = {p:.2g} per block; the thresholds are uncertain (see their "
                    "intervals)")
    changes: dict[str, float] = {}
    rows: list[dict[str, Any]] = []
    blocks_by_name: dict[str, list[np.ndarray]] = {}
    settled_used = [settled[k] for k in used]
    block = [int(round(block_s / flights[k].dt)) for k in used]
    floored = []
    for i, (name, fit) in enumerate(zip(names, fits, strict=True)):
        field = threshold_field(*name.split("."))
        if not hasattr(config, field):
            raise ValueError(f"{name}: the configuration has no threshold field {field}")
        th = float(fit.threshold)
        if not (math.isfinite(th) and th > 0.0):
            raise ValueError(f"{field}: the tail fit of {name} gave {th!r}; the block maxima "
                             "do not vary enough (give longer fault-free flights)")
        # every block of the settled samples, the last (partial) one too
        every = np.concatenate([np.maximum.reduceat(x[i], np.arange(0, x.shape[1], b))
                                for x, b in zip(settled_used, block, strict=True)
                                if x.shape[1]])
        largest = float(every.max())
        hits = int(np.sum(every >= th))
        if hits and refuted(hits, every.size, p):
            floored.append(f"{field} (fitted {th:.3g}, {hits} of {every.size} blocks at or "
                           f"above it -> {FLOOR_MARGIN:g} x {largest:.3g})")
            th = max(th, FLOOR_MARGIN * largest)
        changes[field] = th
        blocks = [m[i] for m in per_flight]
        blocks_by_name[name] = blocks
        rows.append({
            "field": field, "statistic": name, "gamma": th,
            "gamma_lo": float(fit.ci95[0]), "gamma_hi": float(fit.ci95[1]),
            "flights": len(used), "blocks": int(fit.n_blocks),
            "crossings": sum(int(np.any(x[i] >= th)) for x in settled_used),
            "max_stat": float(fit.empirical_max),
            "model": fit.model if th == fit.threshold else f"{fit.model}+floor",
            "b_w": math.nan, "k_w": math.nan, "point": float(fit.point),
            "blocks_above": int(sum(int(np.sum(b >= th)) for b in blocks))})
    if floored:
        warn.append("the tail fit is refuted by the calibration flights for "
                    + "; ".join(floored) + f" (a fitted level crossed more often than its "
                    f"p = {p:.2g} per block allows, binomial P < {REFUTED_P:g}): raised to "
                    f"{FLOOR_MARGIN:g} x the largest settled statistic; the tail is heavier "
                    "than the blocks show: give more fault-free flights")
    hold = hold_design(names, [{"maxima": m} for m in per_flight],
                       [changes[r["field"]] for r in rows], HOLD_BLOCKS)
    level = round(hold["hold_fraction"], 4)
    if level > 1.0:  # a rate so high that the thresholds lie inside the fault-free blocks
        warn.append(f"hold_fraction: the {100 * (1 - HOLD_BLOCKS):.0f} % quantile of the "
                    f"channels' block maxima over their thresholds is {level:g}, above the "
                    "thresholds: capped at 1 (no hold below the thresholds)")
        level = 1.0
    changes["hold_fraction"] = level
    design = {"detectors_n": len(names), "per_detector_per_hour": rate_d, "p_block": p,
              "threshold_confidence": confidence, "hold": hold}
    return changes, rows, design, blocks_by_name, hours


def refuted(hits: int, blocks: int, p: float) -> bool:
    """True when ``hits`` or more of ``blocks`` blocks at or above a level exceeded with
    per-block probability ``p`` have a binomial probability below :data:`REFUTED_P`."""
    from scipy.stats import binom

    return bool(binom.sf(hits - 1, blocks, p) < REFUTED_P)
