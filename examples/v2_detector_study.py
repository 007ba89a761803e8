"""Which change detector beats today's Cauchy GLRT and the autopilot checks (docs/v2-design.md).

    .venv/bin/python examples/v2_detector_study.py            # 2 x 30-min flights per set
    .venv/bin/python examples/v2_detector_study.py --quick    # 1 x 10-min flight per set

Method (everything seeded; calibration and evaluation seeds disjoint):

1. fault-free flights of models/scenarios/fault_free_light.toml and fault_free.toml
   (moderate, patchy), calibration seeds CAL_SEEDS, evaluation seeds EVAL_SEEDS;
2. today's Diagnoser (models/diagnoser_banshee.toml) with infinite thresholds (no hold, no
   alarm) gives the raw residuals r1..r3 and today's statistics g1..g3 (ln g, nats);
3. calibration (pooled over both levels, one operating point for the mixture): AR(2)
   whitening of each residual (:func:`airspeed_fdi.whitening.fit_ar`), its robust scale
   sigma = 1.4826 MAD of the whitened residual, the gust reference (median power of the pitot's
   first differences); every detector's threshold = its largest fault-free value on the
   calibration flights (about one false alarm per calibration span), and a Gumbel tail fit of
   its 60-s block maxima for TARGET_FA_H false alarms per hour;
4. evaluation flights: false alarms per hour at those thresholds (60-s blocks whose maximum
   exceeds the threshold), and open-loop additive pitot faults injected from onsets every
   ONSET_EVERY_S s: steps of 3 and 5 m/s (detected within 10 s) and ramps at 0.35 m/s^2 to
   4 and 6 m/s (detected within 60 s of reaching the size).  The diagnoser's state at the
   onset is copied from the fault-free run, so its residuals carry the estimators' response
   to the fault; the offline detectors are re-run from WARMUP_S before the onset;
5. the PX4-style and ArduPilot-style checks (airspeed_fdi.campaign.baselines) on the same
   flights, their scores (1 = trip) treated like statistics: same thresholds rule.

Detector parameters come from physics or fault-free data only: step window 10 s (the goal's
detection horizon), ramp window 30 s (a 0.35 m/s^2 ramp reaches 6 m/s in 17 s), Huber
c = 1.345 (95 % Gaussian efficiency), gust time constant 5 s (the MIL-HDBK-1797 length scale
L / V = 533 m / 50 m/s ~ 10 s: shorter than a patch, longer than a gust), clip 3.
"""

from __future__ import annotations

import argparse
import copy
import math
import pickle
import time
from pathlib import Path

import numpy as np
from scipy import stats

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.baselines import run_baselines
from airspeed_fdi.detectors import (
    GustIntensity,
    GustIntensityParams,
    MatchedGLRParams,
    RampGLR,
    StepGLR,
    VarianceDrop,
    VarianceDropParams,
)
from airspeed_fdi.plant import load_scenario, simulate_flight
from airspeed_fdi.synthetic import pitot_fault
from airspeed_fdi.whitening import ARWhitener, fit_ar

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1
LEVELS = {"light": "fault_free_light.toml", "moderate": "fault_free.toml"}
CAL_SEEDS = (101, 102)
EVAL_SEEDS = (201, 202)
INF = {"gamma1": 1e300, "gamma2": 1e300, "gamma3": 1e300}
ONSET_EVERY_S = 150.0
WARMUP_S = 60.0
BASELINE_WARMUP_S = 300.0
BLOCK_S = 60.0
TARGET_FA_H = 0.1
STEP_WINDOW = 100  # samples: 10 s
RAMP_WINDOW = 300  # samples: 30 s
GUST_TAU = 50.0  # samples: 5 s
FAULTS = (("step", 3.0, None), ("step", 5.0, None), ("ramp", 4.0, 0.35), ("ramp", 6.0, 0.35))
STEP_HORIZON_S = 10.0
RAMP_HORIZON_S = 60.0


# ----------------------------------------------------------------------------- flights
def fly(level: str, seed: int, duration: float) -> dict[str, np.ndarray]:
    """Telemetry of one fault-free flight (cached in /tmp by level, seed and duration)."""
    cache = Path(f"/tmp/v2_study_{level}_{seed}_{int(duration)}.pkl")
    if cache.exists():
        with cache.open("rb") as fh:
            return pickle.load(fh)
    sc = load_scenario(ROOT / "models" / "scenarios" / LEVELS[level])
    tel = simulate_flight(sc.with_overrides({"flight.seed": seed,
                                             "flight.duration_s": duration})).telemetry
    with cache.open("wb") as fh:
        pickle.dump(tel, fh)
    return tel


def diagnose(cfg: DiagnoserConfig, tel: dict, onsets: list[float]) -> tuple[dict, dict]:
    """Raw residuals and ln g of a flight, and a copy of the diagnoser at each onset."""
    d = Diagnoser(cfg.replace(**INF))
    snaps, parts, start = {}, [], 0
    for onset in [*onsets, None]:
        stop = tel["time"].size if onset is None else int(np.searchsorted(tel["time"], onset))
        parts.append(d.run({k: v[start:stop] for k, v in tel.items()}, dt=DT))
        start = stop
        if onset is not None:
            snaps[onset] = copy.deepcopy(d)
    out = {k: np.concatenate([p[k] for p in parts]) for k in ("time", "r1", "r2", "r3",
                                                             "g1", "g2", "g3")}
    for i in (1, 2, 3):
        out[f"lng{i}"] = np.log(np.maximum(out[f"g{i}"], 1.0))
    return out, snaps


# ----------------------------------------------------------------------------- detectors
def detector_bank(cal: dict) -> dict[str, tuple]:
    """name -> (residual, factory, floating) for every detector of the study."""
    bank = {}
    for i in (1, 2, 3):
        ar, sigma = cal["ar"][i], cal["sigma"][i]
        for robust in ("gauss", "huber", "cauchy"):
            p = MatchedGLRParams(window=STEP_WINDOW, sigma=sigma, ar=ar, robust=robust)
            bank[f"step_{robust}_r{i}"] = (i, lambda p=p: StepGLR(p), False)
        p = MatchedGLRParams(window=STEP_WINDOW, sigma=sigma, ar=ar, robust="huber")
        bank[f"step_huber_float_r{i}"] = (i, lambda p=p: StepGLR(p), True)
        p = MatchedGLRParams(window=RAMP_WINDOW, sigma=sigma, ar=ar, robust="huber")
        bank[f"ramp_huber_r{i}"] = (i, lambda p=p: RampGLR(p), False)
        bank[f"ramp_huber_float_r{i}"] = (i, lambda p=p: RampGLR(p), True)
    return bank


def run_bank(bank: dict, cal: dict, res: dict[int, np.ndarray],
             v_pitot: np.ndarray) -> dict[str, np.ndarray]:
    """Every detector's statistic (floating ones divided by the gust factor) on a segment."""
    white = {i: np.array([w.update(x) for w in [ARWhitener(cal["ar"][i])] for x in res[i]])
             for i in res}
    gust = GustIntensity(GustIntensityParams(tau=GUST_TAU, sigma_ref=cal["gust_ref"]))
    factor = np.empty(v_pitot.size)
    for k, v in enumerate(v_pitot):
        gust.update(v)
        factor[k] = gust.factor
    out = {"gust_factor": factor}
    for name, (i, make, floating) in bank.items():
        det = make()
        s = np.array([det.update(x) for x in white[i]])
        out[name] = s / factor if floating else s
    vd = VarianceDrop(VarianceDropParams(window=300, min_samples=50,
                                         sigma_ref=cal["gust_ref"], reference_tau=3000.0))
    out["variance_drop_pitot"] = np.array([vd.update(v) for v in v_pitot])
    return out


def calibrate(cal_runs: list[tuple[dict, dict]], settle: float) -> dict:
    """AR(2), sigma and the gust reference from the calibration flights."""
    cal: dict = {"ar": {}, "sigma": {}}
    for i in (1, 2, 3):
        r = np.concatenate([o[f"r{i}"][o["time"] > settle] for o, _ in cal_runs])
        ar = tuple(float(a) for a in fit_ar(r, 2))
        w = ARWhitener(ar)
        e = np.array([w.update(x) for x in r])
        cal["ar"][i] = ar
        cal["sigma"][i] = float(1.4826 * np.median(np.abs(e - np.median(e))))
    d = np.concatenate([np.diff(t["v_pitot"][t["time"] > settle]) for _, t in cal_runs])
    cal["gust_ref"] = float(math.sqrt(np.median(d * d) / stats.chi2.median(1)))
    return cal


# ----------------------------------------------------------------------------- scoring
def block_maxima(x: np.ndarray) -> np.ndarray:
    n = int(round(BLOCK_S / DT))
    return x[: x.size // n * n].reshape(-1, n).max(axis=1) if x.size >= n else x[:1]


def gumbel_threshold(maxima: np.ndarray, fa_h: float) -> float:
    """Threshold whose 60-s block maximum is exceeded fa_h times per hour (Gumbel tail)."""
    loc, scale = stats.gumbel_r.fit(maxima)
    return float(stats.gumbel_r.isf(fa_h * BLOCK_S / 3600.0, loc, scale))


def fault_trials(cfg: DiagnoserConfig, bank: dict, cal: dict, tel: dict, ff: dict,
                 snaps: dict) -> list[dict]:
    """Maximum of every score in each trial's detection window."""
    out = []
    t = tel["time"]
    for onset, snap in snaps.items():
        for kind, mag, rate in FAULTS:
            reach = mag / rate if kind == "ramp" else 0.0
            end = onset + reach + (RAMP_HORIZON_S if kind == "ramp" else STEP_HORIZON_S)
            if end > t[-1]:
                continue
            m = (t >= onset) & (t < end)
            seg = {k: v[m] for k, v in tel.items()}
            seg["v_pitot"] = seg["v_pitot"] + pitot_fault(seg["time"], kind, onset, mag, rate)
            o = copy.deepcopy(snap).run(seg, dt=DT)
            row = {"fault": f"{kind}{mag:g}", "onset": onset}
            for i in (1, 2, 3):
                row[f"cauchy_glrt_r{i}"] = float(np.log(np.maximum(o[f"g{i}"], 1.0)).max())
            pre = (t >= onset - WARMUP_S) & (t < onset)
            res = {i: np.concatenate([ff[f"r{i}"][pre], o[f"r{i}"]]) for i in (1, 2, 3)}
            vp = np.concatenate([tel["v_pitot"][pre], seg["v_pitot"]])
            scores = run_bank(bank, cal, res, vp)
            n_pre = int(pre.sum())
            for name, s in scores.items():
                row[name] = float(s[n_pre:].max())
            b0 = (t >= onset - BASELINE_WARMUP_S) & (t < end)
            bseg = {k: v[b0] for k, v in tel.items()}
            bseg["v_pitot"] = bseg["v_pitot"] + pitot_fault(bseg["time"], kind, onset, mag,
                                                            rate)
            base = run_baselines(bseg, DT)
            post = bseg["time"] >= onset
            for b in ("px4", "ardupilot"):
                row[b] = float(base[f"{b}_score"][post].max())
            out.append(row)
    return out


def ff_scores(bank: dict, cal: dict, tel: dict, o: dict, settle: float) -> dict:
    """Every score over a fault-free flight after the settling time."""
    m = o["time"] > settle
    res = {i: o[f"r{i}"][m] for i in (1, 2, 3)}
    scores = run_bank(bank, cal, res, tel["v_pitot"][m])
    for i in (1, 2, 3):
        scores[f"cauchy_glrt_r{i}"] = o[f"lng{i}"][m]
    base = run_baselines(tel, DT)
    for b in ("px4", "ardupilot"):
        scores[b] = base[f"{b}_score"][m]
    scores.pop("gust_factor")
    return scores


# ----------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 flight of 10 min per set")
    args = ap.parse_args(argv)
    duration = 600.0 if args.quick else 1800.0
    cal_seeds = CAL_SEEDS[:1] if args.quick else CAL_SEEDS
    eval_seeds = EVAL_SEEDS[:1] if args.quick else EVAL_SEEDS
    cfg = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")
    settle = cfg.settle_time + 3.0
    onsets = [float(x) for x in np.arange(300.0, duration - 90.0, ONSET_EVERY_S)]
    t0 = time.perf_counter()

    cal_runs = []
    for level in LEVELS:
        for seed in cal_seeds:
            tel = fly(level, seed, duration)
            cal_runs.append((diagnose(cfg, tel, [])[0], tel))
    cal = calibrate(cal_runs, settle)
    bank = detector_bank(cal)
    print(f"calibration ({time.perf_counter() - t0:.0f} s): AR {cal['ar']}, sigma "
          f"{cal['sigma']}, gust reference {cal['gust_ref']:.4f} m/s per sample")
    cal_scores = [ff_scores(bank, cal, tel, o, settle) for o, tel in cal_runs]
    names = list(cal_scores[0])
    cal_hours = sum(s[names[0]].size for s in cal_scores) * DT / 3600.0
    thr_max = {n: max(float(s[n].max()) for s in cal_scores) for n in names}
    thr_fit = {}
    for n in names:
        bm = np.concatenate([block_maxima(s[n]) for s in cal_scores])
        thr_fit[n] = gumbel_threshold(bm, TARGET_FA_H) if np.ptp(bm) > 0 else thr_max[n]

    results = {}
    for level in LEVELS:
        ff_all, trials = [], []
        for seed in eval_seeds:
            tel = fly(level, seed, duration)
            o, snaps = diagnose(cfg, tel, onsets)
            ff_all.append(ff_scores(bank, cal, tel, o, settle))
            trials += fault_trials(cfg, bank, cal, tel, o, snaps)
        hours = sum(s[names[0]].size for s in ff_all) * DT / 3600.0
        results[level] = (ff_all, trials, hours)
        print(f"{level}: {hours:.2f} held-out fault-free h, {len(trials)} fault trials "
              f"({time.perf_counter() - t0:.0f} s)")

    print(f"\nthresholds from {cal_hours:.2f} calibration h (light + moderate pooled, seeds "
          f"{list(cal_seeds)}); held-out seeds {list(eval_seeds)}, {duration:.0f} s each")
    faults = [f"{k}{m:g}" for k, m, _ in FAULTS]
    for rule, thr in (("cal max", thr_max), (f"Gumbel {TARGET_FA_H}/h", thr_fit)):
        print(f"\n== threshold = {rule} ==")
        head = f"{'detector':24s} {'thr':>9s}" + "".join(
            f" | {lv[:5]} FA/h " + " ".join(f"{f:>6s}" for f in faults) for lv in LEVELS)
        print(head)
        for n in names:
            if n == "variance_drop_pitot":
                continue
            line = f"{n:24s} {thr[n]:9.3g}"
            for level in LEVELS:
                ff_all, trials, hours = results[level]
                fa = sum(int((block_maxima(s[n]) > thr[n]).sum()) for s in ff_all) / hours
                line += f" | {fa:10.2f} "
                for f in faults:
                    rows = [r for r in trials if r["fault"] == f]
                    pd = sum(r[n] > thr[n] for r in rows) / max(len(rows), 1)
                    line += f" {pd:6.2f}"
            print(line)
    print("\n== ROC on the held-out flights: P_D at the held-out fault-free maximum "
          "(0 false alarms in the held-out hours) ==")
    for level in LEVELS:
        ff_all, trials, hours = results[level]
        print(f"-- {level} ({hours:.2f} h, {len(trials) // len(FAULTS)} onsets)")
        for n in names:
            if n == "variance_drop_pitot":
                continue
            top = max(float(s[n].max()) for s in ff_all)
            pds = []
            for f in faults:
                rows = [r for r in trials if r["fault"] == f]
                pds.append(sum(r[n] > top for r in rows) / max(len(rows), 1))
            print(f"{n:24s} max {top:9.3g}  " + " ".join(
                f"{f}={p:.2f}" for f, p in zip(faults, pds, strict=True)))
    vd = [float(s["variance_drop_pitot"].max()) for lv in LEVELS for s in results[lv][0]]
    print(f"\nvariance_drop on the pitot, fault-free held-out maximum {max(vd):.3g} nats "
          f"(calibration {thr_max['variance_drop_pitot']:.3g})")
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
