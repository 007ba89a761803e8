"""``evaluate``: every figure of the issue, for our diagnosis, the paper's and the baselines.

Tasks (seeds from :data:`spec.EVALUATION_SEED0`, so never a calibration flight):
fault-free flights per turbulence level; pitot steps (45) and ramps (46) over a grid of sizes
(and slopes) with ``seeds_per_size`` flights each; clogging, icing with recovery, GPS bias,
thrust loss and engine failure.  Every flight runs every scheme and both baselines.

A fault counts as *detected* by a method when it raises an alarm (a rising edge) between onset
and the end of the flight (``detect_window_s`` after the fault is complete); by a residual when
``g_i >= gamma_i`` in that time.  False alarms are the alarm rising edges in fault-free time
after start-up (fault-free flights and the part of fault flights before onset).

The section-4 figures of issue 13 (per turbulence level and fault group, detection inside the
goals' windows, ROC, the goal table) are :mod:`airspeed_fdi.campaign.levels`, added to the
analysis as ``levels`` and ``goal_tables``.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any

import numpy as np

from airspeed_fdi.campaign.baselines import BASELINES
from airspeed_fdi.campaign.levels import analyse_levels, fault_began, goal_table
from airspeed_fdi.campaign.spec import EvaluateSpec
from airspeed_fdi.campaign.stats import binomial_ci, poisson_rate_ci, smallest_magnitude
from airspeed_fdi.campaign.tasks import FlightTask, scheme_pairs
from airspeed_fdi.faults import FAULT_NONE, FAULT_SHORT

#: the paper's Table III: residual -> (A_s [m/s], A_r [m/s], s_r [m/s^2])
PAPER_TABLE3 = {"R1": (6.5, 7.5, 0.50), "R2": (4.8, 5.0, 0.35)}
#: fault code -> column of the confusion matrix (no alarm = "missed")
FAULT_CODES = {**FAULT_SHORT, FAULT_NONE: "missed"}
TRUE_CLASSES = ("pitot", "gps", "propulsion")
P_REQUIRED = 0.95
#: sizes of the isolation/clog/icing faults: (magnitude, rate); None = the scenario's own
#: (gps_bias and thrust_loss sizes are EvaluateSpec fields)
OTHER_FAULT_SIZE = {"icing": (8.0, 0.5)}


def onset_fraction(seed: int) -> float:
    """u in [0, 1) of a fault flight's onset shift (:attr:`EvaluateSpec.onset_spread_s`),
    a function of its seed only: the same campaign gives the same onsets."""
    return float(np.random.default_rng([seed, 0x0A5E7]).random())


def evaluation_tasks(spec: EvaluateSpec, schemes: dict[str, Any]) -> list[FlightTask]:
    """All flights of an evaluation campaign (fault flights at every ``fault_turbulence``)."""
    pairs = scheme_pairs(schemes)
    seed = spec.seed0
    tasks = []

    def add(**kw: Any) -> None:
        nonlocal seed
        kw.setdefault("window_s", spec.windows.get(kw["kind"]))
        if kw["kind"] != "h0" and spec.onset_spread_s > 0.0:  # the onset's phase
            shift = round(spec.onset_spread_s * onset_fraction(seed), 1)
            kw["onset_s"] += shift
            kw["duration_s"] += shift
        tasks.append(FlightTask(seed=seed, settle_s=spec.settle_s, schemes=pairs,
                                backend=spec.backend,
                                extra=tuple(sorted(spec.scenario.items())), **kw))
        seed += 1

    for level in spec.turbulence:
        for _ in range(spec.h0_flights_per_level):
            add(kind="h0", duration_s=spec.h0_duration_s, turbulence=level)
    for level in spec.fault_turbulence:
        for size in spec.step_sizes:
            for _ in range(spec.seeds_per_size):
                add(kind="step", duration_s=spec.onset_s + spec.detect_window_s,
                    turbulence=level, magnitude=size, onset_s=spec.onset_s)
        for slope in spec.ramp_slopes:
            for size in spec.ramp_sizes:
                for _ in range(spec.seeds_per_size):
                    add(kind="ramp",
                        duration_s=spec.onset_s + size / slope + spec.detect_window_s,
                        turbulence=level, magnitude=size, rate=slope, onset_s=spec.onset_s)
        for kind in spec.other_faults:
            sizes: tuple[tuple[float | None, float | None], ...]
            if kind == "gps_bias":
                sizes = tuple((a, None) for a in spec.gps_bias_sizes)
            elif kind == "thrust_loss":
                sizes = tuple((a, spec.thrust_loss_rate) for a in spec.thrust_loss_sizes)
            else:
                sizes = (OTHER_FAULT_SIZE.get(kind, (None, None)),)
            for magnitude, rate in sizes:
                for _ in range(spec.flights_per_fault):
                    add(kind=kind, duration_s=spec.other_fault_duration_s, turbulence=level,
                        onset_s=spec.onset_s, magnitude=magnitude, rate=rate)
    return tasks


def _detected(r: dict[str, Any], method: str) -> float | None:
    """Detection delay [s] of ``method`` on a fault flight, None if not detected."""
    onset = float(r["onset_s"])
    t = np.asarray(r[f"{method}.alarm_t"], dtype=float)
    after = t[t >= onset] if math.isfinite(onset) else t[:0]
    return float(after[0] - onset) if after.size else None


def _first_code(r: dict[str, Any], method: str) -> int:
    onset = float(r["onset_s"])
    t = np.asarray(r[f"{method}.alarm_t"], dtype=float)
    codes = np.asarray(r[f"{method}.alarm_code"])
    idx = np.flatnonzero(t >= onset) if math.isfinite(onset) else []
    return int(codes[idx[0]]) if len(idx) else 0


def false_alarms(items: list[tuple[FlightTask, dict]], method: str) -> dict[str, Any]:
    """False alarms per flight hour (with 95 % interval) per turbulence level and overall."""
    counts: dict[str, int] = defaultdict(int)
    hours: dict[str, float] = defaultdict(float)
    for task, r in items:
        onset = float(r["onset_s"])
        t = np.asarray(r[f"{method}.alarm_t"], dtype=float)
        end = onset if math.isfinite(onset) else math.inf
        n = int(np.sum((t >= task.settle_s) & (t < end)))
        for key in (task.turbulence, "all"):
            counts[key] += n
            hours[key] += float(r["ff_hours"])
    out = {}
    for key in hours:
        rate, lo, hi = poisson_rate_ci(counts[key], hours[key])
        out[key] = {"count": counts[key], "hours": hours[key], "per_hour": rate,
                    "ci95": [lo, hi]}
    return out


def _detectors(method: str, is_scheme: bool) -> list[str]:
    return ["R1", "R2", "R3", "combined"] if is_scheme else ["combined"]


def _hit(r: dict[str, Any], method: str, detector: str) -> bool:
    if detector == "combined":
        return _detected(r, method) is not None
    i = int(detector[1]) - 1
    return bool(np.isfinite(np.asarray(r[f"{method}.cross"])[i]))


def smallest_detected(groups: dict[float, list[dict]], method: str, detector: str,
                      p_required: float = P_REQUIRED) -> dict[str, Any]:
    """Smallest size detected with >= p_required probability, it and every larger size.

    ``groups`` maps fault size -> result dicts.  Returns the size (None if none qualifies;
    a magnitude when sizes of both signs were flown: :func:`stats.smallest_magnitude`), and
    the detection fraction with its 95 % interval at every size.
    """
    rows = []
    for size in sorted(groups):
        k = sum(_hit(r, method, detector) for r in groups[size])
        p, lo, hi = binomial_ci(k, len(groups[size]))
        rows.append({"size": size, "detected": k, "flights": len(groups[size]),
                     "p": p, "ci95": [lo, hi]})
    smallest = smallest_magnitude({row["size"]: row["p"] for row in rows}, p_required)
    return {"smallest": smallest, "by_size": rows}


def delays(groups: dict[float, list[dict]], method: str) -> list[dict[str, Any]]:
    """Detection delay distribution [s] per fault size."""
    out = []
    for size in sorted(groups):
        d = [x for x in (_detected(r, method) for r in groups[size]) if x is not None]
        q = np.percentile(d, [0, 50, 90, 100]).tolist() if d else [math.nan] * 4
        out.append({"size": size, "detected": len(d), "flights": len(groups[size]),
                    "min": q[0], "median": q[1], "p90": q[2], "max": q[3], "all": d})
    return out


def confusion(items: list[tuple[FlightTask, dict]], method: str) -> dict[str, Any]:
    """Isolation confusion matrix: true class -> {isolated as: count} over fault flights."""
    matrix = {c: {name: 0 for name in FAULT_CODES.values()} for c in TRUE_CLASSES}
    for task, r in items:
        if task.fault_class in matrix:
            matrix[task.fault_class][FAULT_CODES.get(_first_code(r, method),
                                                     "undetermined")] += 1
    detected = sum(v for row in matrix.values() for k, v in row.items() if k != "missed")
    correct = sum(matrix[c][c] for c in TRUE_CLASSES)
    return {"matrix": matrix, "detected": detected, "correct": correct,
            "accuracy": correct / detected if detected else math.nan}


def roc(h0: list[dict], h1: list[dict], method: str, score: str = "comb",
        n: int = 60) -> dict[str, list[float]]:
    """Detection probability against false alarms per hour, sweeping the threshold.

    The combined score's false alarms come from its 60-s block maxima where the flights
    have them (runs of blocks reaching the threshold, :mod:`airspeed_fdi.campaign.roc`),
    else, as for g1/g2, from the fault-free episode maxima."""
    hours = sum(float(r["ff_hours"]) for r in h0)
    peaks = np.array([float(r[f"{method}.h1_{score}"]) for r in h1])
    peaks = peaks[np.isfinite(peaks)]
    if all(f"{method}.bm_{score}" in r for r in h0) and h0:
        from airspeed_fdi.campaign.roc import crossing_floors, roc_curve

        bm = [np.asarray(r[f"{method}.bm_{score}"], float) for r in h0]
        curve = roc_curve(np.concatenate(bm), hours, peaks,
                          floors=np.concatenate([crossing_floors(b) for b in bm]))
        return {k: curve[k] for k in ("threshold", "false_alarm_per_hour", "p_detect")}
    ep = np.concatenate([np.asarray(r[f"{method}.ep_{score}"], float) for r in h0] or
                        [np.zeros(0)])
    values = np.concatenate([ep, peaks, [1.0]])
    values = values[values > 0]
    if values.size == 0 or hours <= 0:
        return {"threshold": [], "false_alarm_per_hour": [], "p_detect": []}
    grid = np.geomspace(max(values.min(), 1e-3), values.max() * 1.01, n)
    fa = [float(np.sum(ep >= s)) / hours for s in grid]
    pd = [float(np.mean(peaks >= s)) if peaks.size else math.nan for s in grid]
    return {"threshold": grid.tolist(), "false_alarm_per_hour": fa, "p_detect": pd}


def clogging(items: list[tuple[FlightTask, dict]], method: str, gamma1: float | None
             ) -> dict[str, Any]:
    """Delay, time left before loss of control and Gumbel P_D (Section VIII-B) on clogging."""
    from airspeed_fdi.thresholds import detection_probability

    flights = [r for t, r in items if t.kind == "clog"]
    out: dict[str, Any] = {"flights": len(flights)}
    if not flights:
        return out
    d, left = [], []
    for r in flights:
        delay = _detected(r, method)
        if delay is not None:
            d.append(delay)
            loc = float(r["loss_of_control_s"])
            if math.isfinite(loc):
                left.append(loc - (float(r["onset_s"]) + delay))
    out.update({"detected": len(d), "delay_s": d, "time_left_s": left,
                "lost_control": int(sum(math.isfinite(float(r["loss_of_control_s"]))
                                        for r in flights))})
    key = f"{method}.h1_g1_series"
    if gamma1 is not None and all(key in r for r in flights):
        h1 = np.concatenate([np.asarray(r[key], float) for r in flights])
        h1 = h1[np.isfinite(h1) & (h1 > 0)]
        if h1.size >= 2 and np.ptp(h1) > 0:
            out["p_detect_gumbel"] = detection_probability(h1, gamma1, "gumbel",
                                                           log_scale=True)
            out["p_detect_empirical"] = detection_probability(h1, gamma1, "empirical")
    return out


def icing(items: list[tuple[FlightTask, dict]], method: str) -> dict[str, Any]:
    """False resets (return to normal while the fault is still on) and reset delay."""
    flights = [r for t, r in items if t.kind == "icing"]
    false_resets, reset_delays, detected = 0, [], 0
    for r in flights:
        onset, end = float(r["onset_s"]), float(r["fault_end_s"])
        if _detected(r, method) is None:
            continue
        detected += 1
        rest = np.asarray(r[f"{method}.restore_t"], float)
        stop = end if math.isfinite(end) else math.inf
        false_resets += int(np.sum((rest >= onset) & (rest < stop)))
        if math.isfinite(end):
            later = rest[rest >= end]
            if later.size:
                reset_delays.append(float(later[0] - end))
    return {"flights": len(flights), "detected": detected, "false_resets": false_resets,
            "reset_delay_s": reset_delays,
            "never_reset": detected - len(reset_delays)}


def analyse_evaluation(results: list[dict[str, Any]], schemes: dict[str, Any],
                       spec: EvaluateSpec) -> dict[str, Any]:
    """Every figure of the evaluation, per method (schemes, then the baselines)."""
    items = [(FlightTask.from_json(str(r["task"])), r) for r in results]
    # a fault flight lost before its onset never had its fault: no detection figure counts
    # it (its hours before the loss stay fault-free hours; airspeed_fdi.campaign.levels)
    faults = [(t, r) for t, r in items if t.kind == "h0" or fault_began(r)]
    methods = list(schemes) + list(BASELINES)
    steps: dict[float, list] = defaultdict(list)
    ramps: dict[float, dict[float, list]] = defaultdict(lambda: defaultdict(list))
    for t, r in faults:
        if t.kind == "step":
            steps[float(t.magnitude)].append(r)
        elif t.kind == "ramp":
            ramps[float(t.rate)][float(t.magnitude)].append(r)
    all_ff = [r for _, r in items]
    out: dict[str, Any] = {"flights": len(items),
                           "flight_hours": sum(t.hours for t, _ in items),
                           "fault_free_hours": sum(float(r["ff_hours"]) for r in all_ff),
                           "methods": {}}
    for m in methods:
        is_scheme = m in schemes
        table = {}
        for det in _detectors(m, is_scheme):
            row = {"step": smallest_detected(steps, m, det)}
            for slope, groups in sorted(ramps.items()):
                row[f"ramp@{slope:g}"] = smallest_detected(groups, m, det)
            table[det] = row
        ref_size = (min(steps, key=lambda a: abs(a - spec.roc_step)) if steps else None)
        ref = steps.get(ref_size, [])
        out["roc_step"] = ref_size
        res = {
            "false_alarms": false_alarms(items, m),
            "table3": table,
            "step_delay": delays(steps, m),
            "ramp_delay": {f"{s:g}": delays(g, m) for s, g in sorted(ramps.items())},
            "confusion": confusion(faults, m),
            "roc": {"comb": roc(all_ff, ref, m)},
            "icing": icing(faults, m),
        }
        gamma1 = schemes[m].gamma1 if is_scheme else None
        res["clogging"] = clogging(faults, m, gamma1)
        if is_scheme:
            res["roc"]["g1"] = roc(all_ff, ref, m, "g1")
            res["roc"]["g2"] = roc(all_ff, ref, m, "g2")
            res["config"] = {"gamma1": schemes[m].gamma1, "gamma2": schemes[m].gamma2,
                             "gamma3": schemes[m].gamma3, "alarm_rule": schemes[m].alarm_rule}
        out["methods"][m] = res
    out["goals"] = goals(out, spec)
    out["levels"] = analyse_levels(items, methods, list(BASELINES))
    out["goal_scheme"] = (spec.goal_scheme if spec.goal_scheme in schemes
                          else next(iter(schemes), ""))
    out["goal_tables"] = {m: goal_table(out["levels"], m, list(BASELINES))
                          for m in methods}
    if "paper" in out["methods"]:
        out["paper_comparison"] = paper_comparison(out["methods"]["paper"]["table3"])
    return out


def paper_comparison(table: dict[str, Any]) -> dict[str, Any]:
    """Our paper-scheme Table III against the paper's, as ratios (goal: within 30 %)."""
    out = {}
    for det, (a_s, a_r, s_r) in PAPER_TABLE3.items():
        row = table.get(det, {})
        step = row.get("step", {}).get("smallest")
        ramp = row.get(f"ramp@{s_r:g}", {}).get("smallest")
        out[det] = {"paper_step": a_s, "sim_step": step,
                    "step_ratio": step / a_s if step else None,
                    "paper_ramp": a_r, "slope": s_r, "sim_ramp": ramp,
                    "ramp_ratio": ramp / a_r if ramp else None}
    return out


def goals(out: dict[str, Any], spec: EvaluateSpec) -> dict[str, Any]:
    """The issue's goals, per method: reached or not, with the measured value."""
    res = {}
    for m, r in out["methods"].items():
        fa = r["false_alarms"].get("moderate", r["false_alarms"].get("all", {}))
        comb = r["table3"]["combined"]
        ramps = [v["smallest"] for k, v in comb.items() if k.startswith("ramp@")]
        ten = [d for d in r["step_delay"] if d["size"] == 10.0]
        res[m] = {
            "false_alarm_per_hour_moderate": fa.get("per_hour"),
            "false_alarm_ci95_upper": (fa.get("ci95") or [None, None])[1],
            "step_smallest": comb["step"]["smallest"],
            "ramp_smallest_worst_slope": (None if not ramps or None in ramps
                                          else max(ramps)),
            "step10_median_delay_s": ten[0]["median"] if ten else None,
            "step10_max_delay_s": ten[0]["max"] if ten else None,
            "isolation_accuracy": r["confusion"]["accuracy"],
        }
    return res
