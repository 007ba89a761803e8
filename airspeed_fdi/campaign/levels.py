"""Section-4 evaluation: per turbulence level and fault family, every method side by side.

For each level (the fault flights flown at it and its fault-free hours) and each fault
group (family and size: ``step 5``, ``ramp 4 @0.35``, ``clog``, ``gps_bias 5``,
``thrust_loss 0.3``, ...), and for every method (each configured scheme and both autopilot
baselines, on the same flights):

* the ROC (:mod:`airspeed_fdi.campaign.roc`): P_D in the detection window against false
  alarms per hour on the level's fault-free hours, thresholds swept;
* at the shipped operating point: P_D with its 95 % Clopper-Pearson and Wilson intervals,
  the detection delay (median, p95), the isolated fault of each detection (confusion
  matrix true family x fault code, correct-isolation fraction), false returns to normal
  while the fault persists, for the clog the time left before loss of control;
* false alarms per hour with the 95 % interval and one-sided upper bound (Poisson);
* every figure split inside / outside turbulence patches (the flights' truth: a fault
  flight is "inside" when its detection window touches a patch or comes within
  ``PATCH_GUARD_S`` of one; a false alarm when it is raised there).

A fault is *detected* when the method's alarm rises between the onset and the end of the
detection window (``FlightTask.window_s`` after the fault is complete; clog: before loss of
control).  The isolated fault is the code ``isolation_time`` after that edge.  A fault flight
that lost control before its onset (patchy moderate turbulence does, ~12 % of its hours)
never had its fault: it is left out of the fault groups (counted as ``lost_before_onset``);
its hours before the loss still count as fault-free hours.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any

import numpy as np

from airspeed_fdi.campaign.roc import (
    FA_GRID,
    crossing_floors,
    dominates,
    pd_at_fa,
    roc_curve,
    roc_point,
)
from airspeed_fdi.campaign.stats import (
    binomial_ci,
    poisson_rate_ci,
    poisson_upper,
    smallest_magnitude,
    wilson_ci,
)
from airspeed_fdi.campaign.tasks import FAULT_CLASS, FlightTask
from airspeed_fdi.faults import FAULT_NONE, FAULT_SHORT

#: isolation columns: every fault code's one-word name, and "missed" (no alarm in window)
CODE_COLUMNS = tuple(v for k, v in FAULT_SHORT.items() if k != FAULT_NONE) + ("missed",)
#: the fault code a method should give each true class
EXPECTED = {"pitot": "pitot", "gps": "gps", "propulsion": "propulsion"}
Item = tuple[FlightTask, dict[str, Any]]


def group_label(task: FlightTask) -> str:
    """A fault group's name: the kind, its size and (ramps) its slope."""
    if task.kind == "ramp":
        return f"ramp {task.magnitude:g} @{task.rate:g}"
    if task.magnitude is not None and task.kind in ("step", "gps_bias", "thrust_loss"):
        return f"{task.kind} {task.magnitude:g}"
    return task.kind


def detection(task: FlightTask, r: dict[str, Any], method: str) -> tuple[float | None, int]:
    """(delay [s] of the first alarm edge inside the detection window or None, its final
    fault code; 0 if none)."""
    onset = float(r["onset_s"])
    if not math.isfinite(onset):
        return None, 0
    t = np.asarray(r[f"{method}.alarm_t"], float)
    codes = np.asarray(r.get(f"{method}.alarm_code_final", r[f"{method}.alarm_code"]))
    end = float(r.get("window_end_s", math.inf))
    loc = float(r.get("loss_of_control_s", math.nan))
    if math.isfinite(loc):
        end = min(end, loc)
    idx = np.flatnonzero((t >= onset) & (t <= end))
    if not idx.size:
        return None, 0
    return float(t[idx[0]] - onset), int(codes[idx[0]])


def false_returns(r: dict[str, Any], method: str, delay: float | None) -> int:
    """Returns to normal after the detection while the fault is still present."""
    if delay is None:
        return 0
    onset = float(r["onset_s"])
    stop = float(r.get("fault_end_s", math.nan))
    loc = float(r.get("loss_of_control_s", math.nan))
    stop = min(x for x in (stop, loc, math.inf) if not math.isnan(x))
    rest = np.asarray(r[f"{method}.restore_t"], float)
    return int(np.sum((rest > onset + delay) & (rest < stop)))


def _proportion(k: int, n: int) -> dict[str, Any]:
    p, lo, hi = binomial_ci(k, n)
    _, wlo, whi = wilson_ci(k, n)
    return {"k": k, "n": n, "p": p, "ci95": [lo, hi], "wilson95": [wlo, whi]}


def _quantiles(d: list[float]) -> dict[str, float]:
    if not d:
        return {"median": math.nan, "p95": math.nan, "max": math.nan}
    q = np.percentile(d, [50, 95, 100])
    return {"median": float(q[0]), "p95": float(q[1]), "max": float(q[2])}


def fault_began(r: dict[str, Any]) -> bool:
    """The flight reached its fault's onset (not lost before it)."""
    loc = float(r.get("loss_of_control_s", math.nan))
    return not (math.isfinite(loc) and loc < float(r["onset_s"]))


def group_figures(flights: list[Item], method: str) -> dict[str, Any]:
    """Operating-point figures of one method on one fault group."""
    delays: list[float] = []
    split: dict[str, list[int]] = {"inside": [0, 0], "outside": [0, 0]}
    codes: dict[str, int] = dict.fromkeys(CODE_COLUMNS, 0)
    resets, left, left_ok = 0, [], 0
    for task, r in flights:
        delay, code = detection(task, r, method)
        where = "inside" if bool(r.get("window_in_patch", False)) else "outside"
        split[where][1] += 1
        if delay is None:
            codes["missed"] += 1
            continue
        split[where][0] += 1
        delays.append(delay)
        codes[FAULT_SHORT.get(code, "undetermined")] += 1
        resets += false_returns(r, method, delay)
        if task.kind == "clog":
            loc = float(r.get("loss_of_control_s", math.nan))
            remaining = loc - (float(r["onset_s"]) + delay) if math.isfinite(loc) else math.inf
            left.append(remaining)
            left_ok += remaining >= CLOG_MARGIN_S
    k = len(delays)
    cls = flights[0][0].fault_class if flights else "none"
    right = codes.get(EXPECTED.get(cls, ""), 0)
    out = {"detected": _proportion(k, len(flights)),
           "inside": _proportion(*split["inside"]), "outside": _proportion(*split["outside"]),
           "delay_s": {**_quantiles(delays), "all": delays},
           "codes": codes, "isolated_correctly": _proportion(right, len(flights)),
           "correct_of_detected": right / k if k else math.nan,
           "false_returns": resets}
    if left:
        finite = [x for x in left if math.isfinite(x)]
        out["clog"] = {"time_left_s": left, "min_time_left_s": min(finite) if finite else
                       math.inf, "detected_with_margin": _proportion(left_ok, len(flights)),
                       "margin_s": CLOG_MARGIN_S}
    return out


CLOG_MARGIN_S = 120.0  #: goal: clog detected at least this long before loss of control [s]


def false_alarm_figures(items: list[Item], method: str) -> dict[str, Any]:
    """Operating-point false alarms per hour, all / inside / outside patches."""
    counts = {"all": 0, "inside": 0, "outside": 0}
    hours = {"all": 0.0, "inside": 0.0, "outside": 0.0}
    for task, r in items:
        onset = float(r["onset_s"])
        t = np.asarray(r[f"{method}.alarm_t"], float)
        end = onset if math.isfinite(onset) else math.inf
        sel = (t >= task.settle_s) & (t < end)
        inside = np.asarray(r.get(f"{method}.alarm_in", np.zeros(t.size, bool)), bool)
        counts["all"] += int(sel.sum())
        counts["inside"] += int((sel & inside).sum())
        counts["outside"] += int((sel & ~inside).sum())
        h, h_in = float(r["ff_hours"]), float(r.get("ff_hours_in", 0.0))
        hours["all"] += h
        hours["inside"] += h_in
        hours["outside"] += h - h_in
    out = {}
    for key in counts:
        rate, lo, hi = poisson_rate_ci(counts[key], hours[key])
        out[key] = {"count": counts[key], "hours": hours[key], "per_hour": rate,
                    "ci95": [lo, hi], "upper95": poisson_upper(counts[key], hours[key])}
    return out


def _pooled_episodes(items: list[Item], method: str, score: str = "comb"
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(peaks, floors, patch flags) of the fault-free false-alarm candidates: the 60-s block
    maxima with the previous block's as floor (``bm_``), or the episode maxima (``ep_``,
    floor -inf) of flights stored without blocks."""
    eps, floors, flags = [], [], []
    for _, r in items:
        if f"{method}.bm_{score}" in r:
            e = np.asarray(r[f"{method}.bm_{score}"], float)
            f = crossing_floors(e)
            g = np.asarray(r.get(f"{method}.bm_{score}_in", np.zeros(e.size, bool)), bool)
        else:
            e = np.asarray(r.get(f"{method}.ep_{score}", []), float)
            f = np.full(e.size, -np.inf)
            g = np.asarray(r.get(f"{method}.ep_{score}_in", np.zeros(e.size, bool)), bool)
        eps.append(e)
        floors.append(f)
        flags.append(g)
    if not eps:
        return np.zeros(0), np.zeros(0), np.zeros(0, bool)
    return np.concatenate(eps), np.concatenate(floors), np.concatenate(flags)


def level_roc(items: list[Item], flights: list[Item], method: str) -> dict[str, Any]:
    """ROC of one method for one fault group, against the level's fault-free hours (all,
    and the outside-patch part: episodes and hours away from patches)."""
    ep, floors, inside = _pooled_episodes(items, method)
    hours = sum(float(r["ff_hours"]) for _, r in items)
    hours_in = sum(float(r.get("ff_hours_in", 0.0)) for _, r in items)
    h1w = np.array([float(r.get(f"{method}.h1w_comb", math.nan)) for _, r in flights])
    pre = np.array([float(r.get(f"{method}.pre_comb", -math.inf)) for _, r in flights])
    out = np.array([not bool(r.get("window_in_patch", False)) for _, r in flights], bool)
    curve = roc_curve(ep, hours, h1w, pre, floors)
    curve["pd_at_fa"] = pd_at_fa(curve)
    curve["shipped"] = list(roc_point(ep, hours, h1w, 1.0, pre, floors))
    outside = roc_curve(ep[~inside], hours - hours_in, h1w[out], pre[out], floors[~inside])
    outside["pd_at_fa"] = pd_at_fa(outside)
    return {"all": curve, "outside": outside}


def analyse_levels(items: list[Item], methods: list[str], baselines: list[str]
                   ) -> dict[str, Any]:
    """Every section-4 figure per turbulence level, fault group and method."""
    by_level: dict[str, list[Item]] = defaultdict(list)
    for task, r in items:
        by_level[task.turbulence].append((task, r))
    out: dict[str, Any] = {}
    for level, level_items in sorted(by_level.items()):
        groups: dict[str, list[Item]] = defaultdict(list)
        lost: dict[str, int] = defaultdict(int)
        for task, r in level_items:
            if task.kind == "h0":
                continue
            if fault_began(r):
                groups[group_label(task)].append((task, r))
            else:
                lost[group_label(task)] += 1
        res: dict[str, Any] = {
            "fault_free_hours": sum(float(r["ff_hours"]) for _, r in level_items),
            "fault_free_hours_inside": sum(float(r.get("ff_hours_in", 0.0))
                                           for _, r in level_items),
            "patch_truth": all(bool(r.get("patch_truth", False)) for _, r in level_items),
            "false_alarms": {m: false_alarm_figures(level_items, m) for m in methods},
            "groups": {}, "confusion": {}, "isolation": {}}
        for label in sorted(groups, key=_group_order):
            flights = groups[label]
            g = {"kind": flights[0][0].kind, "magnitude": flights[0][0].magnitude,
                 "rate": flights[0][0].rate, "flights": len(flights),
                 "lost_before_onset": lost.get(label, 0),
                 "window_s": flights[0][0].window_s, "methods": {}}
            for m in methods:
                g["methods"][m] = {**group_figures(flights, m),
                                   "roc": level_roc(level_items, flights, m)}
            for m in methods:
                if m in baselines:
                    continue
                g["methods"][m]["roc_above_baselines"] = {
                    b: dominates(g["methods"][m]["roc"]["all"], g["methods"][b]["roc"]["all"])
                    for b in baselines}
            res["groups"][label] = g
        for m in methods:
            matrix: dict[str, dict[str, int]] = {}
            for g in res["groups"].values():
                row = matrix.setdefault(FAULT_CLASS[g["kind"]],
                                        dict.fromkeys(CODE_COLUMNS, 0))
                for c, v in g["methods"][m]["codes"].items():
                    row[c] += v
            detected = sum(v for row in matrix.values() for c, v in row.items()
                           if c != "missed")
            correct = sum(row.get(EXPECTED[c], 0) for c, row in matrix.items()
                          if c in EXPECTED)
            res["confusion"][m] = matrix
            res["isolation"][m] = {"detected": detected, "correct": correct,
                                   "fraction": correct / detected if detected else math.nan,
                                   **_proportion(correct, detected)}
        out[level] = res
    return out


def _group_order(label: str) -> tuple[int, float, str]:
    order = ("step", "ramp", "clog", "icing", "gps_bias", "thrust_loss", "engine_failure")
    kind, *rest = label.split(" ")
    size = float(rest[0]) if rest else 0.0
    return (order.index(kind) if kind in order else 9, size, label)


# ------------------------------------------------------------------ the goals
#: level -> goal values: smallest step / ramp (at 0.35 m/s^2) [m/s], 10-m/s step median delay
GOAL_LIMITS = {"light": {"step": 3.0, "ramp": 4.0, "delay10": 1.5},
               "moderate": {"step": 4.0, "ramp": 6.0, "delay10": 2.0}}
GOAL_FA_PER_HOUR = 0.01  #: the 95 % upper bound of false alarms per hour must be below this
GOAL_HOURS = 300.0  #: ... over at least this many held-out fault-free hours per level
GOAL_P_STEP = 0.95
GOAL_SLOPE = 0.35
ROC_STEPS = (3.0, 5.0, 6.5)  #: step sizes whose ROC must lie above the baselines'


def _smallest(level: dict[str, Any], method: str, kind: str, slope: float | None
              ) -> tuple[float | None, dict[float, dict[str, Any]]]:
    """Smallest size detected with >= 95 % whose larger sizes all are too (a magnitude, both
    signs counted: :func:`stats.smallest_magnitude`), and P_D by size."""
    rows = {}
    for g in level["groups"].values():
        if g["kind"] != kind or (slope is not None and not math.isclose(g["rate"] or 0, slope)):
            continue
        rows[float(g["magnitude"])] = g["methods"][method]["detected"]
    smallest = smallest_magnitude({size: row["p"] for size, row in rows.items()}, GOAL_P_STEP)
    return smallest, rows


def _goal(name: str, reached: bool | None, value: str, target: str) -> dict[str, Any]:
    return {"goal": name, "reached": reached, "measured": value, "target": target}


def _pct(d: dict[str, Any]) -> str:
    if not d or not d.get("n"):
        return "n/d"
    return f"{d['p']:.2f} [{d['ci95'][0]:.2f}, {d['ci95'][1]:.2f}] ({d['k']}/{d['n']})"


def goal_table(levels: dict[str, Any], method: str, baselines: list[str]
               ) -> dict[str, list[dict[str, Any]]]:
    """The issue's goal table for ``method``, per level: reached or not, measured value with
    its 95 % interval (n/d: the campaign flew no such fault)."""
    out = {}
    for level, res in levels.items():
        lim = GOAL_LIMITS.get(level)
        if lim is None:
            continue
        rows = []
        fa = res["false_alarms"][method]["all"]
        rows.append(_goal(
            "false alarms <= 0.01/h (95 % upper bound, >= 300 h)",
            fa["hours"] >= GOAL_HOURS and fa["upper95"] <= GOAL_FA_PER_HOUR,
            f"{fa['per_hour']:.3g}/h, upper {fa['upper95']:.3g}/h ({fa['count']} in "
            f"{fa['hours']:.1f} h)", f"<= {GOAL_FA_PER_HOUR}/h over >= {GOAL_HOURS:g} h"))
        for kind, key, slope in (("step", "step", None), ("ramp", "ramp", GOAL_SLOPE)):
            smallest, by_size = _smallest(res, method, kind, slope)
            at = by_size.get(lim[key])
            rows.append(_goal(
                f"pitot {kind} detected >= 95 %" + (" (0.35 m/s^2)" if slope else ""),
                None if not by_size else smallest is not None and smallest <= lim[key],
                f"smallest {smallest if smallest is not None else 'none'} m/s; at "
                f"{lim[key]:g} m/s: {_pct(at) if at else 'not flown'}",
                f"<= {lim[key]:g} m/s"))
        ten = [g for g in res["groups"].values() if g["kind"] == "step"
               and math.isclose(g["magnitude"], 10.0)]
        if ten:
            d = ten[0]["methods"][method]["delay_s"]
            rows.append(_goal("10 m/s step, median delay", d["median"] < lim["delay10"],
                              f"{d['median']:.2f} s (p95 {d['p95']:.2f} s)",
                              f"< {lim['delay10']:g} s"))
        else:
            rows.append(_goal("10 m/s step, median delay", None, "not flown",
                              f"< {lim['delay10']:g} s"))
        clog = [g for g in res["groups"].values() if g["kind"] == "clog"]
        if clog:
            c = clog[0]["methods"][method]
            margin = c.get("clog", {}).get("detected_with_margin", _proportion(0, c[
                "detected"]["n"]))
            rows.append(_goal("clog detected >= 95 %, >= 120 s before loss of control",
                              margin["p"] >= 0.95, _pct(margin), ">= 0.95"))
        else:
            rows.append(_goal("clog detected >= 95 %, >= 120 s before loss of control",
                              None, "not flown", ">= 0.95"))
        for kind, text in (("thrust_loss", "thrust loss detected and isolated as "
                            "propulsion"), ("gps_bias", "GPS velocity bias isolated as GPS")):
            gs = [g for g in res["groups"].values() if g["kind"] == kind]
            if gs:
                iso = gs[0]["methods"][method]["isolated_correctly"]
                rows.append(_goal(f"{text} ({gs[0]['magnitude']:g})", iso["p"] >= 0.90,
                                  _pct(iso), ">= 0.90"))
            else:
                rows.append(_goal(text, None, "not flown", ">= 0.90"))
        iso = res["isolation"][method]
        rows.append(_goal("correct isolation of all detected faults",
                          None if not iso["n"] else iso["p"] >= 0.95, _pct(iso), ">= 0.95"))
        resets = sum(g["methods"][method]["false_returns"] for g in res["groups"].values())
        rows.append(_goal("false returns to normal while the fault persists", resets == 0,
                          str(resets), "0"))
        above, checked = [], []
        for size in ROC_STEPS:
            gs = [g for g in res["groups"].values() if g["kind"] == "step"
                  and math.isclose(g["magnitude"], size)]
            if gs and method not in baselines:
                checked.append(size)
                if all(gs[0]["methods"][method]["roc_above_baselines"].values()):
                    above.append(size)
        rows.append(_goal(
            "ROC above PX4/ArduPilot-style at 0.01-1 FA/h (steps 3, 5, 6.5)",
            None if not checked else len(above) == len(checked),
            f"above for {', '.join(f'{s:g}' for s in above) or 'none'} of "
            f"{', '.join(f'{s:g}' for s in checked) or 'none flown'} m/s",
            f"at {', '.join(f'{f:g}' for f in FA_GRID)} /h"))
        out[level] = rows
    return out
