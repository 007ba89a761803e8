"""``calibrate``: thresholds gamma_1..3 from fault-free flights, Section VIII (43)-(44).

Fault-free flights across turbulence levels and winds are diagnosed with the alarm and hold
disabled (gamma = 1e300, so the statistics are those of an estimator that never stops), every
``DECIMATE``-th sample of g1..g3 is kept, and for each statistic

* each flight gets its Weibull MLE (b_w, k_w) with confidence intervals (Fig. 10),
* flights are pooled after dividing by their own b_w, the pooled set gets (b_p, k_p),
* (44) ``gamma = b (-ln P_FA)^(1/k)`` with ``b = b_cond * b_p``, b_cond the largest flight
  b_w (``worst``, as the paper) or their mean (``mean``), and P_FA the per-sample probability
  of the requested per-hour rate (``airspeed_fdi.thresholds.design_threshold``).

By default (``design = "blocks"``) the same fit and (44) are applied to the per-minute maxima
of ln g instead (``design_threshold_blocks``): successive statistics are strongly dependent,
and the per-sample model then over-counts the chances of an alarm (docs/tuning.md measured
1-3 held-out false alarms with it on the simulated Banshee, none with the block design).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from airspeed_fdi.campaign.runner import BLOCK_S
from airspeed_fdi.campaign.spec import CalibrateSpec
from airspeed_fdi.campaign.tasks import FlightTask, scheme_pairs

SCHEME = "cal"
NEVER = 1e300  #: a threshold no statistic reaches: no hold, no alarm during calibration
MIN_SAMPLES = 20  #: flights with fewer fault-free samples are left out of the fits


def calibration_config(base: Any) -> Any:
    """The configuration calibration flights run: the base one with hold and alarm off
    (every channel's gamma, the v2 clog channel's too, at :data:`NEVER`)."""
    gammas = ("gamma1", "gamma2", "gamma3", "gamma_clog")
    return base.replace(**{g: NEVER for g in gammas if hasattr(base, g)})


def uses_tail(base: Any, spec: CalibrateSpec) -> bool:
    """True if the calibration designs by the tail fit (v2 configurations always)."""
    return spec.design == "tail" or getattr(base, "detection", "paper") == "v2"


def tail_samples(results: list[dict[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    """(statistic names, per flight {"turbulence", "maxima": (stats, blocks), "patch"}).

    v2 configurations: the 60-s block maxima of each detector's floated statistic [nats]
    (``dstat_bmax``); the paper's detection: those of ln g_i (``g_bmax``).
    """
    names: list[str] | None = None
    flights = []
    for r in results:
        task = FlightTask.from_json(str(r["task"]))
        if f"{SCHEME}.dstat_bmax" in r:
            these = json.loads(str(r[f"{SCHEME}.dstat_names"]))
            maxima = np.asarray(r[f"{SCHEME}.dstat_bmax"], float)
            patch = np.asarray(r.get(f"{SCHEME}.dstat_bpatch", np.zeros(maxima.shape[1])),
                               bool)
        elif f"{SCHEME}.g_bmax" in r:
            these = ["g1", "g2", "g3"]
            maxima = np.asarray(r[f"{SCHEME}.g_bmax"], float)
            patch = np.zeros(maxima.shape[1], bool)
        else:
            continue
        if names is None:
            names = these
        elif these != names:
            raise ValueError(f"flight seed {task.seed}: statistics {these} differ from "
                             f"{names}")
        flights.append({"turbulence": task.turbulence, "seed": task.seed,
                        "maxima": maxima, "patch": patch,
                        "hours": float(r["ff_hours"])})
    if not names:
        raise ValueError("no calibration flight has block maxima (flights shorter than two "
                         f"{BLOCK_S:g}-s blocks after settling?)")
    return names, flights


def analyse_tail(results: list[dict[str, Any]], spec: CalibrateSpec) -> dict[str, Any]:
    """Thresholds from the upper tail of the 60-s block maxima (:mod:`.tailfit`).

    Each of the n detectors gets the budget ``false_alarm_per_hour / n`` over the mixture
    of the calibration's turbulence levels (the pooled blocks: equal hours per level give
    equal weights); the fit check and each level's own figures are reported beside it.
    """
    names, flights = tail_samples(results)
    rate, p, fits = detector_tails(
        names, [f["maxima"] for f in flights], spec.false_alarm_per_hour, BLOCK_S,
        model=spec.tail_model, quantile=spec.tail_quantile, bootstrap=spec.bootstrap,
        confidence=spec.threshold_confidence)
    levels = sorted({f["turbulence"] for f in flights})
    out: dict[str, Any] = {
        "design": "tail", "false_alarm_per_hour": spec.false_alarm_per_hour,
        "detectors_n": len(names), "per_detector_per_hour": rate, "p_block": p,
        "threshold_confidence": spec.threshold_confidence,
        "block_s": BLOCK_S, "flights": len(flights),
        "hours": float(sum(f["hours"] for f in flights)),
        "hours_by_turbulence": {lv: float(sum(f["hours"] for f in flights
                                              if f["turbulence"] == lv)) for lv in levels},
        "seeds": [min(f["seed"] for f in flights), max(f["seed"] for f in flights)],
        "statistics": {}, "names": names}
    for i, name in enumerate(names):
        per_flight = [f["maxima"][i] for f in flights]
        fit = fits[i]
        d = fit.to_dict()
        by_level = {}
        for lv in levels:
            sel = [f for f in flights if f["turbulence"] == lv]
            m = np.concatenate([f["maxima"][i] for f in sel])
            pm = np.concatenate([f["patch"] for f in sel])
            above = m >= fit.threshold
            by_level[lv] = {"blocks": int(m.size), "max": float(m.max()) if m.size else
                            math.nan, "above_threshold": int(above.sum()),
                            "above_in_patch": int((above & pm).sum()),
                            "q99": float(np.quantile(m, 0.99)) if m.size else math.nan}
        d["by_turbulence"] = by_level
        d["maxima_sorted"] = np.sort(np.concatenate(per_flight))[::-1][:2000].tolist()
        out["statistics"][name] = d
    if all("." in name for name in names):  # v2 detectors "<channel>.<detector>"
        out["hold"] = hold_design(names, flights, [out["statistics"][n]["threshold"]
                                                   for n in names], spec.hold_blocks)
    return out


def detector_tails(names: list[str], maxima: list[np.ndarray], false_alarm_per_hour: float,
                   block_s: float, *, model: str = "auto", quantile: float = 0.9,
                   bootstrap: int = 200, confidence: float | None = None
                   ) -> tuple[float, float, list[Any]]:
    """(rate per detector [1/h], per-block probability, one :class:`~.tailfit.TailFit` per
    detector): the tail design of :func:`analyse_tail` on block maxima alone.

    ``maxima``: per flight, a (detectors, blocks) array of ``block_s`` block maxima of the
    ``names`` statistics.  Each of the n detectors gets ``false_alarm_per_hour / n``, the
    per-block probability :func:`~.tailfit.block_probability` of it, and
    :func:`~.tailfit.fit_tail` of its maxima pooled over the flights (bootstrap seed = its
    index).  Used by the campaign and by ``airspeed-fdi calibrate --logs``.
    """
    from airspeed_fdi.campaign.tailfit import block_probability, fit_tail

    rate = false_alarm_per_hour / len(names)
    p = block_probability(rate, block_s)
    fits = [fit_tail([m[i] for m in maxima], p, model, quantile, bootstrap, seed=i,
                     name=name, confidence=confidence) for i, name in enumerate(names)]
    return rate, p, fits


def hold_design(names: list[str], flights: list[dict[str, Any]], thresholds: list[float],
                hold_blocks: float) -> dict[str, Any]:
    """The v2 hold level from the fault-free blocks (Section VIII's hold, generalised).

    A channel's statistic is the largest of its detectors' stat / threshold, so its 60-s
    block maximum is the largest of theirs over their thresholds.  The paper holds at
    half the threshold, which assumes a statistic that is near zero without a fault; a
    matched GLR maximised over its candidate onsets never is (the innovation-signature
    GLRs' blocks sit at 0.5-0.9 of their thresholds: held half the time, the estimators
    drift and the held residuals raise the false alarms).  So the hold level is the
    ``1 - hold_blocks`` quantile of each channel's block maxima, the largest over the
    channels, and at least the paper's 0.5: a hold then starts in at most ``hold_blocks``
    of the fault-free minutes of any channel.
    """
    channels = sorted({n.split(".")[0] for n in names})
    per_channel = {}
    for ch in channels:
        idx = [i for i, n in enumerate(names) if n.split(".")[0] == ch]
        blocks = np.concatenate([np.max(np.vstack([f["maxima"][i] / thresholds[i]
                                                   for i in idx]), axis=0)
                                 for f in flights])
        per_channel[ch] = {"quantile": float(np.quantile(blocks, 1.0 - hold_blocks)),
                           "max": float(blocks.max()), "blocks": int(blocks.size)}
    level = max([0.5] + [c["quantile"] for c in per_channel.values()])
    return {"hold_fraction": float(level), "hold_blocks": hold_blocks,
            "channels": per_channel}


def calibration_tasks(spec: CalibrateSpec, base: Any) -> list[FlightTask]:
    """The fault-free flights of a calibration campaign."""
    schemes = scheme_pairs({SCHEME: calibration_config(base)})
    tasks = []
    seed = spec.seed0
    for level in spec.turbulence:
        for wind in spec.wind_speeds:
            for _ in range(spec.flights_per_condition):
                tasks.append(FlightTask(kind="h0", seed=seed, duration_s=spec.duration_s,
                                        turbulence=level, wind_speed=wind,
                                        settle_s=spec.settle_s, schemes=schemes,
                                        backend=spec.backend, keep_stats=True,
                                        extra=tuple(sorted(spec.scenario.items()))))
                seed += 1
    return tasks


def _flight_fits(samples: list[np.ndarray], level: float) -> list[dict[str, float]]:
    from airspeed_fdi.thresholds import weibull_fit_ci

    fits = []
    for x in samples:
        f = weibull_fit_ci(x, level)
        fits.append({"b_w": f.b_w, "k_w": f.k_w, "b_lo": f.b_lo, "b_hi": f.b_hi,
                     "k_lo": f.k_lo, "k_hi": f.k_hi, "n": int(np.size(x))})
    return fits


def analyse_calibration(results: list[dict[str, Any]], spec: CalibrateSpec,
                        dt: float = 0.1) -> dict[str, Any]:
    """Weibull fits and thresholds from calibration results (see module docstring).

    Returns a JSON-ready dict: per statistic ``g1..g3`` the per-flight fits, the pooled fit,
    the thresholds for both conditions and the chosen ``gamma``; plus ``gammas``.
    """
    from airspeed_fdi.thresholds import design_from_log_maxima, design_threshold, weibull_fit

    def design(samples: list[np.ndarray], maxima: list[np.ndarray], condition: str) -> Any:
        if spec.design == "blocks" and len(maxima) == len(samples):
            return design_from_log_maxima(maxima, spec.false_alarm_per_hour, BLOCK_S,
                                          condition)
        return design_threshold(samples, spec.false_alarm_per_hour, dt, condition)

    tasks = [FlightTask.from_json(str(r["task"])) for r in results]
    out: dict[str, Any] = {"false_alarm_per_hour": spec.false_alarm_per_hour,
                           "condition": spec.condition, "flights": len(results),
                           "hours": float(sum(float(r["ff_hours"]) for r in results)),
                           "statistics": {}}
    gammas = []
    for i, name in enumerate(("g1", "g2", "g3")):
        samples, maxima, meta = [], [], []
        for task, r in zip(tasks, results, strict=True):
            x = np.asarray(r[f"{SCHEME}.g_dec"][i], dtype=float)
            x = x[np.isfinite(x) & (x > 0.0)]
            if x.size >= MIN_SAMPLES and np.ptp(x) > 0.0:
                samples.append(x)
                if f"{SCHEME}.g_bmax" in r and np.ptp(r[f"{SCHEME}.g_bmax"][i]) > 0.0:
                    maxima.append(np.asarray(r[f"{SCHEME}.g_bmax"][i], dtype=float))
                meta.append({"turbulence": task.turbulence, "wind_speed": task.wind_speed,
                             "seed": task.seed})
        if not samples:
            raise ValueError(f"{name}: no calibration flight has {MIN_SAMPLES} or more "
                             "distinct fault-free samples")
        fits = _flight_fits(samples, spec.ci_level)
        for f, m in zip(fits, meta, strict=True):
            f.update(m)
        designs = {c: design(samples, maxima, c) for c in ("worst", "mean")}
        pooled = np.concatenate([x / f["b_w"] for x, f in zip(samples, fits, strict=True)])
        b_p, k_p = weibull_fit(pooled)
        by_level = {}
        for level in sorted({m["turbulence"] for m in meta}):
            sel = [k for k, m in enumerate(meta) if m["turbulence"] == level]
            sel_max = [maxima[k] for k in sel] if len(maxima) == len(samples) else []
            d = design([samples[k] for k in sel], sel_max, spec.condition)
            by_level[level] = {"gamma": d.gamma, "b_w": d.b_w, "k_w": d.k_w}
        chosen = designs[spec.condition]
        gammas.append(max(chosen.gamma, 1.0))
        out["statistics"][name] = {
            "flights": fits, "pooled_b": b_p, "pooled_k": k_p,
            "p_sample": chosen.p_sample,
            "gamma_worst": designs["worst"].gamma, "gamma_mean": designs["mean"].gamma,
            "b_worst": designs["worst"].b_w, "b_mean": designs["mean"].b_w,
            "gamma_by_turbulence": by_level, "gamma": gammas[-1],
        }
    out["gammas"] = gammas
    return out


def pooled_samples(results: list[dict[str, Any]], i: int) -> list[np.ndarray]:
    """Per-flight positive samples of statistic ``i`` (0..2), for plots."""
    out = []
    for r in results:
        x = np.asarray(r[f"{SCHEME}.g_dec"][i], dtype=float)
        x = x[np.isfinite(x) & (x > 0.0)]
        if x.size >= MIN_SAMPLES and np.ptp(x) > 0.0:
            out.append(x)
    return out


def thresholds_toml(base: Any, analysis: dict[str, Any], spec: CalibrateSpec) -> str:
    """The calibrated configuration: ``[diagnoser]`` (what Diagnoser/FMU read) + provenance."""
    import tomli_w

    g1, g2, g3 = analysis["gammas"]
    cfg = base.replace(gamma1=float(g1), gamma2=float(g2), gamma3=float(g3),
                       alarm_rule=spec.alarm_rule)
    prov = {"false_alarm_per_hour": spec.false_alarm_per_hour, "condition": spec.condition,
            "flights": analysis["flights"], "hours": analysis["hours"],
            "b_w": [analysis["statistics"][s][f"b_{spec.condition}"] for s in
                    ("g1", "g2", "g3")],
            "k_w": [analysis["statistics"][s]["pooled_k"] for s in ("g1", "g2", "g3")]}
    header = ("# Thresholds calibrated by `airspeed-fdi calibrate` from fault-free flights,\n"
              "# Weibull fits (43) and (44); read by DiagnoserConfig.from_toml and as FMU\n"
              "# start values (the [diagnoser] keys are the FMU's parameter names).\n")
    return header + tomli_w.dumps({"diagnoser": cfg.to_dict(), "calibration": prov})


def tail_toml(base: Any, analysis: dict[str, Any], spec: CalibrateSpec) -> str:
    """The tail-calibrated configuration as TOML: ``[diagnoser]`` with every v2 detector's
    ``threshold_<channel>_<detector>`` [nats] (the paper's detection: gamma_i = exp of the
    ln g threshold), read by DiagnoserConfig.from_toml and ``build_fmu.py --config``; plus
    a ``[calibration]`` table of provenance (fits, intervals, hours, seeds)."""
    import dataclasses

    import tomli_w

    fields = {f.name for f in dataclasses.fields(base)}
    changes: dict[str, Any] = {}
    stats = analysis["statistics"]
    if getattr(base, "detection", "paper") == "v2":
        for name, st in stats.items():
            key = "threshold_" + name.replace(".", "_")
            if key not in fields:
                raise ValueError(f"calibration: detector {name!r} has no DiagnoserConfig "
                                 f"field {key}")
            changes[key] = float(st["threshold"])
        if "hold" in analysis:
            changes["hold_fraction"] = round(analysis["hold"]["hold_fraction"], 4)
    else:
        for i, name in enumerate(("g1", "g2", "g3")):
            changes[f"gamma{i + 1}"] = max(1.0, float(math.exp(min(stats[name]["threshold"],
                                                                    700.0))))
        changes["alarm_rule"] = spec.alarm_rule
    cfg = base.replace(**changes)
    prov = {"design": "tail", "false_alarm_per_hour": spec.false_alarm_per_hour,
            "per_detector_per_hour": analysis["per_detector_per_hour"],
            "block_s": analysis["block_s"], "flights": analysis["flights"],
            "hours": analysis["hours"], "hours_by_turbulence": analysis["hours_by_turbulence"],
            "seeds": analysis["seeds"],
            "detectors": {name: {"model": st["model"], "threshold": st["threshold"],
                                 "point": st.get("point", st["threshold"]),
                                 "ci95": st["ci95"], "n_blocks": st["n_blocks"],
                                 "ks_D": st["ks"].get(st["model"], {}).get("D", math.nan)}
                          for name, st in stats.items()}}
    if spec.threshold_confidence is not None:
        prov["threshold_confidence"] = spec.threshold_confidence
    if "hold" in analysis:
        prov["hold"] = {"hold_fraction": changes["hold_fraction"],
                        "hold_blocks": analysis["hold"]["hold_blocks"],
                        "quantile_by_channel": {ch: round(c["quantile"], 4) for ch, c in
                                                analysis["hold"]["channels"].items()}}
    header = ("# Thresholds calibrated by `airspeed-fdi calibrate` (tail design): upper-tail\n"
              "# fit of the 60-s block maxima of each detector's floated statistic on\n"
              "# fault-free flights, each detector at (false alarms per hour) / (number of\n"
              "# detectors); read by DiagnoserConfig.from_toml and build_fmu.py --config.\n")
    return header + tomli_w.dumps({"diagnoser": cfg.to_dict(), "calibration": prov})


def to_json(analysis: dict[str, Any]) -> str:
    return json.dumps(analysis, indent=2, default=float)
