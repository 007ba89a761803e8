"""Which change detector beats today's Cauchy GLRT and the autopilot checks (docs/v2-design.md).

    .venv/bin/python examples/v2_detector_study.py            # 2 x 30-min flights per set
    .venv/bin/python examples/v2_detector_study.py --quick    # 1 x 10-min flight per set

Method (everything seeded; calibration and evaluation seeds disjoint):

1. fault-free flights of models/scenarios/fault_free_light.toml and fault_free.toml
   (moderate, patchy), calibration seeds CAL_SEEDS, evaluation seeds EVAL_SEEDS;
2. the paper-scheme Diagnoser (models/presets/paper_banshee.toml, the shipped file before
   v2) with infinite thresholds (no hold, no alarm) gives the raw residuals r1..r3 and
   today's statistics g1..g3 (ln g, nats);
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
import hashlib
import math
import pickle
import time
from pathlib import Path

import numpy as np
from scipy import stats

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.baselines import run_baselines
from airspeed_fdi.decision import (
    DIRECTIONS,
    FAULT_GPS_WIND,
    FAULT_PITOT,
    FAULT_PROPULSION,
    FAULT_UNDETERMINED,
    DecisionLogic,
    isolate_direction,
)
from airspeed_fdi.detectors import (
    GustIntensity,
    GustIntensityParams,
    MatchedGLRParams,
    RampGLR,
    StepGLR,
    VarianceDrop,
    VarianceDropParams,
    kalman_innovation_signature,
    whiten_signature,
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
VD_BLOCK = 10  # samples: the clog test works on 1-s means (gusts above the sensor noise)
FAULTS = (("step", 3.0, None), ("step", 5.0, None), ("ramp", 4.0, 0.35), ("ramp", 6.0, 0.35),
          ("gps", 5.0, None), ("prop", 0.3, None))
#: the fault code each trial should be isolated as
TRUE_CODE = {"step": FAULT_PITOT, "ramp": FAULT_PITOT, "gps": FAULT_GPS_WIND,
             "prop": FAULT_PROPULSION}
#: the v2 design: detectors whose normalised maxima are combined (any of them)
V2 = tuple(f"{kind}_huber_float_r{i}" for kind in ("step", "ramp") for i in (1, 2, 3))
STEP_HORIZON_S = 10.0
RAMP_HORIZON_S = 60.0


# ----------------------------------------------------------------------------- flights
def fly(level: str, seed: int, duration: float) -> dict[str, np.ndarray]:
    """Telemetry of one fault-free flight (cached in /tmp by level, seed, duration and a hash
    of the plant's sources and model files).

    ``gust`` (truth, not an input of any detector): |wind - mean wind| [m/s].
    """
    sources = sorted((ROOT / "airspeed_fdi" / "plant").glob("*.py")) + [
        ROOT / "models" / "banshee.toml", ROOT / "models" / "scenarios" / LEVELS[level]]
    key = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:12]
    cache = Path(f"/tmp/v2_study_{level}_{seed}_{int(duration)}_{key}.pkl")
    if cache.exists():
        with cache.open("rb") as fh:
            return pickle.load(fh)
    sc = load_scenario(ROOT / "models" / "scenarios" / LEVELS[level])
    f = simulate_flight(sc.with_overrides({"flight.seed": seed,
                                           "flight.duration_s": duration}))
    tel, tr = dict(f.telemetry), f.truth
    gn = tr["wind_speed_true"] * np.cos(tr["wind_dir_true"]) - \
        tr["wind_speed_mean"] * np.cos(tr["wind_dir_mean"])
    ge = tr["wind_speed_true"] * np.sin(tr["wind_dir_true"]) - \
        tr["wind_speed_mean"] * np.sin(tr["wind_dir_mean"])
    tel["gust"] = np.hypot(gn, ge)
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
def estimator_gains(cfg: DiagnoserConfig) -> dict[int, float]:
    """Steady gains through which a pitot step reaches R1 and R2 (stated models).

    R1: the wind EKF's airspeed innovation, a random-walk state observed with variance r,
    process noise q per sample: P = (q + sqrt(q^2 + 4 q r)) / 2, K = P / (P + r).
    R2: the thrust observer's output injection L: K = L dt.
    """
    q, r = cfg.ekf_q_wind_speed, cfg.ekf_r
    p = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r))
    return {1: p / (p + r), 2: cfg.observer_gain * DT}


def detector_bank(cal: dict, cfg: DiagnoserConfig) -> dict[str, tuple]:
    """name -> (residual, factory, floating) for every detector of the study."""
    bank = {}
    gains = estimator_gains(cfg)
    for i in (1, 2, 3):
        ar, sigma = cal["ar"][i], cal["sigma"][i]
        for robust in ("gauss", "huber", "cauchy"):
            p = MatchedGLRParams(window=STEP_WINDOW, sigma=sigma, ar=ar, robust=robust)
            bank[f"step_{robust}_r{i}"] = (i, lambda p=p: StepGLR(p), False)
        p = MatchedGLRParams(window=STEP_WINDOW, sigma=sigma, ar=ar, robust="huber")
        bank[f"step_huber_float_r{i}"] = (i, lambda p=p: StepGLR(p), True)
        if i in gains:  # the step as the estimator lets it through, then whitened
            sig = whiten_signature(kalman_innovation_signature(gains[i], STEP_WINDOW), ar)
            p = MatchedGLRParams(window=STEP_WINDOW, sigma=sigma, ar=ar, robust="huber",
                                 signature=tuple(sig))
            bank[f"step_huber_kf_float_r{i}"] = (i, lambda p=p: StepGLR(p), True)
        p = MatchedGLRParams(window=RAMP_WINDOW, sigma=sigma, ar=ar, robust="huber")
        bank[f"ramp_huber_r{i}"] = (i, lambda p=p: RampGLR(p), False)
        bank[f"ramp_huber_float_r{i}"] = (i, lambda p=p: RampGLR(p), True)
    return bank


def run_bank(bank: dict, cal: dict, res: dict[int, np.ndarray], v_pitot: np.ndarray,
             v_gps: np.ndarray) -> dict[str, np.ndarray]:
    """Every detector's statistic (floating ones divided by the gust factor) on a segment.

    ``size.<name>``: the fault size now [m/s] estimated by each V2 detector (isolation).
    """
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
        if name in V2:  # keep the size [m/s] now: b (step), rate (onset + 1) (ramp)
            s, size = np.empty(white[i].size), np.empty(white[i].size)
            for k, x in enumerate(white[i]):
                s[k] = det.update(x)
                size[k] = det.estimate * (det.onset + 1 if name.startswith("ramp") else 1)
            out[f"size.{name}"] = size
        else:
            s = np.array([det.update(x) for x in white[i]])
        out[name] = s / factor if floating else s
    out["variance_drop_pitot"] = run_variance_drop(cal, v_pitot, v_gps)
    return out


def run_variance_drop(cal: dict, v_pitot: np.ndarray, v_gps: np.ndarray) -> np.ndarray:
    """Clog detector on the pitot against the GPS ground speed over the same window:
    1-s means (VD_BLOCK samples), first differences, windows 10 s to 2 min, the fault-free
    std ratio g = cal["vd_gain"] (VarianceDrop with reference = "external")."""
    det = VarianceDrop(VarianceDropParams(
        window=120, min_samples=10, block=VD_BLOCK, reference="external",
        reference_gain=cal["vd_gain"]))
    out = np.empty(v_pitot.size)
    for k, (xp, xg) in enumerate(zip(v_pitot, v_gps, strict=True)):
        det.set_reference(xg)
        out[k] = det.update(xp)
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
    spread = {}
    for name in ("v_pitot", "v_gps"):
        dm = []
        for _, t in cal_runs:
            v = t[name][t["time"] > settle]
            dm.append(np.diff(v[: v.size // VD_BLOCK * VD_BLOCK].reshape(-1, VD_BLOCK).mean(1)))
        spread[name] = float(np.median(np.abs(np.concatenate(dm))))
    cal["vd_gain"] = spread["v_pitot"] / spread["v_gps"]
    return cal


# ----------------------------------------------------------------------------- scoring
def block_maxima(x: np.ndarray) -> np.ndarray:
    """Maxima of ``x`` over consecutive BLOCK_S blocks (the last partial block dropped)."""
    n = int(round(BLOCK_S / DT))
    return x[: x.size // n * n].reshape(-1, n).max(axis=1) if x.size >= n else x[:1]


def gumbel_threshold(maxima: np.ndarray, fa_h: float) -> float:
    """Threshold whose 60-s block maximum is exceeded fa_h times per hour (Gumbel tail)."""
    loc, scale = stats.gumbel_r.fit(maxima)
    return float(stats.gumbel_r.isf(fa_h * BLOCK_S / 3600.0, loc, scale))


def combined(scores: dict, thr: dict) -> np.ndarray:
    """The v2 alarm score: the largest normalised statistic of the V2 detectors."""
    return np.max(np.vstack([scores[n] / thr[n] for n in V2]), axis=0)


def isolation_vector(scores: dict, thr: dict, k: int) -> tuple[float, float, float]:
    """Fault size [m/s] on R1..R3 at sample k, each from its step or ramp GLR (the one
    closer to its threshold): the vector matched with the Table II directions."""
    out = []
    for i in (1, 2, 3):
        step, ramp = f"step_huber_float_r{i}", f"ramp_huber_float_r{i}"
        best = step if scores[step][k] / thr[step] >= scores[ramp][k] / thr[ramp] else ramp
        out.append(float(scores[f"size.{best}"][k]))
    return out[0], out[1], out[2]


def signature_rays(cfg: DiagnoserConfig) -> list[tuple[int, np.ndarray]]:
    """Fault directions in (R1, R2, R3) including what the estimators absorb.

    R2 = R1 + R3 for every additive fault (R1 = v_pitot - v_gps2air, R2 = v_pitot - v_thrust,
    R3 = v_gps2air - v_thrust), so all directions lie in one plane.  Table II with signs gives
    pitot (1, 1, 0), GPS/wind (-1, 0, 1), thrust model (0, -1, -1) for faults the estimators
    have not absorbed.  A pitot *ramp* of rate rho is followed by both estimators with a
    steady lag rho / K_i (random-walk filter with gain K_i, :func:`estimator_gains`), so it
    appears along (1/K1, 1/K2, 1/K2 - 1/K1): a second pitot ray, from the gains alone.
    """
    k = estimator_gains(cfg)
    rays = [(code, np.asarray(d, float)) for code, d in DIRECTIONS.items()]
    rays.append((FAULT_PITOT, np.array([1 / k[1], 1 / k[2], 1 / k[2] - 1 / k[1]])))
    return [(code, d / np.linalg.norm(d)) for code, d in rays]


def isolate_rays(vec: tuple[float, float, float], rays: list, min_cos: float = 0.9) -> int:
    """Code of the ray with the largest |cos| to ``vec`` (undetermined below min_cos)."""
    v = np.asarray(vec, float)
    nv = float(np.linalg.norm(v))
    if not nv > 0.0:
        return FAULT_UNDETERMINED
    cos = [(abs(float(v @ d)) / nv, code) for code, d in rays]
    best = max(cos)
    return best[1] if best[0] >= min_cos else FAULT_UNDETERMINED


def inject(seg: dict, kind: str, onset: float, mag: float, rate: float | None) -> dict:
    """Open-loop fault on a telemetry segment (copied).

    step/ramp: (45)/(46) on v_pitot; gps: a bias of ``mag`` m/s on the GPS ground speed;
    prop: a thrust loss of the fraction ``mag``, seen by the thrust model as the shaft
    speed the autopilot needs for the same thrust, n / sqrt(1 - mag) (thrust ~ n^2 at the
    trimmed advance ratio; an approximation of the closed loop's steady state).
    """
    seg = dict(seg)
    on = seg["time"] >= onset
    if kind in ("step", "ramp"):
        seg["v_pitot"] = seg["v_pitot"] + pitot_fault(seg["time"], kind, onset, mag, rate)
    elif kind == "gps":
        seg["v_gps"] = seg["v_gps"] + np.where(on, mag, 0.0)
    else:
        seg["n_prop"] = seg["n_prop"] * np.where(on, 1.0 / math.sqrt(1.0 - mag), 1.0)
    return seg


def first_cross(t: np.ndarray, x: np.ndarray, level: float) -> float | None:
    """Time of the first sample with x > level, None when never."""
    above = x > level
    return float(t[int(np.argmax(above))]) if above.any() else None


def fault_trials(cfg: DiagnoserConfig, bank: dict, cal: dict, tel: dict, ff: dict,
                 snaps: dict, thr: dict) -> list[dict]:
    """Per trial: every score's maximum in the detection window, delays and fault codes."""
    out = []
    t = tel["time"]
    for onset, snap in snaps.items():
        for kind, mag, rate in FAULTS:
            reach = mag / rate if kind == "ramp" else 0.0
            horizon = {"step": STEP_HORIZON_S, "ramp": RAMP_HORIZON_S}.get(kind, 30.0)
            end = onset + reach + horizon
            if end > t[-1]:
                continue
            m = (t >= onset) & (t < end)
            seg = inject({k: v[m] for k, v in tel.items()}, kind, onset, mag, rate)
            o = copy.deepcopy(snap).run(seg, dt=DT)
            row = {"fault": f"{kind}{mag:g}", "kind": kind, "onset": onset}
            for i in (1, 2, 3):
                row[f"cauchy_glrt_r{i}"] = float(np.log(np.maximum(o[f"g{i}"], 1.0)).max())
            shipped = copy.deepcopy(snap)  # today's operating point from the same state
            shipped.config = cfg
            shipped.logic = DecisionLogic(
                gammas=(cfg.gamma1, cfg.gamma2, cfg.gamma3), hold_fraction=cfg.hold_fraction,
                alarm_rule=cfg.alarm_rule, r_axis=cfg.r4_r_axis, rdot_axis=cfg.r4_rdot_axis,
                confirm_time=cfg.reset_confirm_time, isolation=cfg.isolation,
                isolation_time=cfg.isolation_time)
            os_ = shipped.run(seg, dt=DT)
            j = int(np.argmax(os_["alarm"]))
            row["shipped_delay"] = float(seg["time"][j] - onset) if os_["alarm"].any() else None
            row["shipped_code"] = int(os_["fault_code"][j]) if os_["alarm"].any() else 0
            pre = (t >= onset - WARMUP_S) & (t < onset)
            res = {i: np.concatenate([ff[f"r{i}"][pre], o[f"r{i}"]]) for i in (1, 2, 3)}
            vp = np.concatenate([tel["v_pitot"][pre], seg["v_pitot"]])
            vg = np.concatenate([tel["v_gps"][pre], seg["v_gps"]])
            scores = run_bank(bank, cal, res, vp, vg)
            n_pre = int(pre.sum())
            for name, s in scores.items():
                row[name] = float(s[n_pre:].max())
            comb = combined(scores, thr)[n_pre:]
            row["v2"] = float(comb.max())
            tc = first_cross(seg["time"], comb, 1.0)
            row["v2_delay"] = None if tc is None else tc - onset
            row["v2_code"] = 0
            if tc is not None:
                k = n_pre + int(np.argmax(comb > 1.0))
                row["v2_vec"] = isolation_vector(scores, thr, k)
                row["v2_table_code"] = isolate_direction(row["v2_vec"])
                row["v2_code"] = isolate_rays(row["v2_vec"], signature_rays(cfg))
            b0 = (t >= onset - BASELINE_WARMUP_S) & (t < end)
            bseg = inject({k: v[b0] for k, v in tel.items()}, kind, onset, mag, rate)
            base = run_baselines(bseg, DT)
            post = bseg["time"] >= onset
            for b in ("px4", "ardupilot"):
                row[b] = float(base[f"{b}_score"][post].max())
            out.append(row)
    return out


def ff_scores(bank: dict, cal: dict, tel: dict, o: dict, settle: float) -> dict:
    """Every score over a fault-free flight after the settling time (and the truth gust)."""
    m = o["time"] > settle
    res = {i: o[f"r{i}"][m] for i in (1, 2, 3)}
    scores = run_bank(bank, cal, res, tel["v_pitot"][m], tel["v_gps"][m])
    for i in (1, 2, 3):
        scores[f"cauchy_glrt_r{i}"] = o[f"lng{i}"][m]
    base = run_baselines(tel, DT)
    for b in ("px4", "ardupilot"):
        scores[b] = base[f"{b}_score"][m]
    for k in [k for k in scores if k.startswith("size.")]:
        scores.pop(k)
    scores["gust_truth"] = tel["gust"][m]
    return scores


def clog_study(cfg: DiagnoserConfig, cal: dict, thr: float, seeds: tuple[int, ...],
               duration: float) -> None:
    """Closed-loop clog (models/scenarios/pitot_clog.toml): variance drop on the pitot."""
    sc = load_scenario(ROOT / "models" / "scenarios" / "pitot_clog.toml")
    for level in LEVELS:
        for seed in seeds:
            f = simulate_flight(sc.with_overrides({
                "flight.seed": seed, "flight.duration_s": duration,
                "wind.turbulence": level}))
            tel = f.telemetry
            onset = sc.fault.onset_s
            m = tel["time"] > cfg.settle_time + 3.0
            stat = run_variance_drop(cal, tel["v_pitot"][m], tel["v_gps"][m])
            t = tel["time"][m]
            pre = stat[t < onset].max()
            tc = first_cross(t[t >= onset], stat[t >= onset], thr)
            loc = f.loss_of_control_time
            print(f"clog {level:8s} seed {seed}: fault-free part max {pre:.3g}, detected "
                  f"{'never' if tc is None else f'{tc - onset:.1f} s after onset'}, loss of "
                  f"control {'none' if loc is None else f'{loc - onset:.0f} s after onset'}")


# ----------------------------------------------------------------------------- main
#: MIL-HDBK-1797 sigma_u at 300 m (W20 = 15 / 30 kt for light / moderate: 0.1 W20, the
#: low-altitude ratio sigma_u / sigma_w = 1 at 1000 ft) [m/s]
SIGMA_U = {"light": 0.77, "moderate": 1.54}
DETECTOR_COLUMNS = ("gust_factor", "gust_truth")


def fa_per_hour(scores: list[dict], name: str, thr: float, level: str,
                where: str = "all") -> tuple[int, float]:
    """(false alarms, hours) on 60-s blocks; ``where``: all, patch or outside patches.

    A block is in a patch when its RMS horizontal gust (truth) exceeds 2 sqrt(2) SIGMA_U,
    twice the RMS of the level's nominal MIL-HDBK-1797 gust.
    """
    n_fa, n_blocks = 0, 0
    for s in scores:
        bm = block_maxima(s[name])
        n = int(round(BLOCK_S / DT))
        g = s["gust_truth"][: bm.size * n].reshape(-1, n)
        patch = np.sqrt(np.mean(g * g, axis=1)) > 2.0 * math.sqrt(2.0) * SIGMA_U[level]
        sel = {"all": np.ones(bm.size, bool), "patch": patch, "outside": ~patch}[where]
        n_fa += int((bm[sel] > thr).sum())
        n_blocks += int(sel.sum())
    return n_fa, n_blocks * BLOCK_S / 3600.0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 flight of 10 min per set")
    ap.add_argument("--clog", action="store_true",
                    help="calibrate, then only the closed-loop clog flights")
    ap.add_argument("--flights", type=int, default=len(EVAL_SEEDS),
                    help="flights per set (calibration and evaluation, per level)")
    args = ap.parse_args(argv)
    duration = 600.0 if args.quick else 1800.0
    n = 1 if args.quick else args.flights
    cal_seeds = tuple(CAL_SEEDS[0] + k for k in range(n))
    eval_seeds = tuple(EVAL_SEEDS[0] + k for k in range(n))
    cfg = DiagnoserConfig.from_toml(ROOT / "models" / "presets" / "paper_banshee.toml")
    settle = cfg.settle_time + 3.0
    onsets = [float(x) for x in np.arange(300.0, duration - 90.0, ONSET_EVERY_S)]
    t0 = time.perf_counter()

    cal_runs = []
    for level in LEVELS:
        for seed in cal_seeds:
            tel = fly(level, seed, duration)
            cal_runs.append((diagnose(cfg, tel, [])[0], tel))
    cal = calibrate(cal_runs, settle)
    bank = detector_bank(cal, cfg)
    print(f"calibration ({time.perf_counter() - t0:.0f} s): AR {cal['ar']}, sigma "
          f"{cal['sigma']}, gust reference {cal['gust_ref']:.4f} m/s per sample, 1-s mean "
          f"differences pitot / GPS {cal['vd_gain']:.3f}, estimator "
          f"gains {estimator_gains(cfg)}")
    cal_scores = [ff_scores(bank, cal, tel, o, settle) for o, tel in cal_runs]
    names = [k for k in cal_scores[0] if k not in DETECTOR_COLUMNS]
    cal_hours = sum(s[names[0]].size for s in cal_scores) * DT / 3600.0
    thr_max = {k: max(float(s[k].max()) for s in cal_scores) for k in names}
    thr_fit = {}
    for k in names:
        bm = np.concatenate([block_maxima(s[k]) for s in cal_scores])
        thr_fit[k] = gumbel_threshold(bm, TARGET_FA_H) if np.ptp(bm) > 0 else thr_max[k]
    if args.clog:
        clog_study(cfg, cal, thr_max["variance_drop_pitot"], eval_seeds, 1500.0)
        return
    for s in cal_scores:
        s["v2"] = combined(s, thr_max)
    thr_max["v2"] = thr_fit["v2"] = 1.0
    names.append("v2")

    results = {}
    for level in LEVELS:
        ff_all, trials, shipped_fa = [], [], 0
        for seed in eval_seeds:
            tel = fly(level, seed, duration)
            o, snaps = diagnose(cfg, tel, onsets)
            s = ff_scores(bank, cal, tel, o, settle)
            s["v2"] = combined(s, thr_max)
            ff_all.append(s)
            trials += fault_trials(cfg, bank, cal, tel, o, snaps, thr_max)
            shipped = Diagnoser(cfg).run(tel, dt=DT)
            shipped_fa += int(np.sum(np.diff(shipped["alarm"].astype(int)) == 1))
        hours = sum(s[names[0]].size for s in ff_all) * DT / 3600.0
        gmax = [float(s["gust_truth"].max()) for s in ff_all]
        results[level] = (ff_all, trials, hours)
        print(f"{level}: {hours:.2f} held-out fault-free h, {len(trials)} fault trials, "
              f"largest gust per flight {np.round(gmax, 1).tolist()} m/s, today's shipped "
              f"diagnoser {shipped_fa} false alarms ({time.perf_counter() - t0:.0f} s)")

    print(f"\nthresholds from {cal_hours:.2f} calibration h (light + moderate pooled, seeds "
          f"{list(cal_seeds)}); held-out seeds {list(eval_seeds)}, {duration:.0f} s each")
    faults = [f"{k}{m:g}" for k, m, _ in FAULTS]
    for rule, thr in (("calibration maximum", thr_max), (f"Gumbel {TARGET_FA_H}/h", thr_fit)):
        print(f"\n== threshold = {rule}: held-out FA/h (all / outside patches / in patches), "
              f"P_D per fault ==")
        print(f"{'detector':24s} {'thr':>8s}" + "".join(
            f" | {lv[:5]:5s} FA/h all/out/in  " + " ".join(f"{f:>6s}" for f in faults)
            for lv in LEVELS))
        for k in names:
            if k == "variance_drop_pitot" or (rule != "calibration maximum" and k == "v2"):
                continue
            line = f"{k:24s} {thr[k]:8.3g}"
            for level in LEVELS:
                ff_all, trials, hours = results[level]
                fas = [fa_per_hour(ff_all, k, thr[k], level, w) for w in
                       ("all", "outside", "patch")]
                line += " | " + "/".join(f"{a / h:.2f}" if h > 0 else "-" for a, h in fas)
                line += "  " + " ".join(
                    f"{np.mean([r[k] > thr[k] for r in trials if r['fault'] == f]):6.2f}"
                    for f in faults)
            print(line)
    print("\n== ROC point on the held-out flights: P_D at the held-out fault-free maximum "
          "(no false alarm in the held-out hours) ==")
    for level in LEVELS:
        ff_all, trials, hours = results[level]
        print(f"-- {level} ({hours:.2f} h, {len(trials) // len(FAULTS)} onsets)")
        for k in names:
            if k == "variance_drop_pitot":
                continue
            top = max(float(s[k].max()) for s in ff_all)
            pds = [np.mean([r[k] > top for r in trials if r["fault"] == f]) for f in faults]
            print(f"{k:24s} max {top:9.3g}  " + " ".join(
                f"{f}={p:.2f}" for f, p in zip(faults, pds, strict=True)))
    print("\n== operating points: v2 (calibration-maximum thresholds, any of "
          f"{', '.join(V2)}) and today's shipped diagnoser ==")
    for level in LEVELS:
        _, trials, _ = results[level]
        for f in faults:
            rows = [r for r in trials if r["fault"] == f]
            for who in ("v2", "shipped"):
                hit = [r for r in rows if r[f"{who}_delay"] is not None]
                iso = sum(r[f"{who}_code"] == TRUE_CODE[r["kind"]] for r in hit)
                dl = [r[f"{who}_delay"] for r in hit]
                extra = ""
                if who == "v2":
                    iso0 = sum(r["v2_table_code"] == TRUE_CODE[r["kind"]] for r in hit)
                    extra = f" (Table II rays only: {iso0}/{len(hit)})"
                p95 = np.percentile(dl, 95) if dl else math.nan
                print(f"{level:8s} {f:7s} {who:8s} P_D {len(hit)}/{len(rows)}  isolated "
                      f"{iso}/{len(hit)}{extra}  delay median "
                      f"{np.median(dl) if dl else math.nan:.1f} s, p95 {p95:.1f} s")
    print("\n== v2 isolation vectors (R1, R2, R3) [m/s] at the alarm, median over trials ==")
    for level in LEVELS:
        for f in faults:
            vecs = [r["v2_vec"] for r in results[level][1] if r["fault"] == f and "v2_vec" in r]
            if vecs:
                print(f"{level:8s} {f:7s} {np.round(np.median(vecs, axis=0), 2).tolist()}")
    print("\n== the autopilot checks at their own trip level (score >= 1) ==")
    for level in LEVELS:
        ff_all, trials, hours = results[level]
        for b in ("px4", "ardupilot"):
            fa = sum(int(np.sum(np.diff((s[b] >= 1.0).astype(int)) == 1)) for s in ff_all)
            pds = [np.mean([r[b] >= 1.0 for r in trials if r["fault"] == f]) for f in faults]
            print(f"{level:8s} {b:9s} FA/h {fa / hours:.2f}  " + " ".join(
                f"{f}={p:.2f}" for f, p in zip(faults, pds, strict=True)))
    vd = [float(s["variance_drop_pitot"].max()) for lv in LEVELS for s in results[lv][0]]
    print(f"\nvariance_drop on the pitot, fault-free held-out maximum {max(vd):.3g} nats "
          f"(calibration {thr_max['variance_drop_pitot']:.3g})")
    clog_study(cfg, cal, thr_max["variance_drop_pitot"], eval_seeds, 1500.0)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
