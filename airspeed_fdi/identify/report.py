"""Files and figures of ``fit`` and ``calibrate --logs``: TOML, JSON, Markdown, PNG."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.figures import pyplot, save


def plot_fit(report: Any, path: Path) -> Path:
    """Force balance (18): measured m (du/dt + g sin theta) against the fitted model [N]."""
    plt = pyplot()
    y, model = report.balance.trace
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(y, lw=0.6, label="measured m (du/dt + g sin theta)")
    ax1.plot(model, lw=0.8, label="fitted thrust (3) + aero force (29)")
    ax1.set_xlabel("sample (thinned, flights joined)")
    ax1.set_ylabel("force [N]")
    ax1.legend(fontsize=8)
    ax2.plot(model, y, ".", ms=1.5, alpha=0.4)
    lim = [float(np.nanmin([y.min(), model.min()])), float(np.nanmax([y.max(), model.max()]))]
    ax2.plot(lim, lim, "k--", lw=0.8)
    ax2.set_xlabel("model [N]")
    ax2.set_ylabel("measured [N]")
    b = report.balance
    ax2.set_title(f"R^2 {b.r2:.2f}, residual {b.force_rms_n:.3g} N rms", fontsize=9)
    return save(fig, path)


def plot_tail_thresholds(report: Any, path: Path) -> Path:
    """v2: per detector, the survival of its block maxima (each flight and pooled), the
    threshold, its bootstrap interval and the per-block probability p of the design."""
    plt = pyplot()
    ths = report.thresholds
    cols = 4
    rows = -(-len(ths) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows), squeeze=False)
    p = report.tail["p_block"]
    for ax, t in zip(axes.ravel(), ths, strict=False):
        blocks = report.samples.get(t.statistic, [])
        for k, x in enumerate(blocks):
            x = np.sort(np.asarray(x, float))[::-1]
            if x.size:
                ax.semilogy(x, np.arange(1, x.size + 1) / x.size, lw=0.7, alpha=0.6,
                            label=f"flight {k + 1}" if k < 4 else None)
        pooled = np.sort(np.concatenate(blocks))[::-1] if blocks else np.zeros(0)
        if pooled.size:
            ax.semilogy(pooled, np.arange(1, pooled.size + 1) / pooled.size, "k.", ms=2,
                        label="pooled")
        ax.axvline(t.gamma, color="r", lw=1.0)
        for v in (t.gamma_lo, t.gamma_hi):
            if math.isfinite(v):
                ax.axvline(v, color="r", ls=":", lw=0.8)
        ax.axhline(p, color="grey", ls="--", lw=0.8)
        ax.set_title(f"{t.statistic}: {t.gamma:.3g} ({t.model})", fontsize=8)
        ax.set_xlabel(f"{report.block_s:g}-s block maximum [nats]", fontsize=7)
        ax.set_ylabel("share of blocks above", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5)
    for ax in axes.ravel()[len(ths):]:
        ax.set_visible(False)
    return save(fig, path)


def plot_thresholds(report: Any, path: Path) -> Path:
    """Per statistic: settled fault-free ln g of every flight (sorted, survival) and gamma
    (v2: :func:`plot_tail_thresholds`)."""
    if getattr(report, "design", "weibull") == "tail":
        return plot_tail_thresholds(report, path)
    plt = pyplot()
    ths = report.thresholds
    fig, axes = plt.subplots(1, len(ths), figsize=(4 * len(ths), 3.6), squeeze=False)
    for ax, t in zip(axes[0], ths, strict=True):
        for k, x in enumerate(report.samples.get(t.statistic, [])):
            x = np.sort(np.log10(x[x > 0]))
            if x.size:
                surv = 1.0 - np.arange(x.size) / x.size
                ax.semilogy(x, surv, lw=0.8, label=f"flight {k + 1}" if k < 6 else None)
        for g, style in ((t.gamma, "-"), (t.gamma_lo, ":"), (t.gamma_hi, ":")):
            ax.axvline(math.log10(g), color="r", ls=style, lw=1.0)
        ax.set_xlabel(f"log10 {t.statistic}")
        ax.set_ylabel("share of samples above")
        ax.set_title(f"{t.field} = {t.gamma:.3g} (box {t.gamma_lo:.2g}..{t.gamma_hi:.2g})",
                     fontsize=8)
        ax.legend(fontsize=6)
    return save(fig, path)


def write_calibration(report: Any, out: Path, source: Any = None) -> dict[str, Path]:
    """``thresholds.toml`` ([diagnoser] + provenance comments), ``calibration.json``,
    ``calibration.md`` and ``thresholds.png`` in ``out``."""
    import tomli_w

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = report.text()
    header = "".join(f"# {line}\n" for line in (
        [f"Thresholds calibrated by `airspeed-fdi calibrate --logs` on {source}:"]
        + text.splitlines()))
    toml = out / "thresholds.toml"
    toml.write_text(header + tomli_w.dumps({"diagnoser": report.config.to_dict()}))
    js = out / "calibration.json"
    js.write_text(json.dumps(report.to_dict(), indent=2, default=float))
    fig = plot_thresholds(report, out / "thresholds.png")
    if getattr(report, "design", "weibull") == "tail":
        rows = ["| threshold [nats] | value | tail model, point | 95 % bootstrap | blocks | "
                "flights | largest block | flights / blocks crossing |",
                "|---|---|---|---|---|---|---|---|"]
        for t in report.thresholds:
            box = (f"{t.gamma_lo:.3g} .. {t.gamma_hi:.3g}" if math.isfinite(t.gamma_lo)
                   else "- (one flight)")
            rows.append(f"| {t.field} | {t.gamma:.4g} | {t.model}, {t.point:.4g} | "
                        f"{box} | {t.blocks} | {t.flights} | "
                        f"{t.max_stat:.3g} | {t.crossings} / {t.blocks_above} |")
        rows.append(f"| hold_fraction | {report.config.hold_fraction:.4g} | | | | | | |")
    else:
        rows = ["| threshold | value | 95 % box | blocks | flights | largest statistic | "
                "flights crossing |", "|---|---|---|---|---|---|---|"]
        for t in report.thresholds:
            rows.append(f"| {t.field} | {t.gamma:.4g} | {t.gamma_lo:.3g} .. "
                        f"{t.gamma_hi:.3g} | {t.blocks} | {t.flights} | {t.max_stat:.3g} | "
                        f"{t.crossings} |")
    md = out / "calibration.md"
    md.write_text("# Threshold calibration from fault-free logs\n\n"
                  + "\n".join(f"- {f['name']}: {f['duration_s']:.0f} s, "
                              f"{f['settled_s']:.0f} s settled" for f in report.flights)
                  + "\n\n" + "\n".join(rows) + "\n\n```\n" + text + "\n```\n\n"
                  f"![statistics and thresholds]({fig.name})\n")
    return {"config": toml, "report": md, "json": js, "figure": fig}
