"""Figure of one simulated flight: track, airspeeds, throttle, shaft speed, wind."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from airspeed_fdi.figures import pyplot, save
from airspeed_fdi.plant.flight import Flight


def plot_flight(flight: Flight, path: str | Path, title: str | None = None) -> Path:
    """Write a PNG of ``flight`` to ``path``: track; true, pitot and GPS+wind airspeed;
    throttle; propeller speed; wind speed and direction. Returns the path."""
    plt = pyplot()

    tel, tr = flight.telemetry, flight.truth
    t = tel["time"]
    # airspeed from GPS and the TRUE mean wind, the ideal v_gps2air of (5)
    vw, pw = tr["wind_speed_mean"], tr["wind_dir_mean"]
    vg, pg = tel["v_gps"], tel["psi_gps"]
    v_gps2air = np.sqrt(np.maximum(vw**2 + vg**2 - 2 * vg * vw * np.cos(pw - pg), 0.0))
    fig = plt.figure(figsize=(13, 9))
    gs = fig.add_gridspec(4, 2, width_ratios=(1, 2.2))
    ax = fig.add_subplot(gs[:, 0])
    ax.plot(tr["east"] / 1000, tr["north"] / 1000, lw=0.7)
    ax.plot(tr["east"][0] / 1000, tr["north"][0] / 1000, "go", label="start")
    if flight.loss_of_control_time is not None:
        ax.plot(tr["east"][-1] / 1000, tr["north"][-1] / 1000, "rx", ms=10,
                label=f"loss of control ({flight.loss_of_control_reason})")
    ax.set_xlabel("east [km]")
    ax.set_ylabel("north [km]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("track")
    axes = [fig.add_subplot(gs[i, 1]) for i in range(4)]
    a = axes[0]
    a.plot(t, tel["v_pitot"], lw=0.5, label="v_pitot")
    a.plot(t, v_gps2air, lw=0.5, label="GPS + true wind (5)")
    a.plot(t, tr["v_air_true"], lw=0.8, label="true airspeed")
    a.set_ylabel("airspeed [m/s]")
    a.legend(loc="upper left", fontsize=8, ncol=3)
    axes[1].plot(t, tel["throttle"], lw=0.6, color="C3")
    axes[1].set_ylabel("throttle [1]")
    axes[2].plot(t, tel["n_prop"] * 60, lw=0.5, color="C4")
    axes[2].set_ylabel("propeller [rpm]")
    a = axes[3]
    a.plot(t, tr["wind_speed_true"], lw=0.4, label="wind at aircraft")
    a.plot(t, tr["wind_speed_mean"], lw=1.0, label="mean wind")
    a.set_ylabel("wind [m/s]")
    a2 = a.twinx()
    a2.plot(t, np.degrees(tr["wind_dir_mean"]), "k--", lw=0.8)
    a2.set_ylabel("towards [deg]")
    a.legend(loc="upper left", fontsize=8)
    a.set_xlabel("time [s]")
    onset = flight.scenario.fault.onset_s
    for a in axes:
        a.grid(alpha=0.3)
        if flight.scenario.fault.type != "none":
            a.axvline(onset, color="k", ls=":", lw=0.8)
    fig.suptitle(title or f"{flight.scenario.name}: {flight.scenario.description}")
    return save(fig, path)
