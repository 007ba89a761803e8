"""One flight: fly the task, run each diagnoser scheme and both baselines, keep a summary.

The summary (a flat dict of small arrays, see :func:`summarize_method`) is all that the
calibrate and evaluate steps need, so a task's result file is a few kB however long the flight:

* ``<m>.ep_<s>``: maxima of the fault-free excursions of each normalised score ``s`` (for
  false-alarm counts and ROC curves at any threshold),
* ``<m>.h1_<s>``: the largest normalised score while the fault is present (detection at any
  threshold),
* ``<m>.cross``: first time each residual's statistic reaches its threshold after onset,
* ``<m>.alarm_t`` / ``<m>.alarm_code`` / ``<m>.restore_t``: the alarm's rising edges, the
  isolated fault at each, and the confirmed returns to normal,
* ``<m>.g_dec`` (calibration flights): every ``DECIMATE``-th fault-free g1..g3 sample.

Normalised scores are ``g_i / gamma_i`` and the *combined* score, which reaches 1 when the
scheme's alarm rule would fire: the running maxima of ``g_i / gamma_i`` over ``COMBINE_S``
seconds, the smaller of R1 and R2 (``alarm_rule = "paper"``) or the second largest of the three
(``"two_of_three"``).  For the baselines the score is each check's own (PX4: integrator over
ASPD_FS_INTEG; ArduPilot: ln(health) / ln(0.1)).
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from airspeed_fdi.campaign.backend import DT, FlightData, make_flight
from airspeed_fdi.campaign.baselines import BASELINES, run_baselines
from airspeed_fdi.campaign.stats import episode_maxima, running_max
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.decision import combined_score as decision_score
from airspeed_fdi.faults import falling_edges, rising_edges
from airspeed_fdi.thresholds import block_log_maxima

DECIMATE = 10  #: keep every 10th fault-free GLRT sample (1 Hz) for the Weibull fits
BLOCK_S = 60.0  #: block length [s] of the ln-maxima kept for the block design
BLOCK = int(round(BLOCK_S / DT))  #: samples per block
COMBINE_S = 10.0  #: window over which the residuals' decisions are combined [s]
H1_KEEP = 4000  #: at most this many H1 samples of g1/g2 kept (Gumbel fit, Section VIII-B)
SCORES = ("g1", "g2", "g3", "comb")


def combined_score(n: np.ndarray, alarm_rule: str, window: int) -> np.ndarray:
    """Combined score of normalised statistics ``n`` (3, N) under an alarm rule."""
    return decision_score(np.vstack([running_max(row, window) for row in n]), alarm_rule)


def _masks(t: np.ndarray, flight: FlightData, settle_s: float) -> tuple[np.ndarray,
                                                                         np.ndarray]:
    """(fault-free mask after start-up, fault-present mask)."""
    ff = t >= settle_s
    h1 = np.zeros_like(ff)
    if flight.onset_s is not None:
        ff &= t < flight.onset_s
        h1 = t >= flight.onset_s
        if flight.fault_end_s is not None:
            h1 &= t < flight.fault_end_s
        if flight.loss_of_control_s is not None:
            h1 &= t < flight.loss_of_control_s
    return ff, h1


def summarize_method(name: str, t: np.ndarray, scores: dict[str, np.ndarray],
                     alarm: np.ndarray, code: np.ndarray | None, restored: np.ndarray | None,
                     ff: np.ndarray, h1: np.ndarray) -> dict[str, Any]:
    """Summary of one method's output on one flight (names prefixed ``name.``)."""
    out: dict[str, Any] = {}
    for s, x in scores.items():
        out[f"{name}.ep_{s}"] = episode_maxima(x, ff)
        out[f"{name}.h1_{s}"] = float(x[h1].max()) if h1.any() else np.nan
    edges = rising_edges(alarm)
    out[f"{name}.alarm_t"] = t[edges]
    out[f"{name}.alarm_code"] = (code[edges] if code is not None
                                 else np.ones(edges.size, dtype=np.int64))
    rest = rising_edges(restored) if restored is not None else falling_edges(alarm)
    out[f"{name}.restore_t"] = t[rest]
    return out


def diagnose(task: FlightTask, flight: FlightData) -> dict[str, Any]:
    """Run every scheme of the task on the flight's telemetry; returns the summaries."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.diagnoser import Diagnoser

    tel = flight.telemetry
    t = np.asarray(tel["time"], dtype=float)
    ff, h1 = _masks(t, flight, task.settle_s)
    res: dict[str, Any] = {}
    for name, cfg_json in task.schemes:
        cfg = DiagnoserConfig.from_dict(json.loads(cfg_json), source=f"scheme {name}")
        start = time.perf_counter()
        out = Diagnoser(cfg).run(tel, dt=DT)
        res[f"{name}.wall_s"] = time.perf_counter() - start
        g = np.vstack([out[f"g{i}"] for i in range(1, len(cfg.channels) + 1)])
        gammas = np.array([ch.threshold for ch in cfg.channels])[:, None]
        n = g / gammas
        window = max(1, int(round(COMBINE_S / DT)))
        scores = {"g1": n[0], "g2": n[1], "g3": n[2],
                  "comb": combined_score(n, cfg.alarm_rule, window)}
        res.update(summarize_method(name, t, scores, out["alarm"], out["fault_code"],
                                    out["normal_restored"], ff, h1))
        cross = np.full(3, np.nan)
        if flight.onset_s is not None:
            for i in range(3):  # an up-crossing while the fault is present
                ups = rising_edges(n[i] >= 1.0)
                ups = ups[h1[ups]]
                if ups.size:
                    cross[i] = t[ups[0]]
        res[f"{name}.cross"] = cross
        if task.keep_stats:
            res[f"{name}.g_dec"] = g[:, ff][:, ::DECIMATE]
            if ff.sum() >= 2 * BLOCK:  # ln-maxima per minute: the dependence-robust design
                res[f"{name}.g_bmax"] = np.array(
                    [block_log_maxima(np.maximum(g[i, ff], 1.0), BLOCK) for i in range(3)])
        if task.kind in ("clog", "icing") and h1.any():
            step = max(1, int(np.ceil(h1.sum() / H1_KEEP)))
            res[f"{name}.h1_g1_series"] = out["g1"][h1][::step]
            res[f"{name}.h1_g2_series"] = out["g2"][h1][::step]
    return res


def run_task(task: FlightTask) -> dict[str, Any]:
    """Fly one task and summarise every method on it (the function Dask runs)."""
    start = time.perf_counter()
    flight = make_flight(task)
    plant_s = time.perf_counter() - start
    t = np.asarray(flight.telemetry["time"], dtype=float)
    res = diagnose(task, flight)
    ff, h1 = _masks(t, flight, task.settle_s)
    start_b = time.perf_counter()
    base = run_baselines(flight.telemetry, DT)
    for b in BASELINES:
        res.update(summarize_method(b, t, {"comb": base[f"{b}_score"]}, base[f"{b}_failed"],
                                    None, None, ff, h1))
    res["baselines_wall_s"] = time.perf_counter() - start_b
    nan = np.nan
    res.update({
        "onset_s": nan if flight.onset_s is None else flight.onset_s,
        "fault_end_s": nan if flight.fault_end_s is None else flight.fault_end_s,
        "loss_of_control_s": nan if flight.loss_of_control_s is None
        else flight.loss_of_control_s,
        "ff_hours": float(ff.sum()) * DT / 3600.0,
        "h1_s": float(h1.sum()) * DT,
        "end_s": float(t[-1]) if t.size else 0.0,
        "plant_wall_s": plant_s,
        "wall_s": time.perf_counter() - start,
    })
    return res
