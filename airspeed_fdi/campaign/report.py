"""``report.md``, PNGs and ``results.json`` of an evaluation (and the calibration summary)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign import plots


def _f(x: Any, fmt: str = ".3g", none: str = "n/d") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return none
    return format(x, fmt)


def _q(x: Any, unit: str, fmt: str = ".3g") -> str:
    """A quantity with its unit, or ``n/d`` (not determined) without one."""
    text = _f(x, fmt)
    sep = "" if unit.startswith("/") else " "
    return text if text == "n/d" else f"{text}{sep}{unit}".rstrip()


def goal_line(method: str, g: dict[str, Any]) -> str:
    """One method's goals as a line of the console summary (units, 3 significant digits)."""
    return (f"{method:>10}: false alarms {_q(g['false_alarm_per_hour_moderate'], '/h')} "
            f"(moderate), smallest step {_q(g['step_smallest'], 'm/s')}, ramp "
            f"{_q(g['ramp_smallest_worst_slope'], 'm/s')} (worst slope), 10 m/s step delay "
            f"{_q(g['step10_median_delay_s'], 's', '.2f')} (median), isolation "
            f"{_q(g['isolation_accuracy'], '', '.1%')}")


def _json_default(x: Any) -> Any:
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def write_json(data: dict[str, Any], path: Path) -> Path:
    text = json.dumps(data, indent=1, default=_json_default, allow_nan=True)
    path.write_text(text)
    return path


def calibration_report(analysis: dict[str, Any], outdir: Path) -> list[str]:
    """Markdown lines of a calibration; the figures are written beside it."""
    lines = [f"# Calibration: {analysis['flights']} fault-free flights, "
             f"{analysis['hours']:.2f} fault-free hours", "",
             f"Requested false alarms: {analysis['false_alarm_per_hour']:g} per flight hour, "
             f"condition **{analysis['condition']}**.", "",
             "| statistic | pooled k_w | b_w worst | b_w mean | gamma worst | gamma mean | "
             "chosen gamma |", "|---|---|---|---|---|---|---|"]
    for name, st in analysis["statistics"].items():
        lines.append(f"| {name} | {st['pooled_k']:.3f} | {st['b_worst']:.3g} | "
                     f"{st['b_mean']:.3g} | {st['gamma_worst']:.4g} | {st['gamma_mean']:.4g} | "
                     f"**{st['gamma']:.4g}** |")
    lines += ["", "Threshold per turbulence level (same condition):", "",
              "| statistic | " + " | ".join(next(iter(analysis["statistics"].values()))
                                          ["gamma_by_turbulence"]) + " |"]
    lines.append("|---" * (1 + len(next(iter(analysis["statistics"].values()))
                                  ["gamma_by_turbulence"])) + "|")
    for name, st in analysis["statistics"].items():
        lines.append(f"| {name} | " + " | ".join(f"{v['gamma']:.4g}" for v in
                                                 st["gamma_by_turbulence"].values()) + " |")
    lines += ["", "![Weibull parameters](fig10_weibull_params.png)", "",
              "![Probability plot](fig9_probability_plot.png)", ""]
    return lines


def _table3_lines(ev: dict[str, Any]) -> list[str]:
    lines = ["| method | residual | A_s [m/s] | A_r [m/s] | s_r [m/s^2] |",
             "|---|---|---|---|---|"]
    for m, r in ev["methods"].items():
        for det, row in r["table3"].items():
            ramps = [(k.split("@")[1], v["smallest"]) for k, v in row.items()
                     if k.startswith("ramp@")]
            if not ramps:
                lines.append(f"| {m} | {det} | {_f(row['step']['smallest'])} | - | - |")
            for j, (slope, size) in enumerate(ramps):
                step = _f(row["step"]["smallest"]) if j == 0 else ""
                lines.append(f"| {m if j == 0 else ''} | {det if j == 0 else ''} | {step} | "
                             f"{_f(size)} | {slope} |")
    return lines


def evaluation_report(ev: dict[str, Any], outdir: Path, spec: dict[str, Any],
                      extra: list[str] | None = None) -> Path:
    """Write report.md, results.json and the PNGs of an evaluation into ``outdir``."""
    outdir.mkdir(parents=True, exist_ok=True)
    plots.table3(ev, outdir / "table3.png")
    plots.roc(ev, outdir / "roc.png", ev.get("roc_step") or 0.0)
    plots.delay(ev, outdir / "delay_vs_size.png")
    plots.confusion(ev, outdir / "confusion.png")
    write_json({"spec": spec, **ev}, outdir / "results.json")
    L = [f"# Evaluation: {ev['flights']} flights, {ev['flight_hours']:.2f} flight hours "
         f"({ev['fault_free_hours']:.2f} h fault free)", "",
         "Methods: " + ", ".join(ev["methods"]) + ". Every method saw the same flights.", "",
         "## False alarms per flight hour (95 % interval)", "",
         "| method | " + " | ".join(_levels(ev)) + " |", "|---" * (1 + len(_levels(ev))) + "|"]
    for m, r in ev["methods"].items():
        cells = []
        for level in _levels(ev):
            fa = r["false_alarms"].get(level)
            cells.append("-" if fa is None else
                         f"{fa['per_hour']:.3g} [{fa['ci95'][0]:.2g}, {fa['ci95'][1]:.2g}] "
                         f"({fa['count']} in {fa['hours']:.1f} h)")
        L.append(f"| {m} | " + " | ".join(cells) + " |")
    L += ["", "## Table III: smallest fault detected with >= 95 % probability", "",
          *_table3_lines(ev), "", "![Table III](table3.png)", ""]
    if "paper_comparison" in ev:
        L += ["Paper scheme against the paper's Table III (ratio simulated / paper):", "",
              "| residual | paper A_s | sim A_s | ratio | paper A_r (s_r) | sim A_r | ratio |",
              "|---|---|---|---|---|---|---|"]
        for det, c in ev["paper_comparison"].items():
            L.append(f"| {det} | {c['paper_step']} | {_f(c['sim_step'])} | "
                     f"{_f(c['step_ratio'], '.2f')} | {c['paper_ramp']} ({c['slope']}) | "
                     f"{_f(c['sim_ramp'])} | {_f(c['ramp_ratio'], '.2f')} |")
        L.append("")
    L += ["## Detection delay per step size [s] (median / 90 % / max, detected of flown)", "",
          "| method | " + " | ".join(f"{d['size']:g} m/s" for d in
                                     next(iter(ev["methods"].values()))["step_delay"]) + " |",
          "|---" * (1 + len(next(iter(ev["methods"].values()))["step_delay"])) + "|"]
    for m, r in ev["methods"].items():
        L.append(f"| {m} | " + " | ".join(
            f"{_f(d['median'], '.2f')} / {_f(d['p90'], '.2f')} / {_f(d['max'], '.2f')} "
            f"({d['detected']}/{d['flights']})" for d in r["step_delay"]) + " |")
    L += ["", "![delay](delay_vs_size.png)", "", "## Isolation", "",
          "| method | detected | correctly isolated | accuracy |", "|---|---|---|---|"]
    for m, r in ev["methods"].items():
        c = r["confusion"]
        L.append(f"| {m} | {c['detected']} | {c['correct']} | {_f(c['accuracy'], '.3f')} |")
    L += ["", "Baselines only declare the airspeed sensor bad: every alarm counts as 'pitot'.",
          "", "![confusion](confusion.png)", "", "## Clogging and icing", "",
          "| method | clog detected | median delay [s] | min time left before loss of control "
          "[s] | P_D Gumbel (empirical) | icing detected | false resets | median reset "
          "delay [s] | never reset |", "|---|---|---|---|---|---|---|---|---|"]
    for m, r in ev["methods"].items():
        cl, ic = r["clogging"], r["icing"]
        med = _median(cl.get("delay_s", []))
        left = min(cl["time_left_s"]) if cl.get("time_left_s") else None
        pd = (f"{_f(cl.get('p_detect_gumbel'), '.2f')} ({_f(cl.get('p_detect_empirical'), '.2f')})"
              if "p_detect_gumbel" in cl else "-")
        L.append(f"| {m} | {cl.get('detected', 0)}/{cl['flights']} | {_f(med, '.1f')} | "
                 f"{_f(left, '.1f')} | {pd} | {ic['detected']}/{ic['flights']} | "
                 f"{ic['false_resets']} | {_f(_median(ic['reset_delay_s']), '.1f')} | "
                 f"{ic['never_reset']} |")
    L += ["", "## ROC", "", f"Detection of a {ev.get('roc_step') or 0.0:g} m/s step against "
          "the false-alarm rate, sweeping each method's threshold (its own score).", "",
          "![ROC](roc.png)", "", "## Goals", "",
          "| method | FA/h moderate (95 % upper) | step | ramp (worst slope) | 10 m/s step "
          "delay median / max [s] | isolation |", "|---|---|---|---|---|---|"]
    for m, g in ev["goals"].items():
        L.append(f"| {m} | {_f(g['false_alarm_per_hour_moderate'])} "
                 f"({_f(g['false_alarm_ci95_upper'])}) | {_f(g['step_smallest'])} | "
                 f"{_f(g['ramp_smallest_worst_slope'])} | "
                 f"{_f(g['step10_median_delay_s'], '.2f')} / "
                 f"{_f(g['step10_max_delay_s'], '.2f')} | "
                 f"{_f(g['isolation_accuracy'], '.3f')} |")
    L += ["", "Targets: FA <= 0.003/h (moderate), combined step <= 3 m/s, ramp <= 4 m/s, 10 m/s "
          "step in < 2 s, isolation >= 99 %.", ""]
    L += level_lines(ev, outdir)
    if extra:
        L += extra
    path = outdir / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path


def _levels(ev: dict[str, Any]) -> list[str]:
    levels = []
    for r in ev["methods"].values():
        for k in r["false_alarms"]:
            if k not in levels:
                levels.append(k)
    order = ["none", "light", "moderate", "severe", "all"]
    return sorted(levels, key=lambda k: order.index(k) if k in order else 9)


def _median(x: list[float]) -> float | None:
    if not x:
        return None
    s = sorted(x)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def _p(d: dict[str, Any] | None) -> str:
    """A proportion with its 95 % Clopper-Pearson interval and counts."""
    if not d or not d.get("n"):
        return "-"
    return f"{d['p']:.2f} [{d['ci95'][0]:.2f}, {d['ci95'][1]:.2f}] ({d['k']}/{d['n']})"


def _fa(d: dict[str, Any]) -> str:
    if not d["hours"]:
        return "-"
    return (f"{d['per_hour']:.3g} (<= {d['upper95']:.2g}; {d['count']} in "
            f"{d['hours']:.1f} h)")


def level_lines(ev: dict[str, Any], outdir: Path) -> list[str]:
    """Markdown of the section-4 evaluation (per level and fault group) and its ROC PNGs."""
    levels = ev.get("levels") or {}
    if not levels:
        return []
    paths = {p.stem: p for p in plots.roc_levels(ev, outdir)}
    L = ["## Per turbulence level and fault family (issue 13, section 4)", "",
         "Every method on the same flights. *Detected* = alarm rising between the onset and "
         "the end of the detection window (step 10 s after onset, ramp 60 s after reaching "
         "its size, GPS bias 30 s, thrust loss 60 s after reaching its size, clog before "
         "loss of control). Proportions: estimate [95 % Clopper-Pearson] (k/n). False alarms: "
         "rate (<= one-sided 95 % Poisson upper bound; count in hours). *inside* = in or "
         "within 10 s of a turbulence patch (the flights' truth), *outside* = the rest.", ""]
    for level, res in levels.items():
        methods = list(res["false_alarms"])
        L += [f"### {level}: {res['fault_free_hours']:.1f} fault-free hours "
              f"({res['fault_free_hours_inside']:.1f} h inside patches)", "",
              "| method | false alarms/h all | inside patches | outside patches |",
              "|---|---|---|---|"]
        for m in methods:
            fa = res["false_alarms"][m]
            L.append(f"| {m} | {_fa(fa['all'])} | {_fa(fa['inside'])} | "
                     f"{_fa(fa['outside'])} |")
        L += ["", "P_D at the shipped operating point (inside / outside patches) and delay "
              "median / p95 [s]:", "",
              "| fault | " + " | ".join(methods) + " |", "|---" * (1 + len(methods)) + "|"]
        for label, g in res["groups"].items():
            cells = []
            for m in methods:
                r = g["methods"][m]
                d = r["delay_s"]
                cells.append(f"{_p(r['detected'])}<br>in {_p(r['inside'])} / out "
                             f"{_p(r['outside'])}<br>{_f(d['median'], '.2f')} / "
                             f"{_f(d['p95'], '.2f')} s")
            L.append(f"| {label} | " + " | ".join(cells) + " |")
        lost = {label: g.get("lost_before_onset", 0) for label, g in res["groups"].items()}
        if any(lost.values()):
            L += ["", "Left out (control lost before the fault's onset, so the fault never "
                  "began; their hours before the loss count as fault-free): " + ", ".join(
                      f"{label} {n}" for label, n in lost.items() if n) + "."]
        L += ["", "ROC summary: best P_D at <= 0.01 / 0.1 / 1 false alarms per hour "
              "(thresholds swept; '>= baselines' = at or above both autopilot checks at "
              "every rate 0.01-1 /h):", "",
              "| fault | " + " | ".join(methods) + " |", "|---" * (1 + len(methods)) + "|"]
        for label, g in res["groups"].items():
            cells = []
            for m in methods:
                r = g["methods"][m]
                pa = r["roc"]["all"]["pd_at_fa"]
                text = f"{_f(pa[0], '.2f')} / {_f(pa[3], '.2f')} / {_f(pa[-1], '.2f')}"
                if "roc_above_baselines" in r:
                    text += " (>= baselines)" if all(r["roc_above_baselines"].values()) \
                        else " (below a baseline)"
                cells.append(text)
            L.append(f"| {label} | " + " | ".join(cells) + " |")
        if f"roc_{level}" in paths:
            L += ["", f"![ROC {level}]({paths[f'roc_{level}'].name})"]
        L += ["", "Isolation (first alarm in the window, code after isolation_time): true "
              "class x isolated as; correct fraction of detected faults:", ""]
        for m in methods:
            mat = res["confusion"][m]
            if not mat:
                continue
            cols = list(next(iter(mat.values())))
            L += [f"**{m}**: correct {_p(res['isolation'][m])}", "",
                  "| true \\ isolated | " + " | ".join(cols) + " |",
                  "|---" * (1 + len(cols)) + "|"]
            for cls, row in mat.items():
                L.append(f"| {cls} | " + " | ".join(str(row[c]) for c in cols) + " |")
            L.append("")
        L += ["False returns to normal while the fault persists; clog: time left before "
              "loss of control at detection [s] (min):", "",
              "| method | false returns | clog detected >= 120 s before loss of control | "
              "min time left [s] |", "|---|---|---|---|"]
        for m in methods:
            resets = sum(g["methods"][m]["false_returns"] for g in res["groups"].values())
            clog = [g["methods"][m].get("clog") for g in res["groups"].values()
                    if g["kind"] == "clog"]
            c = clog[0] if clog and clog[0] else None
            L.append(f"| {m} | {resets} | {_p(c['detected_with_margin']) if c else '-'} | "
                     f"{_f(c['min_time_left_s'], '.0f') if c else '-'} |")
        L.append("")
    tables = ev.get("goal_tables") or {}
    goal = ev.get("goal_scheme") or ""
    for m in ([goal] if goal in tables else []) + [m for m in tables if m != goal]:
        L += [f"## Goal table of issue 13: {m}" + (" (the shipped scheme)" if m == goal
                                                    else ""), "",
              "| level | goal | target | measured [95 % interval] | reached |",
              "|---|---|---|---|---|"]
        for level, rows in tables[m].items():
            for row in rows:
                ok = {True: "**yes**", False: "no", None: "n/d"}[row["reached"]]
                L.append(f"| {level} | {row['goal']} | {row['target']} | {row['measured']} "
                         f"| {ok} |")
        L.append("")
    L += ["ROC sweep: the scores recorded at the shipped thresholds, scaled; it ignores the "
          "hold feedback (the estimators hold at hold_fraction x gamma), so only the shipped "
          "point is exact.", ""]
    return L


def tail_report(analysis: dict[str, Any]) -> list[str]:
    """Markdown lines of a tail-design calibration (the fit check is ``tail_fit.png``)."""
    hours = ", ".join(f"{lv} {h:.1f} h" for lv, h in analysis["hours_by_turbulence"].items())
    lines = [f"# Calibration (tail design): {analysis['flights']} fault-free flights, "
             f"{analysis['hours']:.1f} h ({hours}), seeds {analysis['seeds'][0]}-"
             f"{analysis['seeds'][1]}", "",
             f"Target {analysis['false_alarm_per_hour']:g} false alarms per hour over the "
             f"mixture of levels, split over {analysis['detectors_n']} detectors: "
             f"{analysis['per_detector_per_hour']:.3g}/h each, i.e. a per-block exceedance "
             f"probability p = {analysis['p_block']:.3g} of the {analysis['block_s']:g}-s "
             "block maxima (return period "
             f"{1 / analysis['p_block'] * analysis['block_s'] / 3600:.0f} h).", ""]
    conf = analysis.get("threshold_confidence")
    if conf is not None:
        lines += [f"Threshold: the {100 * conf:g} % quantile of each detector's bootstrap "
                  "thresholds (a one-sided upper confidence bound on the level of its "
                  "budget; never below the point estimate, given beside it).", ""]
    lines += ["| statistic | model | threshold [95 % bootstrap] | point estimate | "
              "GPD x_p (xi, KS D / p) | Gumbel x_p (KS D / p) | largest block | blocks | "
              "above threshold by level (in patches) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, st in analysis["statistics"].items():
        g = st["params"].get("gpd")
        gpd = (f"{st['thresholds']['gpd']:.4g} ({g['xi']:.3f}, {st['ks']['gpd']['D']:.3f} / "
               f"{st['ks']['gpd']['p']:.2g})" if g else "-")
        gu = ("{:.4g} ({:.3f} / {:.2g})".format(st["thresholds"]["gumbel"],
                                                st["ks"]["gumbel"]["D"],
                                                st["ks"]["gumbel"]["p"])
              if "gumbel" in st["thresholds"] else "-")
        above = ", ".join(f"{lv} {v['above_threshold']} ({v['above_in_patch']})"
                          for lv, v in st["by_turbulence"].items())
        lo, hi = st["ci95"]
        point = st.get("point", st["threshold"])
        lines.append(f"| {name} | {st['model']} | **{st['threshold']:.4g}** [{_f(lo, '.4g')}, "
                     f"{_f(hi, '.4g')}] | {point:.4g} | {gpd} | {gu} | "
                     f"{st['empirical_max']:.4g} | {st['n_blocks']} | {above} |")
    lines += ["", "Model: the one whose conditional distribution above u (the GPD threshold, "
              "a high quantile of the block maxima) is nearer the blocks above u (KS "
              "distance; its p-value treats the fitted parameters as known, so it is "
              "optimistic). Interval: bootstrap over whole flights, refitting each time.", "",
              "![tail fit](tail_fit.png)", ""]
    return lines
