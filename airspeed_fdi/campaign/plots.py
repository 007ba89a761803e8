"""PNG figures of calibrate (Fig. 9, Fig. 10 style) and evaluate (Table III, ROC, delay,
confusion matrix).  Matplotlib with the Agg backend, one function per figure."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.figures import pyplot, save


def weibull_params(analysis: dict[str, Any], path: Path) -> Path:
    """Fig. 10 style: per-flight (b_w, k_w) with confidence intervals, one panel per g_i."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, (name, st) in zip(axes, analysis["statistics"].items(), strict=False):
        levels = sorted({f["turbulence"] for f in st["flights"]})
        for j, level in enumerate(levels):
            fl = [f for f in st["flights"] if f["turbulence"] == level]
            b = np.array([f["b_w"] for f in fl])
            k = np.array([f["k_w"] for f in fl])
            xerr = [b - [f["b_lo"] for f in fl], [f["b_hi"] for f in fl] - b]
            yerr = [k - [f["k_lo"] for f in fl], [f["k_hi"] for f in fl] - k]
            ax.errorbar(b, k, xerr=xerr, yerr=yerr, fmt="o", ms=4, capsize=2,
                        color=f"C{j}", label=level)
        ax.set_xscale("log")
        ax.set_xlabel("scale b_w")
        ax.set_ylabel("shape k_w")
        ax.set_title(f"{name}: gamma = {st['gamma']:.3g}")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Weibull MLE per flight with {100 * analysis.get('ci_level', 0.99):.0f} % "
                 "intervals (Fig. 10 style)")
    return save(fig, path)


def probability_plot(samples: list[list[np.ndarray]], analysis: dict[str, Any],
                     path: Path) -> Path:
    """Fig. 9 style: Weibull probability plot of b_w-scaled statistics and the pooled fit."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, per_flight, (name, st) in zip(axes, samples, analysis["statistics"].items(),
                                          strict=False):
        scaled = np.sort(np.concatenate([x / f["b_w"] for x, f in
                                         zip(per_flight, st["flights"], strict=False)]))
        n = scaled.size
        if n == 0:
            continue
        step = max(1, n // 4000)
        xs = scaled[::step]
        p = (np.arange(n)[::step] + 0.5) / n
        ax.plot(xs, np.log(-np.log1p(-p)), ".", ms=2, label="scaled statistics")
        grid = np.geomspace(xs[0], xs[-1], 100)
        b, k = st["pooled_b"], st["pooled_k"]
        ax.plot(grid, k * np.log(grid / b), "r-", label=f"Weibull b={b:.2f} k={k:.2f}")
        for q in (0.9, 0.99, 0.999, 0.9999):
            ax.axhline(math.log(-math.log(1 - q)), color="0.7", lw=0.5)
            ax.text(grid[0], math.log(-math.log(1 - q)), f"{q}", fontsize=7, va="bottom")
        ax.set_xscale("log")
        ax.set_xlabel(f"{name} / b_w")
        ax.set_ylabel("ln(-ln(1 - P))")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Probability plot of fault-free GLRT statistics against the fit (Fig. 9)")
    return save(fig, path)


def table3(ev: dict[str, Any], path: Path) -> Path:
    """Smallest step and ramp detected with >= 95 % probability, per method and detector."""
    plt = pyplot()
    labels, cols = [], []
    for m, r in ev["methods"].items():
        for det, row in r["table3"].items():
            labels.append(f"{m} {det}")
            cols.append({k: v["smallest"] for k, v in row.items()})
    kinds = sorted({k for c in cols for k in c}, key=lambda k: (k != "step", k))
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(labels) + 2), 4))
    width = 0.8 / max(1, len(kinds))
    x = np.arange(len(labels))
    for j, kind in enumerate(kinds):
        vals = [c.get(kind) for c in cols]
        h = [v if v is not None else 0.0 for v in vals]
        bars = ax.bar(x + j * width, h, width, label=kind)
        for bar, v in zip(bars, vals, strict=True):
            if v is None:
                bar.set_hatch("//")
                ax.text(bar.get_x() + width / 2, 0.1, "n/d", ha="center", fontsize=6,
                        rotation=90)
    ax.set_xticks(x + width * (len(kinds) - 1) / 2, labels, rotation=60, ha="right",
                  fontsize=8)
    ax.set_ylabel("smallest size detected, P >= 0.95 [m/s]")
    ax.set_title("Table III: smallest detected step / ramp (n/d: none in the grid)")
    ax.legend(fontsize=8)
    return save(fig, path)


def roc(ev: dict[str, Any], path: Path, step: float) -> Path:
    """ROC: detection probability of a step against false alarms per hour, each method."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for m, r in ev["methods"].items():
        for score, curve in r["roc"].items():
            if not curve["threshold"]:
                continue
            fa = np.maximum(curve["false_alarm_per_hour"], 1e-4)
            ax.step(fa, curve["p_detect"], where="post",
                    label=f"{m}" + ("" if score == "comb" else f" {score}"),
                    ls="-" if score == "comb" else ":")
    ax.axvline(0.003, color="k", lw=0.5)
    ax.set_xscale("log")
    ax.set_xlabel("false alarms per flight hour (1e-4 = none seen)")
    ax.set_ylabel(f"P(detect {step:g} m/s step)")
    ax.set_title("ROC: detection vs false-alarm rate")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return save(fig, path)


def delay(ev: dict[str, Any], path: Path) -> Path:
    """Median (and 90 % quantile) detection delay against step size, each method."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for j, (m, r) in enumerate(ev["methods"].items()):
        rows = [d for d in r["step_delay"] if d["detected"]]
        if not rows:
            continue
        s = [d["size"] for d in rows]
        ax.plot(s, [d["median"] for d in rows], "o-", color=f"C{j}", label=f"{m} median")
        ax.plot(s, [d["p90"] for d in rows], "x:", color=f"C{j}", label=f"{m} 90 %")
    ax.set_yscale("log")
    ax.set_xlabel("step size A_s [m/s]")
    ax.set_ylabel("detection delay [s]")
    ax.set_title("Delay vs fault size (steps)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return save(fig, path)


def confusion(ev: dict[str, Any], path: Path) -> Path:
    """Isolation confusion matrix, one panel per method."""
    plt = pyplot()
    methods = list(ev["methods"])
    fig, axes = plt.subplots(1, len(methods), figsize=(3.6 * len(methods), 3.4),
                             squeeze=False)
    for ax, m in zip(axes[0], methods, strict=True):
        mat = ev["methods"][m]["confusion"]["matrix"]
        rows = list(mat)
        cols = list(next(iter(mat.values())))
        a = np.array([[mat[r][c] for c in cols] for r in rows], dtype=float)
        ax.imshow(a, cmap="Blues")
        for i in range(len(rows)):
            for j in range(len(cols)):
                ax.text(j, i, f"{int(a[i, j])}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(cols)), cols, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(rows)), rows, fontsize=7)
        ax.set_title(m, fontsize=9)
    fig.suptitle("Isolation: true fault (rows) vs isolated as (columns)")
    return save(fig, path)


def roc_levels(ev: dict[str, Any], outdir: Path) -> list[Path]:
    """One ROC figure per turbulence level (``roc_<level>.png``): a panel per fault group,
    P_D in the detection window against false alarms per fault-free hour, every method;
    the marker is the shipped operating point, the grey band the issue's 0.01-1 /h; each
    curve is the best P_D with at most that false-alarm rate over the swept thresholds."""
    plt = pyplot()
    paths = []
    for level, res in ev.get("levels", {}).items():
        groups = list(res["groups"].items())
        if not groups:
            continue
        cols = min(4, len(groups))
        rows = int(math.ceil(len(groups) / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
        floor = 0.3 / max(res["fault_free_hours"], 1e-9)  # "none seen" drawn here
        for ax, (label, g) in zip(axes.ravel(), groups, strict=False):
            for j, (m, r) in enumerate(g["methods"].items()):
                curve = r["roc"]["all"]
                if not curve["threshold"]:
                    continue
                # the upper envelope: the best P_D with at most each false-alarm rate (the
                # raw points are not monotone: lower thresholds merge alarms and put more
                # flights in alarm before their onset)
                fa = np.asarray(curve["false_alarm_per_hour"], float)
                order = np.argsort(fa, kind="stable")
                fa = np.maximum(fa[order], floor)
                pd = np.fmax.accumulate(np.asarray(curve["p_detect"], float)[order])
                line = ax.step(fa, pd, where="post", color=f"C{j}", label=m, lw=1.2)[0]
                fa1, pd1 = curve["shipped"]
                ax.plot(max(fa1, floor), pd1, "o", color=line.get_color(), ms=4)
            ax.axvspan(0.01, 1.0, color="0.92", zorder=0)
            ax.set_xscale("log")
            ax.set_ylim(-0.03, 1.03)
            ax.set_title(f"{label} ({g['flights']} flights)", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.tick_params(labelsize=7)
        for ax in axes.ravel()[len(groups):]:
            ax.set_visible(False)
        axes[0, 0].legend(fontsize=7)
        for ax in axes[-1]:
            ax.set_xlabel("false alarms per hour", fontsize=8)
        for ax in axes[:, 0]:
            ax.set_ylabel("P_D in window", fontsize=8)
        fig.suptitle(f"ROC, {level} turbulence: {res['fault_free_hours']:.1f} fault-free h "
                     f"(left edge = none seen), thresholds swept by a common scale; "
                     "o = shipped", fontsize=9)
        fig.tight_layout()
        paths.append(save(fig, Path(outdir) / f"roc_{level}.png"))
    return paths


def tail_fit(analysis: dict[str, Any], path: Path) -> Path:
    """Fit check of the tail design: per statistic, the empirical per-block exceedance of the
    block maxima, the GPD and Gumbel tails, the target p and the threshold with its 95 %
    interval."""
    from airspeed_fdi.campaign.tailfit import gpd_survival, gumbel_survival

    plt = pyplot()
    stats = analysis["statistics"]
    cols = min(3, len(stats))
    rows = int(math.ceil(len(stats) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
    for ax, (name, st) in zip(axes.ravel(), stats.items(), strict=False):
        m = np.asarray(st["maxima_sorted"], float)  # largest first, at most 2000
        n = st["n_blocks"]
        surv = (np.arange(m.size) + 1) / n
        ax.plot(m, surv, ".", ms=2, color="0.3", label="blocks")
        lo_x = min(st["u"], m[-1]) if m.size else st["u"]
        top = 1.3 * max(st["threshold"], m[0] if m.size else 1.0)
        grid = np.linspace(lo_x, top, 300)
        if "gpd" in st["params"]:
            g = st["params"]["gpd"]
            xg = grid[grid >= st["u"]]
            ax.plot(xg, gpd_survival(xg, st["u"], g["xi"], g["sigma"], st["zeta"]), "C0-",
                    label=f"GPD xi={g['xi']:.2f}")
        if "gumbel" in st["params"]:
            g = st["params"]["gumbel"]
            ax.plot(grid, gumbel_survival(grid, g["mu"], g["beta"]), "C1--", label="Gumbel")
        ax.axhline(st["p_block"], color="k", lw=0.6)
        ax.axvline(st["threshold"], color="C3", lw=1.0, label=f"threshold ({st['model']})")
        lo, hi = st["ci95"]
        if math.isfinite(lo) and math.isfinite(hi):
            ax.axvspan(lo, min(hi, top), color="C3", alpha=0.15)
        ax.set_xlim(lo_x, top)
        ax.set_yscale("log")
        ax.set_ylim(st["p_block"] / 3, 1.0)
        ax.set_title(f"{name}: {st['threshold']:.3g} [{lo:.3g}, {hi:.3g}]", fontsize=8)
        ax.set_xlabel("60-s block maximum", fontsize=8)
        ax.set_ylabel("P(block max > x)", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    for ax in axes.ravel()[len(stats):]:
        ax.set_visible(False)
    fig.suptitle(f"Tail fits: {analysis['hours']:.1f} fault-free h, target "
                 f"{analysis['false_alarm_per_hour']:g}/h over {analysis['detectors_n']} "
                 "detectors (black line: per-block p)", fontsize=9)
    return save(fig, path)
