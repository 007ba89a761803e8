"""The paper-style replay figure (Figs. 13-16): airspeeds, residuals, the GLRT statistics
g1, g2, g3 against their thresholds (solid: alarm gamma_i, dashed: hold at gamma_i *
hold_fraction) on a clipped log axis (:mod:`airspeed_fdi.statistic_panels`), decision."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.figures import pyplot, save
from airspeed_fdi.statistic_panels import plot_statistics


def plot_replay(result: Any, path: str | Path, title: str | None = None,
                dpi: int = 110) -> Path:
    """Draw a :class:`airspeed_fdi.logs.replay.ReplayResult` into a PNG at ``path``."""
    plt = pyplot()

    t = np.asarray(result.inputs["time"], dtype=float)
    out, cfg, fault = result.outputs, result.config, result.fault
    fig, ax = plt.subplots(6, 1, figsize=(10, 13), sharex=True,
                           gridspec_kw={"height_ratios": [1.3, 1.2, 1.1, 1.1, 1.1, 0.7]})
    a = ax[0]
    a.plot(t, result.inputs["v_pitot"], lw=0.8, label="v_pitot (as diagnosed)")
    a.plot(t, out["v_gps2air"], lw=0.8, label="v_gps2air (GPS + wind)")
    a.plot(t, out["v_thrust"], lw=0.8, label="v_thrust (thrust observer)")
    a.plot(t, result.inputs["v_gps"], lw=0.6, color="0.6", label="v_gps (ground speed)")
    a.set_ylabel("speed [m/s]")
    a.legend(loc="lower left", fontsize=7, ncol=2)
    a = ax[1]
    for name in ("r1", "r2", "r3"):
        a.plot(t, out[name], lw=0.7, label=name.upper())
    if np.any(result.fault_f):
        a.plot(t, result.fault_f, "k--", lw=0.9, label="injected f")
    a.set_ylabel("residual [m/s]")
    a.legend(loc="upper left", fontsize=7, ncol=4)
    plot_statistics(ax[2:5], t, out, (cfg.gamma1, cfg.gamma2, cfg.gamma3),
                    cfg.hold_fraction, cfg.alarm_rule)
    a = ax[5]
    a.step(t, np.asarray(out["alarm"], float), where="post", color="C3", label="alarm")
    a.step(t, 0.5 * np.asarray(out["adaptation_hold"], float), where="post", color="C1",
           label="hold")
    a.plot(t, np.asarray(out["fault_code"], float) / 10.0, ".", ms=1.5, color="C4",
           label="fault_code / 10")
    a.set_ylim(-0.1, 1.1)
    a.set_xlabel("time [s]")
    a.legend(loc="upper left", fontsize=7, ncol=3)
    if fault is not None:
        for a in ax:
            a.axvline(fault.onset_s, color="k", ls=":", lw=1.0)
    s = result.summary
    if title is None:
        title = Path(s.get("log", {}).get("path", "")).name
        if fault is not None:
            f = s["fault"]
            title += f" - {fault.label}: " + (f"alarm after {f['delay_s']:.1f} s"
                                               if f["detected"] else "not detected")
    fig.suptitle(title, fontsize=10)
    return save(fig, path, dpi=dpi)
