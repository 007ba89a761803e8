"""GLRT statistic panels shared by the co-simulation and replay figures (Figs. 14, 15 style).

Every statistic the decision logic uses is drawn: g1 (R1, EKF), g2 (R2, thrust observer)
and g3 (R3); the alarm rule (``paper``: g1 and g2; ``two_of_three``: any two) and the hold
and return-to-normal tests of :mod:`airspeed_fdi.decision` involve all three.  Each panel
shows its alarm threshold gamma_i (solid) and hold level hold_fraction * gamma_i (dashed) on
a log axis limited to the useful range around the thresholds: after a fault a statistic
grows without bound (values of 1e206 occur), so values outside are drawn at the edge and
the legend says so.  :func:`mark_loss_of_control` shades the time after the airframe lost
control, where the simulator's outputs hold their last sample (a flat line).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: the statistic axis spans [DECADES_BELOW decades under the lowest hold level,
#: DECADES_ABOVE decades over the highest alarm threshold]
DECADES_BELOW = 3.0
DECADES_ABOVE = 2.0
NAMES = ("g1", "g2", "g3")
LABELS = {"g1": "g1 (R1, wind EKF)", "g2": "g2 (R2, thrust observer)",
          "g3": "g3 (R3, GPS-wind vs thrust)"}


def statistic_range(gammas: Sequence[float], hold_fraction: float) -> tuple[float, float]:
    """(bottom, top) of the statistic axis for thresholds ``gammas`` [-]."""
    finite = [g for g in gammas if np.isfinite(g) and g > 0]
    if not finite:
        return 1e-2, 1e4
    low = min(finite) * min(max(hold_fraction, 1e-6), 1.0)
    return low * 10.0 ** -DECADES_BELOW, max(finite) * 10.0 ** DECADES_ABOVE


def plot_statistics(axes: Sequence[Any], t: np.ndarray, stats: dict[str, np.ndarray],
                    gammas: Sequence[float], hold_fraction: float,
                    alarm_rule: str = "paper") -> None:
    """Draw g1, g2, g3 (from ``stats``) into the three ``axes`` with their thresholds."""
    bottom, top = statistic_range(gammas, hold_fraction)
    rule = {"paper": "alarm: g1 and g2", "two_of_three": "alarm: any two of g1..g3"}
    for i, (ax, name) in enumerate(zip(axes, NAMES, strict=True)):
        gamma = gammas[i]
        if name in stats:
            g = np.asarray(stats[name], dtype=float)
            clipped = np.isfinite(g) & ((g > top) | (g < bottom))
            label = LABELS[name]
            if clipped.any():
                label += f" ({int(np.count_nonzero(g > top))} samples above {top:.0e} " \
                         "drawn at the top)"
            ax.semilogy(t, np.clip(g, bottom, top), f"C{i}-", lw=0.7, label=label)
        ax.axhline(gamma, color="k", lw=1.0, label=f"alarm gamma{i + 1} = {gamma:.4g}")
        ax.axhline(hold_fraction * gamma, color="k", ls="--", lw=0.9,
                   label=f"hold {hold_fraction:g} gamma{i + 1}")
        ax.set_yscale("log")
        ax.set_ylim(bottom, top * 1.5)
        ax.set_ylabel(f"{name} [-]")
        ax.legend(loc="upper left", fontsize=7, ncol=3)
    axes[0].set_title(rule.get(alarm_rule, f"alarm rule {alarm_rule}"), fontsize=8,
                      loc="right")


def mark_loss_of_control(axes: Sequence[Any], t_loss: float | None, t_end: float) -> None:
    """Shade [t_loss, t_end] in every panel: the simulator holds its outputs there."""
    if t_loss is None:
        return
    for k, ax in enumerate(axes):
        ax.axvspan(t_loss, t_end, color="0.85", hatch="//", alpha=0.5, lw=0,
                   label=None if k else f"loss of control at {t_loss:.1f} s: "
                                        "outputs held")
        ax.axvline(t_loss, color="k", lw=1.2)
    axes[0].legend(loc="upper left", fontsize=7, ncol=3)
