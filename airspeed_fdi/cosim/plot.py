"""The co-simulation figure, in the style of the paper's Figs. 13-15.

Panels, top to bottom: airspeeds (pitot, truth, GPS+wind, thrust); the three residuals
(Fig. 13); the GLRT statistics g1, g2 and g3 against the alarm threshold (solid) and the
hold threshold (dashed) on a clipped log axis (Figs. 14, 15;
:mod:`airspeed_fdi.statistic_panels`); alarm, hold and fault code.  A dashed vertical line
marks the true fault onset, a dotted one the first alarm; the time after a loss of control
(the airframe's outputs then hold their last sample) is shaded.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from airspeed_fdi.figures import pyplot, save
from airspeed_fdi.statistic_panels import mark_loss_of_control, plot_statistics


def _first_time(time: np.ndarray, flag: np.ndarray | None) -> float | None:
    if flag is None:
        return None
    idx = np.flatnonzero(np.asarray(flag, dtype=bool))
    return float(time[idx[0]]) if idx.size else None


def plot_cosim(columns: Mapping[str, np.ndarray], path: str | Path, *, title: str = "",
               gammas: tuple[float, float, float] = (3000.0, 100.0, 100.0),
               hold_fraction: float = 0.5, alarm_rule: str = "paper") -> Path:
    """Write the figure for result ``columns`` (names as in the result CSV) to ``path``."""
    plt = pyplot()

    # row 0 holds the outputs before the first step (the diagnoser's start values): not drawn
    columns = {k: np.asarray(v)[1:] for k, v in columns.items()}
    t = np.asarray(columns["time"], dtype=float)
    onset = _first_time(t, columns.get("fault_active"))
    alarm_t = _first_time(t, columns.get("alarm"))
    loss_t = _first_time(t, columns.get("loss_of_control"))
    fig, axes = plt.subplots(6, 1, figsize=(10, 14), sharex=True,
                             gridspec_kw={"height_ratios": [2, 2, 1.6, 1.6, 1.6, 1.3]})
    ax = axes[0]
    for name, style in (("v_air_true", "k-"), ("v_pitot", "C0-"), ("v_gps2air", "C1-"),
                        ("v_thrust", "C2-")):
        if name in columns:
            ax.plot(t, columns[name], style, lw=0.8, label=name)
    ax.set_ylabel("airspeed [m/s]")
    ax.legend(loc="upper left", fontsize=8, ncol=4)
    ax = axes[1]
    for i, name in enumerate(("r1", "r2", "r3")):
        if name in columns:
            ax.plot(t, columns[name], f"C{i}-", lw=0.7, label=name.upper())
    ax.set_ylabel("residual [m/s]")
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    plot_statistics(axes[2:5], t, columns, gammas, hold_fraction, alarm_rule)
    ax = axes[5]
    if "alarm" in columns:
        ax.step(t, np.asarray(columns["alarm"], dtype=float), "C3-", where="post", lw=1.2,
                label="alarm")
    if "adaptation_hold" in columns:
        ax.step(t, 0.5 * np.asarray(columns["adaptation_hold"], dtype=float), "C1-",
                where="post", lw=0.8, label="hold (x0.5)")
    if "fault_code" in columns:
        ax2 = ax.twinx()
        ax2.step(t, columns["fault_code"], "C0-", where="post", lw=0.8)
        ax2.set_ylabel("fault code", color="C0")
        ax2.set_ylim(-0.5, 9.5)
        ax2.set_yticks([0, 1, 2, 3, 9])
    ax.set_ylim(-0.1, 1.1)
    ax.set_ylabel("alarm / hold")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    for ax in axes:
        if onset is not None:
            ax.axvline(onset, color="0.3", ls="--", lw=1.0)
        if alarm_t is not None:
            ax.axvline(alarm_t, color="C3", ls=":", lw=1.0)
        ax.grid(True, alpha=0.3)
    mark_loss_of_control(axes, loss_t, float(t[-1]) if t.size else 0.0)
    heading = title or "co-simulation"
    if onset is not None:
        heading += f" - fault onset {onset:.1f} s"
    if alarm_t is not None:
        heading += f", first alarm {alarm_t:.1f} s"
    if loss_t is not None:
        heading += f", loss of control {loss_t:.1f} s"
    axes[0].set_title(heading, loc="left", fontsize=10)
    return save(fig, path)
