"""One flight: fly the task, run each diagnoser scheme and both baselines, keep a summary.

The summary (a flat dict of small arrays, see :func:`summarize_method`) is all that the
calibrate and evaluate steps need, a few kB per flight however long (stored column-wise per
batch of flights by :mod:`airspeed_fdi.campaign.store`):

* ``<m>.ep_<s>``: maxima of the fault-free excursions of each normalised score ``s`` above
  ``EPISODE_LEVEL`` (false-alarm counts at any threshold when the score falls back below
  that level between alarms: the paper's scheme),
* ``<m>.bm_comb``: maxima of the combined score over consecutive 60-s blocks of fault-free
  time, ``<m>.bm_comb_in`` their patch flags: the ROC's false alarms at any threshold c
  are the runs of consecutive blocks reaching c (v2 scores rarely fall to 5 % of their
  threshold, so their episodes merge; the blocks do not),
* ``<m>.h1_<s>``: the largest normalised score while the fault is present (detection at any
  threshold),
* ``<m>.cross``: first time each residual's statistic reaches its threshold after onset,
* ``<m>.alarm_t`` / ``<m>.alarm_code`` / ``<m>.restore_t``: the alarm's rising edges, the
  isolated fault at each, and the confirmed returns to normal,
* ``<m>.g_dec`` (calibration flights): every ``DECIMATE``-th fault-free g1..g3 sample,
* ``<m>.h1w_<s>``: the largest score in the detection window (the goals' windows,
  ``FlightTask.window_s``) and ``<m>.pre_<s>`` the largest in the :data:`PRE_ONSET_S`
  before the onset: the ROC's P_D at any threshold c counts the flights with
  ``pre < c <= h1w`` (an alarm already up at onset detects nothing),
* ``<m>.ep_<s>_in``: per fault-free episode, whether its peak lies in or within
  :data:`PATCH_GUARD_S` of a turbulence patch (the flight's truth), and ``ff_hours_in``:
  the fault-free hours there (false alarms inside / outside patches),
* ``<m>.alarm_code_final``: the fault code ``isolation_time`` after each alarm edge,
* v2 calibration flights: ``<m>.dstat_bmax`` (detectors x 60-s blocks) the block maxima of
  each detector's floated statistic (``airspeed_fdi.detector_statistics``), their names in
  ``<m>.dstat_names`` (JSON) and ``<m>.dstat_bpatch`` (block near a patch).

Normalised scores are ``g_i / gamma_i`` and the *combined* score, which reaches 1 when the
scheme's alarm rule would fire: the running maxima of ``g_i / gamma_i`` over ``COMBINE_S``
seconds, the smaller of R1 and R2 (``alarm_rule = "paper"``) or the second largest of the three
(``"two_of_three"``), for v2 at least ``g_clog`` (see :func:`scheme_scores`).  For the
baselines the score is each check's own (PX4: integrator over
ASPD_FS_INTEG; ArduPilot: ln(health) / ln(0.1)).
"""

from __future__ import annotations

import json
import time
from functools import lru_cache
from typing import Any

import numpy as np

from airspeed_fdi.campaign.backend import DT, FlightData, make_flight
from airspeed_fdi.campaign.baselines import BASELINES, run_baselines
from airspeed_fdi.campaign.stats import dilate, episode_peaks, running_max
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
PATCH_GUARD_S = 10.0  #: alarms this close to a turbulence patch count as inside it [s]
#: a score at or above a threshold this long before the onset means the alarm is (still)
#: up at the onset (the return to normal takes reset_confirm_time = 10 s below it, after
#: the 10-s combination window): no new alarm, no detection at that threshold [s]
PRE_ONSET_S = 20.0
PRE_ONSET = int(round(PRE_ONSET_S / DT))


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


def window_end(task: FlightTask, flight: FlightData) -> float:
    """End of the detection window [s]: the fault complete + ``task.window_s``, or the end
    of the fault-present time (loss of control, recovery, the flight's end) if None."""
    if flight.onset_s is None:
        return float("nan")
    if task.window_s is None:
        return float("inf")
    return task.complete_s(flight.onset_s) + float(task.window_s)


def near_patch(t: np.ndarray, flight: FlightData, guard_s: float = PATCH_GUARD_S
               ) -> np.ndarray:
    """Samples inside a turbulence patch or within ``guard_s`` of one (truth; all False if
    the flight's source gives no patch truth)."""
    if flight.in_patch is None or len(flight.in_patch) != len(t):
        return np.zeros(len(t), dtype=bool)
    return dilate(flight.in_patch, int(round(guard_s / DT)))


def is_v2(cfg: Any) -> bool:
    """True for a v2 configuration (``detection = "v2"``, docs/v2-design.md)."""
    return getattr(cfg, "detection", "paper") == "v2"


def scheme_scores(cfg: Any, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Normalised scores of one scheme's run: ``g_i / gamma_i`` and the combined score.

    The combined score reaches 1 when the scheme alarms: the alarm rule
    (:func:`airspeed_fdi.decision.combined_score`) on the running maxima of ``g_i /
    gamma_i`` over :data:`COMBINE_S`; for v2 also ``g_clog / gamma_clog`` (any-of: the clog
    channel feeds the pitot hypothesis).  Scaling all of a scheme's thresholds by ``c``
    is then the threshold ``c`` on this score (the ROC sweep).
    """
    gammas = (cfg.gamma1, cfg.gamma2, cfg.gamma3)
    n = np.vstack([np.asarray(out[f"g{i + 1}"], float) / gammas[i] for i in range(3)])
    window = max(1, int(round(COMBINE_S / DT)))
    scores = {"g1": n[0], "g2": n[1], "g3": n[2],
              "comb": combined_score(n, cfg.alarm_rule, window)}
    if is_v2(cfg) and "g_clog" in out:
        clog = np.asarray(out["g_clog"], float) / float(getattr(cfg, "gamma_clog", 1.0))
        scores["gclog"] = clog
        scores["comb"] = np.maximum(scores["comb"], clog)
    return scores


def statistic_block_maxima(stats: dict[str, np.ndarray], ff: np.ndarray,
                           flag: np.ndarray | None = None, block: int = BLOCK
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(detectors, blocks) maxima of each statistic over consecutive fault-free blocks of
    ``block`` samples (samples where every statistic is finite: NaN before settling), and
    per block whether ``flag`` (near a patch) is True anywhere in it."""
    names = list(stats)
    x = np.vstack([np.asarray(stats[k], float) for k in names]) if names else \
        np.zeros((0, len(ff)))
    f = np.zeros(len(ff), bool) if flag is None else np.asarray(flag, bool)
    ok = np.asarray(ff, bool) & np.all(np.isfinite(x), axis=0)
    x, f = x[:, ok], f[ok]
    nb = x.shape[1] // block
    return (x[:, :nb * block].reshape(len(names), nb, block).max(axis=2),
            f[:nb * block].reshape(nb, block).any(axis=1))


def score_blocks(x: np.ndarray, ff: np.ndarray, patch: np.ndarray | None = None,
                 block: int = BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """Maxima of a score over consecutive blocks of ``block`` fault-free samples (the last
    block may be shorter), and per block whether it touches ``patch``: the ROC's false
    alarms at any threshold c are the runs of consecutive blocks reaching c
    (:func:`airspeed_fdi.campaign.roc.crossing_floors`)."""
    v = np.asarray(x, float)[np.asarray(ff, bool)]
    f = (np.zeros(v.size, bool) if patch is None
         else np.asarray(patch, bool)[np.asarray(ff, bool)])
    if v.size == 0:
        return np.zeros(0), np.zeros(0, bool)
    starts = np.arange(0, v.size, block)
    return np.maximum.reduceat(v, starts), np.logical_or.reduceat(f, starts)


def final_codes(code: np.ndarray | None, alarm: np.ndarray, edges: np.ndarray,
                delay: int) -> np.ndarray:
    """The fault code ``delay`` samples after each alarm edge (the isolation re-evaluated
    while the alarm is young, then frozen), or at the alarm's last sample if it ends first."""
    if code is None:
        return np.ones(edges.size, dtype=np.int64)
    out = np.zeros(edges.size, dtype=np.int64)
    alarm = np.asarray(alarm, bool)
    for j, e in enumerate(edges):
        k = min(e + delay, len(alarm) - 1)
        off = np.flatnonzero(~alarm[e:k + 1])
        if off.size:
            k = e + int(off[0]) - 1
        out[j] = int(code[k])
    return out


def summarize_method(name: str, t: np.ndarray, scores: dict[str, np.ndarray],
                     alarm: np.ndarray, code: np.ndarray | None, restored: np.ndarray | None,
                     ff: np.ndarray, h1: np.ndarray, window: np.ndarray | None = None,
                     patch: np.ndarray | None = None, isolation_delay: int = 0
                     ) -> dict[str, Any]:
    """Summary of one method's output on one flight (names prefixed ``name.``).

    ``window``: the detection-window mask (``h1w_<s>``: the score's maximum in it);
    ``patch``: near-patch truth (``ep_<s>_in``: the episode peaks' patch flags).
    """
    out: dict[str, Any] = {}
    for s, x in scores.items():
        out[f"{name}.ep_{s}"], flags = episode_peaks(x, ff, patch)
        if patch is not None:
            out[f"{name}.ep_{s}_in"] = flags
        if s == "comb":
            out[f"{name}.bm_{s}"], out[f"{name}.bm_{s}_in"] = score_blocks(x, ff, patch)
        out[f"{name}.h1_{s}"] = float(x[h1].max()) if h1.any() else np.nan
        if window is not None:
            out[f"{name}.h1w_{s}"] = float(x[window].max()) if window.any() else np.nan
            first = int(np.argmax(window)) if window.any() else 0
            pre = x[max(0, first - PRE_ONSET):first]
            out[f"{name}.pre_{s}"] = float(pre.max()) if pre.size else -np.inf
    edges = rising_edges(alarm)
    out[f"{name}.alarm_t"] = t[edges]
    out[f"{name}.alarm_code"] = (code[edges] if code is not None
                                 else np.ones(edges.size, dtype=np.int64))
    out[f"{name}.alarm_code_final"] = final_codes(code, alarm, edges, isolation_delay)
    if patch is not None:
        out[f"{name}.alarm_in"] = np.asarray(patch, bool)[edges]
    rest = rising_edges(restored) if restored is not None else falling_edges(alarm)
    out[f"{name}.restore_t"] = t[rest]
    return out


def _statistics(cfg: Any, tel: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    from airspeed_fdi import detector_statistics

    return detector_statistics(cfg, tel, DT)


@lru_cache(maxsize=64)
def scheme_config(name: str, cfg_json: str) -> Any:
    """The :class:`~airspeed_fdi.config.DiagnoserConfig` of a task's scheme, parsed and
    validated once per process (a campaign repeats the same few schemes; it is frozen)."""
    from airspeed_fdi.config import DiagnoserConfig

    return DiagnoserConfig.from_dict(json.loads(cfg_json), source=f"scheme {name}")


def diagnose(task: FlightTask, flight: FlightData) -> dict[str, Any]:
    """Run every scheme of the task on the flight's telemetry; returns the summaries."""
    from airspeed_fdi.diagnoser import Diagnoser

    tel = flight.telemetry
    t = np.asarray(tel["time"], dtype=float)
    ff, h1 = _masks(t, flight, task.settle_s)
    win = h1 & (t <= window_end(task, flight)) if flight.onset_s is not None else h1
    patch = near_patch(t, flight)
    res: dict[str, Any] = {}
    for name, cfg_json in task.schemes:
        cfg = scheme_config(name, cfg_json)
        if task.keep_stats and is_v2(cfg):  # calibration: the floated statistics only
            start = time.perf_counter()
            stats = _statistics(cfg, tel)
            res[f"{name}.wall_s"] = time.perf_counter() - start
            res[f"{name}.dstat_names"] = json.dumps(list(stats))
            res[f"{name}.dstat_bmax"], res[f"{name}.dstat_bpatch"] = \
                statistic_block_maxima(stats, ff, patch)
            continue
        start = time.perf_counter()
        out = Diagnoser(cfg).run(tel, dt=DT)
        res[f"{name}.wall_s"] = time.perf_counter() - start
        g = np.vstack([out[f"g{i}"] for i in range(1, 4)])
        scores = scheme_scores(cfg, out)
        delay = int(round(float(getattr(cfg, "isolation_time", 0.0)) / DT))
        res.update(summarize_method(name, t, scores, out["alarm"], out["fault_code"],
                                    out["normal_restored"], ff, h1, win, patch, delay))
        cross = np.full(3, np.nan)
        if flight.onset_s is not None:
            for i, s in enumerate(("g1", "g2", "g3")):  # an up-crossing while the fault is on
                ups = rising_edges(scores[s] >= 1.0)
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
    win = h1 & (t <= window_end(task, flight)) if flight.onset_s is not None else h1
    patch = near_patch(t, flight)
    for b in BASELINES:
        res.update(summarize_method(b, t, {"comb": base[f"{b}_score"]}, base[f"{b}_failed"],
                                    None, None, ff, h1, win, patch))
    res["baselines_wall_s"] = time.perf_counter() - start_b
    nan = np.nan
    res.update({
        "onset_s": nan if flight.onset_s is None else flight.onset_s,
        "fault_end_s": nan if flight.fault_end_s is None else flight.fault_end_s,
        "loss_of_control_s": nan if flight.loss_of_control_s is None
        else flight.loss_of_control_s,
        "ff_hours": float(ff.sum()) * DT / 3600.0,
        "ff_hours_in": float((ff & patch).sum()) * DT / 3600.0,
        "window_end_s": window_end(task, flight),
        "window_in_patch": bool((win & patch).any()),
        "patch_truth": flight.in_patch is not None,
        "h1_s": float(h1.sum()) * DT,
        "end_s": float(t[-1]) if t.size else 0.0,
        "plant_wall_s": plant_s,
        "wall_s": time.perf_counter() - start,
    })
    return res
