"""Measured tuning study of the diagnoser on the simulated Banshee (docs/tuning.md).

    .venv/bin/python examples/tune_diagnoser.py            # the study table (a few minutes)
    .venv/bin/python examples/tune_diagnoser.py --write    # and models/presets/paper_banshee.toml
    .venv/bin/python examples/tune_diagnoser.py --only refit_w25_qw1e-2_2of3   # one configuration

Method (all flights: models/scenarios/fault_free.toml, 30 min, moderate Dryden turbulence):

1. calibration flights (seeds 1-4): the diagnoser with infinite thresholds gives the raw
   residuals, an AR(2) prewhitening is re-fitted on them (the estimators change the residual's
   colour), a second run gives the fault-free statistics g1..g3 after ``settle_time``;
2. thresholds for 0.003 false alarms per hour: (44) with the pooled, b_w-scaled Weibull fit
   of :func:`airspeed_fdi.thresholds.design_threshold` ("worst" flight) on the maxima of ``ln g``
   over 60-s blocks (one nearly independent sample per minute), because the Weibull of (43)
   does not fit the raw ``g`` (see docs/tuning.md); the raw-``g`` design and its held-out
   false alarms are printed for comparison;
3. held-out flights (seeds 5-8) with those thresholds: false alarms, and fault trials.  An
   additive pitot fault (45) step / (46) ramp is added to the recorded pitot reading from an
   onset; the diagnoser's state at the onset is copied from the fault-free run (the diagnoser
   is causal), so each trial only costs the samples after the onset.  Onsets every 200 s from
   300 s: 7 per flight, 28 trials per fault size.  Detected = alarm within 30 s of the onset
   (step) or of the end of the ramp.

Open-loop injection: the autopilot does not react to the false reading here; the closed-loop
scenarios (models/scenarios/pitot_*.toml) are run for the chosen configuration at the end.
"""

from __future__ import annotations

import argparse
import copy
import math
import pickle
import sys
from pathlib import Path

import numpy as np

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.plant import load_scenario, simulate_flight
from airspeed_fdi.synthetic import pitot_fault
from airspeed_fdi.thresholds import (
    design_threshold,
)
from airspeed_fdi.whitening import fit_ar

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1
P_HOUR = 0.003
CACHE = Path("/tmp/plant_flights.pkl")
SEEDS = range(1, 9)
N_CAL = 4
ONSETS = tuple(range(300, 1700, 200))
BLOCK_S = 60.0  # s, block length of the maxima the thresholds are fitted on
HORIZON = 30.0  # s after the onset (step) or the end of the ramp
STEPS = (2.0, 3.0, 4.0, 5.0, 6.5, 8.0, 10.0, -6.0)
RAMPS = ((4.0, 0.5), (5.0, 0.35), (7.5, 0.5))
INF = {"gamma1": 1e300, "gamma2": 1e300, "gamma3": 1e300}

#: the configurations of the study (changes from DiagnoserConfig())
CONFIGS: dict[str, dict] = {
    "paper_h1_w25": {},
    "refit_w25": {"null_scale": "refit"},
    "h1_w25_qw1e-2": {"ekf_q_wind_speed": 1e-2},
    "h1_w50": {"glrt_window": 50},
    "refit_w50": {"null_scale": "refit", "glrt_window": 50},
    "refit_w100": {"null_scale": "refit", "glrt_window": 100},
    "refit_w50_qw1e-3": {"null_scale": "refit", "glrt_window": 50, "ekf_q_wind_speed": 1e-3},
    "refit_w50_qw1e-2": {"null_scale": "refit", "glrt_window": 50, "ekf_q_wind_speed": 1e-2},
    "refit_w25_qw1e-3": {"null_scale": "refit", "ekf_q_wind_speed": 1e-3},
    "refit_w25_qw1e-2": {"null_scale": "refit", "ekf_q_wind_speed": 1e-2},
    "refit_w25_qw1e-2_2of3": {"null_scale": "refit", "ekf_q_wind_speed": 1e-2,
                              "alarm_rule": "two_of_three"},
    "refit_w50_qw1e-3_dir1e-4": {"null_scale": "refit", "glrt_window": 50,
                                 "ekf_q_wind_speed": 1e-3, "ekf_q_wind_dir": 1e-4},
    "refit_w50_qw1e-5": {"null_scale": "refit", "glrt_window": 50, "ekf_q_wind_speed": 1e-5},
    "refit_w50_L0.2": {"null_scale": "refit", "glrt_window": 50, "observer_gain": 0.2},
    "refit_w50_L1": {"null_scale": "refit", "glrt_window": 50, "observer_gain": 1.0},
    "refit_w25_ar0": {"null_scale": "refit", "ar_scale": 0.0},
    "refit_w25_ar0.5": {"null_scale": "refit", "ar_scale": 0.5},
    "refit_w50_2of3": {"null_scale": "refit", "glrt_window": 50,
                       "alarm_rule": "two_of_three"},
}


def flights() -> list[dict[str, np.ndarray]]:
    """Fault-free 30-min flights, seeds 1-8 (cached in /tmp)."""
    if CACHE.exists():
        with CACHE.open("rb") as fh:
            return pickle.load(fh)
    sc = load_scenario(ROOT / "models" / "scenarios" / "fault_free.toml")
    out = [simulate_flight(sc.with_overrides({"flight.seed": s, "flight.duration_s": 1800.0}))
           .telemetry for s in SEEDS]
    with CACHE.open("wb") as fh:
        pickle.dump(out, fh)
    return out


def block_threshold(samples: list[np.ndarray], p_hour: float = P_HOUR) -> float:
    """gamma from (44) on the per-minute maxima of ln g (blocks of BLOCK_S seconds).

    The Weibull (43) does not fit the raw g (nor ln g sample by sample: successive samples
    are strongly dependent); the maxima of ln g over 60-s blocks are nearly independent and
    their Weibull fit (pooled, b_w-scaled, "worst" flight, design_threshold) gives ln gamma
    for ``p_hour`` with one sample per block.
    """
    n = int(round(BLOCK_S / DT))
    maxima = [np.log(s[: s.size // n * n]).reshape(-1, n).max(axis=1) + 1e-3 for s in samples]
    return math.exp(design_threshold(maxima, p_hour, BLOCK_S).gamma)


def calibrate(cfg: DiagnoserConfig, cal: list[dict],
              ar_scale: float = 1.0) -> tuple[DiagnoserConfig, dict]:
    """Re-fit the AR(2) prewhitening and design gamma1..3 on the calibration flights.

    ``ar_scale`` multiplies the fitted AR coefficients (0: no prewhitening, 1: full): partial
    whitening keeps more of a persistent offset (1 - sum a_i).
    """
    raw = cfg.replace(**INF)
    ar = {}
    res = [Diagnoser(raw).run(t, dt=DT) for t in cal]
    for i in (1, 2, 3):
        x = np.concatenate([o[f"r{i}"][o["time"] > cfg.settle_time] for o in res])
        a1, a2 = fit_ar(x, 2)
        ar[f"r{i}_ar1"] = round(ar_scale * float(a1), 3)
        ar[f"r{i}_ar2"] = round(ar_scale * float(a2), 3)
    white = raw.replace(**ar)
    stats = {i: [] for i in (1, 2, 3)}
    for t in cal:
        o = Diagnoser(white).run(t, dt=DT)
        m = o["time"] > cfg.settle_time + 3.0
        for i in stats:
            stats[i].append(o[f"g{i}"][m])
    info = {"ar": ar, "max": {}, "raw_weibull": {}}
    gam = {}
    for i, s in stats.items():
        info["max"][i] = max(float(x.max()) for x in s)
        info["raw_weibull"][i] = design_threshold(s, P_HOUR, DT).gamma
        gam[f"gamma{i}"] = float(f"{block_threshold(s):.3g}")
    info["raw_gammas"] = {f"gamma{i}": v for i, v in info["raw_weibull"].items()}
    return white.replace(**gam), info


def trial(snap: Diagnoser, tel: dict, onset: float, kind: str, mag: float,
          rate: float | None) -> tuple[float | None, int]:
    """Delay [s] of the alarm after ``onset`` (None: missed) and the fault code."""
    end = onset + (abs(mag) / rate if kind == "ramp" else 0.0) + HORIZON
    m = (tel["time"] >= onset) & (tel["time"] < end)
    t = {k: v[m] for k, v in tel.items()}
    t["v_pitot"] = t["v_pitot"] + pitot_fault(t["time"], kind, onset, mag, rate)
    o = copy.deepcopy(snap).run(t, dt=DT)
    if not o["alarm"].any():
        return None, 0
    j = int(np.argmax(o["alarm"]))
    return float(o["time"][j] - onset), int(o["fault_code"][j])


def evaluate(cfg: DiagnoserConfig, held: list[dict], raw_gammas: dict | None = None) -> dict:
    """False alarms on the held-out flights and detection figures per fault size."""
    fa, max_ratio, snaps = 0, {1: 0.0, 2: 0.0, 3: 0.0}, []
    for tel in held:
        d = Diagnoser(cfg)
        start = 0
        for onset in ONSETS:
            stop = int(np.searchsorted(tel["time"], onset))
            d.run({k: v[start:stop] for k, v in tel.items()}, dt=DT)
            start = stop
            if not d.logic.alarm:
                snaps.append((copy.deepcopy(d), tel, float(onset)))
        o = d.run({k: v[start:] for k, v in tel.items()}, dt=DT)
        fa += d.logic.alarm_count
        del o
    for tel in held:  # margin: largest held-out statistic / threshold (no holds)
        o = Diagnoser(cfg.replace(**INF)).run(tel, dt=DT)
        m = o["time"] > cfg.settle_time + 3.0
        for i, g in zip((1, 2, 3), (cfg.gamma1, cfg.gamma2, cfg.gamma3), strict=True):
            max_ratio[i] = max(max_ratio[i], float(o[f"g{i}"][m].max()) / g)
    det = {}
    faults = [("step", a, None) for a in STEPS] + [("ramp", a, r) for a, r in RAMPS]
    for kind, mag, rate in faults:
        delays, codes = [], []
        for snap, tel, onset in snaps:
            dl, code = trial(snap, tel, onset, kind, mag, rate)
            delays.append(dl)
            codes.append(code)
        hit = [x for x in delays if x is not None]
        det[(kind, mag, rate)] = {
            "pd": len(hit) / len(delays), "n": len(delays),
            "median": float(np.median(hit)) if hit else math.nan,
            "p95": float(np.percentile(hit, 95)) if hit else math.nan,
            "under2": sum(x < 2.0 for x in hit) / len(delays),
            "pitot": sum(c == 1 for c in codes) / max(len(hit), 1)}
    raw_fa = 0
    if raw_gammas:
        for tel in held:  # the raw-g (44) design, for comparison
            d = Diagnoser(cfg.replace(**raw_gammas))
            d.run(tel, dt=DT)
            raw_fa += d.logic.alarm_count
    hours = sum((t["time"][-1] - cfg.settle_time) for t in held) / 3600.0
    return {"fa": fa, "raw_fa": raw_fa, "hours": hours, "margin": max_ratio, "det": det}


def smallest(det: dict, kind: str, pd: float = 0.95) -> str:
    """Smallest positive fault size detected with probability >= pd."""
    ok = [k for k, v in det.items() if k[0] == kind and k[1] > 0 and v["pd"] >= pd]
    if not ok:
        return "-"
    k = min(ok, key=lambda k: k[1])
    return f"{k[1]:g}" + (f"@{k[2]:g}" if k[2] else "")


def report(name: str, cfg: DiagnoserConfig, info: dict, ev: dict) -> None:
    print(f"\n=== {name}")
    print("  AR(2):", info["ar"])
    print("  fault-free log10 max g (cal):",
          {i: round(math.log10(v), 1) for i, v in info["max"].items()},
          " raw-g Weibull gamma:", {i: f"{v:.2g}" for i, v in info["raw_weibull"].items()})
    print(f"  raw-g (44) design: {ev['raw_fa']} false alarms on the held-out flights")
    print(f"  gammas (block-max Weibull): {cfg.gamma1:.3g} {cfg.gamma2:.3g} {cfg.gamma3:.3g}; "
          f"held-out: {ev['fa']} false alarms in {ev['hours']:.2f} h, log10 max g/gamma "
          + str({i: round(math.log10(max(v, 1e-300)), 1) for i, v in ev["margin"].items()}))
    print("  fault          P_D   median  p95   <2s   pitot")
    for (kind, mag, rate), v in ev["det"].items():
        lab = f"{kind} {mag:g}" + (f"@{rate:g}" if rate else "")
        print(f"  {lab:13s} {v['pd']:5.2f} {v['median']:6.1f} {v['p95']:6.1f} "
              f"{v['under2']:5.2f} {v['pitot']:5.2f}")
    print(f"  SUMMARY {name}: FA {ev['fa']}/{ev['hours']:.1f}h  step95 "
          f"{smallest(ev['det'], 'step')}  ramp95 {smallest(ev['det'], 'ramp')}  "
          f"10m/s median {ev['det'][('step', 10.0, None)]['median']:.1f}s")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="configuration names to run")
    ap.add_argument("--write", action="store_true", help="write models/presets/paper_banshee.toml")
    ap.add_argument("--chosen", default="refit_w25_qw1e-2_2of3",
                    help="configuration written by --write")
    args = ap.parse_args(argv)
    fl = flights()
    cal, held = fl[:N_CAL], fl[N_CAL:]
    for name in args.only or CONFIGS:
        kw = dict(CONFIGS[name])
        ar_scale = kw.pop("ar_scale", 1.0)
        cfg, info = calibrate(DiagnoserConfig(**kw), cal, ar_scale)
        report(name, cfg, info, evaluate(cfg, held, info["raw_gammas"]))
        if args.write and name == args.chosen:
            cfg.to_toml(ROOT / "models" / "presets" / "paper_banshee.toml")
            print("  written models/presets/paper_banshee.toml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
