"""The design-flight measurements behind the slow faults (docs/v2-design.md section 9).

    .venv/bin/python examples/v2_slow_study.py              # 12 design hours per level, ~40 s
    .venv/bin/python examples/v2_slow_study.py --hours 4 --faults 4 --cal 2   # quicker

Flights as the campaign flies them (models/campaigns/v2.toml): closed loop, onsets at 300 s
plus the seed's phase of the circuit (``onset_spread_s`` 60 s), pitot ramps at 0.35 m/s^2 to
4 and 6 m/s then held, a 30 % thrust loss reached in 60 s; each flight ends at its goal's
deadline (ramps 60 s after reaching their size, the thrust loss 60 s after it is complete).
The v2 preset (models/diagnoser_banshee.toml, unchanged) diagnoses them.  Design seeds only:
fault-free 7500-7523, ramps 4 m/s 7524-7547, 6 m/s 7548-7571, thrust loss 7572-7595 (12 per
level; calibration flights use seeds 0-371, evaluation flights from 1 000 000).  Printed per
turbulence level:

1. **signatures**: medians over the fault flights of 10-s means at lags after the onset:
   the fault (truth), R1..R3, what each estimator absorbed (the GPS-derived airspeed's and
   the thrust observer's error against the true airspeed), the change of the EKF wind
   vector, of the observer's Theta_uu and of the shaft speed against the 60 s before onset
   (part 2 adds the EKF's pitot scale, ``scale`` = a - 1 in 1e-3);
2. **window means**: the 60-s mean ending at the deadline of R1..R3 (raw and AR(2)-whitened)
   and of the estimators' states (minus their 60 s before), fault-free (every 10 s of every
   fault-free hour) against the fault flights: the ratio of the fault's median shift to the
   fault-free maximum bounds any detector that averages that signal over the window;
3. **R1 in turns**: the wind EKF follows a bias that turns with the aircraft with the lag of
   its gain, so R1 sees b psi_dot dt / K1 during a turn (K1 its steady gain): measured
   against that prediction;
4. **adaptation drift** (``r2.theta_drift``, airspeed_fdi.detectors.adaptation_drift: the
   newest 10 s of Theta_uu against the 60 s that ended 60 s before, over sqrt(turbulence
   factor) like every v2 statistic): its fault-free maximum and its value (the largest
   before the deadline) on each fault family, and the provisional calibration of section 9
   (sigma and threshold from calibration seeds, ``--cal`` flights per condition);
5. with ``--wired``: the same design flights through the diagnoser with the drift wired in
   (``v2_drift_horizon_s`` = 60 s, the provisional sigma and threshold; objects path, ~5
   min more on 2 busy cores): fault-free alarms, detections before the deadline, delays and
   the fault code ``isolation_time`` after the alarm.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import lfilter

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.backend import make_flight, plant_scenario
from airspeed_fdi.campaign.evaluate import onset_fraction
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.detectors import AdaptationDrift, AdaptationDriftParams
from airspeed_fdi.plant import simulate_flight
from airspeed_fdi.v2_channels import estimator_gains

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "models" / "diagnoser_banshee.toml"
DT = 0.1
SETTLE = 1500  # samples (150 s)
LEVELS = ("light", "moderate")
KINDS = ("ramp4", "ramp6", "thrust")
SEED0 = {"h0": 7500, "ramp4": 7524, "ramp6": 7548, "thrust": 7572}
#: the adaptation drift's spans [s]: the gust scale L/V ~ 10 s, one leg-and-turn cycle of
#: the circuit, the goal's window after the fault is complete
AVERAGE_S, REFERENCE_S, HORIZON_S = 10.0, 60.0, 60.0
WINDOW = 600  # samples: the 60-s window means of part 2
LAGS = (5, 11, 20, 30, 45, 60, 77, 90, 120)  # s after the onset (part 1)
SIGNALS = ("r1", "r2", "r3", "w1", "w2", "w3", "theta", "n", "wind_n", "wind_e", "scale")
STATES = ("theta", "n", "wind_n", "wind_e", "scale")  # taken against their 60 s before the onset


def task(kind: str, seed: int, level: str, wind: float | None = None) -> FlightTask:
    if kind in ("h0", "cal"):
        return FlightTask(kind="h0", seed=seed, duration_s=3600.0, turbulence=level,
                          wind_speed=wind, settle_s=150.0)
    shift = round(60.0 * onset_fraction(seed), 1)
    onset = 300.0 + shift
    if kind.startswith("ramp"):
        size = float(kind[4:])
        return FlightTask(kind="ramp", seed=seed, duration_s=onset + size / 0.35 + 60.0,
                          turbulence=level, magnitude=size, rate=0.35, onset_s=onset,
                          settle_s=150.0)
    return FlightTask(kind="thrust_loss", seed=seed, duration_s=onset + 120.0,
                      turbulence=level, magnitude=0.3, rate=0.005, onset_s=onset,
                      settle_s=150.0)


def drift_statistic(theta: np.ndarray, factor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d, |d| / sqrt(factor)) per sample of the AdaptationDrift on Theta_uu after settling
    (sigma 1: d in Theta_uu's unit; NaN before the reference span is complete)."""
    det = AdaptationDrift(AdaptationDriftParams(
        average=round(AVERAGE_S / DT), horizon=round(HORIZON_S / DT),
        reference=round(REFERENCE_S / DT), sigma=1.0))
    d = np.full(theta.size, np.nan)
    span = det.window.size
    for k in range(SETTLE, theta.size):
        det.update(theta[k])
        if det.count == span:
            d[k] = det.estimate
    return d, np.abs(d) / np.sqrt(np.maximum(factor, 1.0))


def one(args: tuple[str, int, str, float | None]) -> tuple[str, str, dict[str, Any]]:
    kind, seed, level, wind = args
    # the plant's flight itself: its truth (true airspeed, the fault) shows what the
    # estimators absorbed
    flight = simulate_flight(plant_scenario(task(kind, seed, level, wind)))
    tel = {k: np.asarray(v) for k, v in flight.telemetry.items()}
    truth = flight.truth
    cfg = DiagnoserConfig.from_toml(PRESET)
    out = Diagnoser(cfg).run(tel, DT)
    s: dict[str, np.ndarray] = {k: np.asarray(out[k], float) for k in ("r1", "r2", "r3")}
    for j, ch in enumerate(("r1", "r2", "r3")):
        a1, a2 = getattr(cfg, f"{ch}_ar1"), getattr(cfg, f"{ch}_ar2")
        s[f"w{j + 1}"] = lfilter([1.0, -a1, -a2], [1.0], s[ch])
    s["theta"] = np.asarray(out["theta_uu"], float) * 1e3  # x 1e-3
    s["n"] = np.asarray(tel["n_prop"], float)
    ws, wd = np.asarray(out["wind_speed"], float), np.asarray(out["wind_dir"], float)
    s["wind_n"], s["wind_e"] = ws * np.cos(wd), ws * np.sin(wd)
    s["scale"] = (np.asarray(out["pitot_scale"], float) - 1.0) * 1e3  # x 1e-3
    factor = np.asarray(out["turbulence_factor"], float)
    d, drift = drift_statistic(s["theta"], factor)
    n = s["r1"].size
    res: dict[str, Any] = {"n": n}
    csum = {k: np.concatenate([[0.0], np.cumsum(v)]) for k, v in s.items()}

    def mean(name: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (csum[name][b] - csum[name][a]) / (b - a)

    # part 3: |10-s mean of R1| (non-overlapping), the most a short R1 window gets
    r1_10 = np.abs(mean("r1", np.arange(0, n - 100, 100), np.arange(100, n, 100)))
    if kind in ("h0", "cal"):
        res["drift"] = np.nan_to_num(drift[SETTLE:])
        res["d"] = d[SETTLE:]
        res["r1_10"] = r1_10[SETTLE // 100:]
        # part 2 fault-free: the 60-s window mean ending at each t0 + deadline lag, t0 every
        # 10 s (states against their 60 s before t0)
        for kk, lag in (("ramp4", 714), ("ramp6", 771), ("thrust", 1200)):
            t0 = np.arange(SETTLE + 600, n - lag - 1, 100)
            res[kk] = {name: mean(name, t0 + lag - WINDOW, t0 + lag)
                       - (mean(name, t0 - 600, t0) if name in STATES else 0.0)
                       for name in SIGNALS}
        return kind, level, res
    k0 = int(np.argmax(np.asarray(truth["fault_active"], bool)))  # the onset's sample
    deadline = {"ramp4": 714, "ramp6": 771, "thrust": 1200}[kind]
    complete = k0 + {"ramp4": 114, "ramp6": 171, "thrust": 600}[kind]
    res["r1_10"] = float(r1_10[complete // 100:].max()) if complete // 100 < r1_10.size \
        else float("nan")
    if k0 + deadline > n:  # control lost before the deadline
        res["lost_s"] = (n - k0) * DT
    res["drift"] = float(np.nanmax(drift[k0:min(k0 + deadline, n)]))
    end = min(k0 + deadline, n)
    res["delay_frac"] = drift[k0:end]  # the statistic from the onset on (part 4 delays)
    if end == k0 + deadline:
        a, b = np.array([end - WINDOW]), np.array([end])
        res["window"] = {name: float((mean(name, a, b) - (mean(name, np.array([k0 - 600]),
                                                                np.array([k0]))
                                                           if name in STATES else 0.0))[0])
                         for name in SIGNALS}
    # part 1: 10-s means at the lags, states against their 60 s before the onset
    rows = {}
    v_true = np.asarray(truth["v_air_true"], float)
    absorbed = {"fault": np.asarray(truth["fault_value"], float),
                "ekf": np.asarray(out["v_gps2air"], float) - v_true,
                "obs": np.asarray(out["v_thrust"], float) - v_true}
    for lag in LAGS:
        a, b = k0 + 10 * lag - 50, k0 + 10 * lag + 50
        if b > n:
            continue
        m = {name: float(np.mean(s[name][a:b])) - (float(np.mean(s[name][k0 - 600:k0]))
                                                   if name in STATES else 0.0)
             for name in ("r1", "r2", "r3", "theta", "n", "wind_n", "wind_e")}
        m["wind"] = math.hypot(m.pop("wind_n"), m.pop("wind_e"))
        m.update({k: float(np.mean(v[a:b])) for k, v in absorbed.items()})
        rows[lag] = m
    res["lags"] = rows
    return kind, level, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=int, default=12, help="fault-free design hours per level")
    ap.add_argument("--faults", type=int, default=12, help="fault flights per kind and level")
    ap.add_argument("--cal", type=int, default=6,
                    help="calibration-seed hours per condition (2 winds x 2 levels)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--wired", action="store_true",
                    help="also run the diagnoser with the drift wired in (part 5)")
    args = ap.parse_args()
    jobs: list[tuple[str, int, str, float | None]] = []
    for li, lv in enumerate(LEVELS):
        jobs += [("h0", SEED0["h0"] + 12 * li + i, lv, None) for i in range(args.hours)]
        jobs += [(k, SEED0[k] + 12 * li + i, lv, None) for k in KINDS
                 for i in range(args.faults)]
        # the campaign's calibration conditions: seeds from 0 per (level, wind), 93 each
        jobs += [("cal", 186 * li + 93 * wi + i, lv, wind)
                 for wi, wind in enumerate((3.0, 8.0)) for i in range(args.cal)]
    acc: dict[tuple[str, str], list[dict[str, Any]]] = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for kind, level, res in ex.map(one, jobs):
            acc.setdefault((kind, level), []).append(res)
        sigma, threshold = report(acc, args)
        if args.wired:
            wired_jobs = [(k, seed, lv, sigma, threshold) for k, seed, lv, _ in jobs
                          if k != "cal"]
            runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
            for kind, level, res in ex.map(wired, wired_jobs):
                runs.setdefault((kind, level), []).append(res)
            report_wired(runs, sigma, threshold)


def wired(args: tuple[str, int, str, float, float]) -> tuple[str, str, dict[str, Any]]:
    """Part 5: one design flight through the diagnoser with the adaptation drift."""
    kind, seed, level, sigma, threshold = args
    flight = make_flight(task(kind, seed, level))
    cfg = DiagnoserConfig.from_toml(PRESET).replace(
        v2_drift_horizon_s=HORIZON_S, v2_drift_reference_s=REFERENCE_S,
        v2_drift_average_s=AVERAGE_S, v2_drift_sigma=sigma * 1e-3,
        threshold_r2_theta_drift=0.5 * threshold ** 2)
    out = Diagnoser(cfg).run(flight.telemetry, DT)
    alarm = np.asarray(out["alarm"], bool)
    n = alarm.size
    res: dict[str, Any] = {"hours": max(n - SETTLE, 0) * DT / 3600}
    if kind == "h0":
        edges = np.flatnonzero(alarm[1:] & ~alarm[:-1])
        res["alarms"] = int(edges.size + alarm[0])
        return kind, level, res
    k0 = int(round(flight.onset_s / DT))
    deadline = {"ramp4": 714, "ramp6": 771, "thrust": 1200}[kind]
    first = np.flatnonzero(alarm[:k0])
    res["early"] = bool(first.size)  # a (false) alarm before the onset
    hit = np.flatnonzero(alarm[k0:min(k0 + deadline, n)])
    res["lost"] = k0 + deadline > n
    if hit.size:
        k = k0 + int(hit[0])
        res["delay"] = (k - k0) * DT
        res["code"] = int(np.asarray(out["fault_code"])[min(k + round(cfg.isolation_time
                                                                        / DT), n - 1)])
    return kind, level, res


def report_wired(runs: dict[tuple[str, str], list[dict[str, Any]]], sigma: float,
                 threshold: float) -> None:
    print(f"\n  5. the drift wired in (v2 preset + v2_drift_horizon_s {HORIZON_S:g} s, "
          f"v2_drift_sigma {sigma:.3f}e-3, threshold_r2_theta_drift "
          f"{0.5 * threshold ** 2:.1f} nats)")
    names = {1: "pitot", 2: "gps", 3: "propulsion", 9: "undetermined"}
    for level in LEVELS:
        h0 = runs[("h0", level)]
        print(f"     {level}: fault-free alarms {sum(r['alarms'] for r in h0)} in "
              f"{sum(r['hours'] for r in h0):.1f} h")
        for kind in KINDS:
            rs = runs[(kind, level)]
            hits = [r for r in rs if "delay" in r]
            codes = [names.get(r["code"], str(r["code"])) for r in hits]
            summary = ", ".join(f"{c} {codes.count(c)}" for c in sorted(set(codes)))
            print(f"       {kind:6s} detected {len(hits)}/{len(rs)} before the deadline "
                  f"(median delay {np.median([r['delay'] for r in hits]) if hits else 0:.1f}"
                  f" s; lost control before it {sum(r['lost'] for r in rs)}; alarm before "
                  f"the onset {sum(r['early'] for r in rs)}); code after isolation_time: "
                  f"{summary}")


def report(acc: dict[tuple[str, str], list[dict[str, Any]]], args: Any
           ) -> tuple[float, float]:
    """Print parts 1-4; returns the provisional (sigma [x 1e-3], threshold [sigma])."""
    k1, _ = estimator_gains(DiagnoserConfig.from_toml(PRESET))
    for level in LEVELS:
        print(f"\n===== {level}: {args.hours} fault-free design hours, {args.faults} flights "
              "per fault")
        for kind in KINDS:
            rows = [r["lags"] for r in acc[(kind, level)]]
            print(f"  1. {kind}: medians of 10-s means after the onset (theta x 1e-3, "
                  "states minus their 60 s before the onset)")
            print("     lag s   fault     ekf     obs      r1      r2      r3   theta       n"
                  "    wind   (ekf, obs: GPS-derived and thrust-observer airspeed - truth)")
            for lag in LAGS:
                vals = [r[lag] for r in rows if lag in r]
                if vals:
                    print(f"     {lag:5d} " + " ".join(
                        f"{np.median([v[k] for v in vals]):7.2f}"
                        for k in ("fault", "ekf", "obs", "r1", "r2", "r3", "theta", "n",
                                  "wind")))
        print("  2. 60-s mean ending at the deadline: fault-free max |.| (sd) | fault median "
              "(min |.|) | median / fault-free max")
        for kind in KINDS:
            h0 = {name: np.concatenate([r[kind][name] for r in acc[("h0", level)]])
                  for name in SIGNALS}
            faults = [r["window"] for r in acc[(kind, level)] if "window" in r]
            print(f"     {kind} ({len(faults)} flights reaching the deadline)")
            for name in SIGNALS:
                f = np.array([w[name] for w in faults])
                hmax = np.abs(h0[name]).max()
                print(f"       {name:7s} {hmax:8.3f} ({h0[name].std():6.3f}) | "
                      f"{np.median(f):8.3f} ({np.abs(f).min():7.3f}) | "
                      f"{abs(np.median(f)) / hmax:5.2f}")
        h0 = np.concatenate([r["r1_10"] for r in acc[("h0", level)]])
        print(f"  3. |10-s mean of R1| from the fault's completion to the deadline (the "
              f"EKF's wind follows the pitot within dt/K1 = {DT / k1:.2f} s): fault-free "
              f"max {h0.max():.2f}, q99.9 {np.quantile(h0, 0.999):.2f} m/s")
        for kind in KINDS:
            v = np.array([r["r1_10"] for r in acc[(kind, level)]])
            print(f"     {kind:6s} median {np.nanmedian(v):.2f}, max {np.nanmax(v):.2f} m/s")
    # part 4: the adaptation drift
    cal = np.concatenate([r["d"] for lv in LEVELS for r in acc[("cal", lv)]])
    cal_f = np.concatenate([r["drift"] for lv in LEVELS for r in acc[("cal", lv)]])
    sigma = float(np.nanstd(cal))
    threshold = 1.25 * float(np.nanmax(cal_f)) / sigma
    cal_h = sum(r["drift"].size for lv in LEVELS for r in acc[("cal", lv)]) * DT / 3600
    print(f"\n  4. adaptation drift |d| / sqrt(factor) [x 1e-3]; provisional calibration on "
          f"{cal_h:.1f} h of calibration seeds: sigma {sigma:.3f}e-3, threshold 1.25 x max "
          f"= {threshold:.2f} sigma ({0.5 * threshold ** 2:.1f} nats)")
    for level in LEVELS:
        h0 = [r["drift"] for r in acc[("h0", level)]]
        hmax = max(float(x.max()) for x in h0)
        hours = sum(x.size for x in h0) * DT / 3600
        fa = sum(int(np.any(x / sigma >= threshold)) for x in h0)
        print(f"     {level}: fault-free max {hmax:.2f} over {hours:.1f} h "
              f"({hmax / sigma:.2f} sigma; flights over the threshold {fa})")
        for kind in KINDS:
            rs = acc[(kind, level)]
            v = np.array([r["drift"] for r in rs])
            lost = [round(r["lost_s"]) for r in rs if "lost_s" in r]
            delays = [float(np.argmax(r["delay_frac"] / sigma >= threshold)) * DT
                      for r in rs if np.any(r["delay_frac"] / sigma >= threshold)]
            print(f"       {kind:6s} min {v.min():6.2f}  median {np.median(v):6.2f}  "
                  f"min / fault-free max {v.min() / hmax:5.2f}  "
                  f"P_D at the fault-free max {np.mean(v > hmax):.2f}, at the provisional "
                  f"threshold {np.mean(v / sigma >= threshold):.2f} (median delay "
                  f"{np.median(delays) if delays else float('nan'):.1f} s after onset)"
                  + (f"; lost control {lost} s after onset" if lost else ""))
    return sigma, threshold


if __name__ == "__main__":
    main()
