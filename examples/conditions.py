"""Gust distribution of each turbulence level of the simulator, beside MIL-HDBK-1797.

For calm, light, moderate and severe as the scenarios define them (fault_free_calm.toml,
fault_free_light.toml, fault_free.toml, fault_free_severe.toml: all with the patch envelope
exp(lambda z - lambda^2), lambda 0.8, 2 km) and for the same levels without patches
(stationary Gaussian Dryden, as the standard specifies it), this prints per level:

* rms of u_g, v_g, w_g against the nominal sigma of MIL-HDBK-1797 at the flight's altitude;
* the largest |u_g| per flight hour and the largest change of the turbulence vector
  |(u_g, v_g, w_g)(t) - (u_g, v_g, w_g)(t - tau)| over tau = 1 s and 10 s per hour (median and
  range over the hours);
* P(|u_g| > k sigma_u), k = 3, 4, 5 (Gaussian: 2.7e-3, 6.3e-5, 5.7e-7);
* time inside patches (envelope > 2), patches per hour and their durations (runs of the
  per-sample truth ``in_patch``, gaps under 2 s merged), and the time at or above the
  intensity of the next level up (envelope > sigma_next / sigma_level), also as one-minute
  rms of u_g above the next level's sigma_u;

and, from whole simulated flights (the aircraft's own truth, mean wind included), the
largest change of the horizontal wind speed ``wind_speed_true`` over 1 s and 10 s per hour.

The turbulence statistics use the flights' own turbulence generator (the
``Turbulence`` of :class:`~airspeed_fdi.plant.flight.AircraftSim`, seeded per flight as the
flight is, drawn in the flight's blocks, sampled at the telemetry instants): the same numbers
as the ``turbulence_*`` truth of simulated flights, without flying them.

    python examples/conditions.py            # 200 h per level (generator), 20 h flights
    python examples/conditions.py --quick    # 4 h per level, 1 h of flights
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight
from airspeed_fdi.plant.conditions import (
    PATCH_ENVELOPE,
    envelope_exceedance,
    patch_durations,
    patch_intervals,
    patch_masks,
)
from airspeed_fdi.plant.flight import BLOCK_SAMPLES, AircraftSim
from airspeed_fdi.plant.wind import FT, KT, dryden_scales

LEVELS = {"calm": "fault_free_calm", "light": "fault_free_light", "moderate": "fault_free",
          "severe": "fault_free_severe"}
NEXT_UP = {"calm": "light", "light": "moderate", "moderate": "severe", "severe": None}
NEXT_DOWN = {"calm": None, "light": "calm", "moderate": "light", "severe": "moderate"}
#: MIL-HDBK-1797 / MIL-F-8785C low-altitude intensities: W20 [kt], sigma_w = 0.1 W20, and the
#: probability of exceedance the severity names stand for (the high-altitude exceedance curves)
MIL_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
MIL_POE = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}
#: MIL-F-8785C Fig. 10 (= MIL-HDBK-1797 medium/high-altitude model): rms intensity [ft/s] at
#: the curves' lowest altitude, 500 ft, for each probability of exceedance (fraction of flight
#: time the intensity sigma is exceeded)
MIL_POE_CURVE_500FT = {2e-1: 3.2, 1e-1: 4.2, 1e-2: 6.6, 1e-3: 8.6, 1e-4: 11.8, 1e-5: 15.6,
                       1e-6: 18.7}
MERGE_GAP_S = 2.0
SETTLE_S = 300.0  #: residual statistics after the estimators settled
GUARD_S = 10.0  #: "outside patches" = more than this from any patch sample
SEED0 = 700_000  #: first seed of the measured hours (disjoint from the scenarios' seeds)


def turbulence_hour(scenario, seed: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    """((3, n) u_g, v_g, w_g and (n,) envelope at the telemetry instants of an hour,
    sample time, nominal sigma_u) from the flight's own generator for ``seed``."""
    sc = scenario.with_overrides({"seed": seed, "duration_s": 3600.0})
    sim = AircraftSim.__new__(AircraftSim)
    sim._init_models(sc)
    n = int(round(3600.0 / sim.sample_time)) + 1
    blocks = [sim.turbulence.block_with_envelope(BLOCK_SAMPLES * sim.nsub)
              for _ in range(-(-n // BLOCK_SAMPLES))]
    u, v, w, env = (np.concatenate(x) for x in zip(*blocks, strict=True))
    idx = np.maximum(np.arange(n) * sim.nsub - 1, 0)  # as the flight's truth samples them
    return np.stack([u[idx], v[idx], w[idx]]), env[idx], sim.sample_time, \
        sim.turbulence.sigmas[0]


def max_change(x: np.ndarray, lag: int) -> float:
    """Largest |x(t) - x(t - lag)| (Euclidean over the rows of a 2-D ``x``)."""
    d = x[..., lag:] - x[..., :-lag]
    return float(np.max(np.sqrt(np.sum(d * d, axis=0)) if d.ndim == 2 else np.abs(d)))


def running_rms(x: np.ndarray, n: int) -> np.ndarray:
    """rms of ``x`` over consecutive non-overlapping windows of ``n`` samples."""
    m = x[:len(x) // n * n].reshape(-1, n)
    return np.sqrt(np.mean(m * m, axis=1))


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of true entries."""
    best = cur = 0
    for v in mask:
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best


def measure_level(name: str, hours: int, patches: bool, sigma_next: float | None,
                  sigma_below: float | None) -> dict:
    """Turbulence statistics of one level over ``hours`` seeded hours."""
    sc = load_scenario(SCENARIOS_DIR / f"{LEVELS[name]}.toml")
    if not patches:
        sc = sc.with_overrides({"wind.turbulence_intermittency": 0.0})
    per_hour = {"max_u": [], "dv_1s": [], "dv_10s": [], "patches": []}
    sums = np.zeros(3)
    count = 0
    exceed = np.zeros(3)
    inside = above_next = below = 0
    poe_hits = np.zeros(len(MIL_POE_CURVE_500FT))
    poe_sigma = np.array(list(MIL_POE_CURVE_500FT.values())) * FT
    minutes_above = minutes = 0
    longest_above_min = 0
    durations: list[float] = []
    for h in range(hours):
        x, env, ts, sigma_u = turbulence_hour(sc, SEED0 + h)
        per_hour["max_u"].append(float(np.max(np.abs(x[0]))))
        per_hour["dv_1s"].append(max_change(x, int(round(1.0 / ts))))
        per_hour["dv_10s"].append(max_change(x, int(round(10.0 / ts))))
        sums += np.sum(x * x, axis=1)
        count += x.shape[1]
        exceed += [np.count_nonzero(np.abs(x[0]) > k * sigma_u) for k in (3, 4, 5)]
        in_patch = env > PATCH_ENVELOPE
        poe_hits += [np.count_nonzero(env * sigma_u > s) for s in poe_sigma]
        inside += int(np.count_nonzero(in_patch))
        t = np.arange(env.size) * ts
        ivs = patch_intervals(t, in_patch, MERGE_GAP_S)
        per_hour["patches"].append(len(ivs))
        durations += patch_durations(ivs, ts).tolist()
        if sigma_below is not None:
            below += int(np.count_nonzero(env * sigma_u < sigma_below))
        if sigma_next is not None:
            above_next += int(np.count_nonzero(env * sigma_u > sigma_next))
            rms_min = running_rms(x[0], int(round(60.0 / ts)))
            minutes += rms_min.size
            minutes_above += int(np.count_nonzero(rms_min > sigma_next))
            longest_above_min = max(longest_above_min, longest_run(rms_min > sigma_next))
    rms = np.sqrt(sums / count)
    lam = sc.wind.turbulence_intermittency
    dur = np.array(durations) if durations else np.zeros(1)

    def spread(v: list[float]) -> dict:
        a = np.array(v, dtype=float)
        return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}

    return {
        "level": name, "patches": patches, "hours": hours, "sigma_u_nominal": sigma_u,
        "rms_u": rms[0], "rms_v": rms[1], "rms_w": rms[2],
        "max_abs_u_per_hour": spread(per_hour["max_u"]),
        "max_change_1s_per_hour": spread(per_hour["dv_1s"]),
        "max_change_10s_per_hour": spread(per_hour["dv_10s"]),
        "p_exceed_3_4_5_sigma": (exceed / count).tolist(),
        "fraction_in_patch": inside / count,
        "fraction_intensity_above_mil_poe_curve": dict(zip(
            [f"{p:.0e}" for p in MIL_POE_CURVE_500FT], (poe_hits / count).tolist(),
            strict=True)),
        "fraction_intensity_above_mil_poe_curve_exact": {
            f"{p:.0e}": envelope_exceedance(s * FT / sigma_u, lam)
            for p, s in MIL_POE_CURVE_500FT.items()},
        "patches_per_hour": float(np.mean(per_hour["patches"])),
        "patch_duration_s": {"median": float(np.median(dur)),
                             "time_weighted_median": _weighted_median(dur),
                             "p90": float(np.percentile(dur, 90)), "max": float(dur.max()),
                             "count": len(durations)},
        "fraction_above_next_level": (above_next / count) if sigma_next else None,
        "fraction_below_level_below": (below / count) if sigma_below else None,
        "minutes_rms_above_next_level": (minutes_above / minutes) if sigma_next else None,
        "longest_stretch_above_next_level_min": longest_above_min if sigma_next else None,
    }


def _weighted_median(d: np.ndarray) -> float:
    """Duration such that half of the time inside patches is in patches at least this long."""
    d = np.sort(d)
    c = np.cumsum(d)
    return float(d[np.searchsorted(c, 0.5 * c[-1])]) if c[-1] > 0 else 0.0


def flight_wind_changes(name: str, hours: int) -> dict:
    """Largest change of the true horizontal wind speed over 1 s / 10 s per flight hour, and
    the share of samples inside patches, from simulated flights (seeds SEED0 + h)."""
    sc = load_scenario(SCENARIOS_DIR / f"{LEVELS[name]}.toml")
    d1, d10, max_ws, lost = [], [], [], []
    res = {"inside": [[], []], "outside": [[], []]}
    h0 = dataclasses.replace(DiagnoserConfig(), gamma1=1e300, gamma2=1e300, gamma3=1e300)
    for h in range(hours):
        f = simulate_flight(sc.with_overrides({"seed": SEED0 + h, "duration_s": 3600.0}))
        out = Diagnoser(h0).run(f.telemetry, dt=sc.flight.sample_time_s)
        masks = patch_masks(f.truth, guard_s=GUARD_S)
        settled = f.truth["time"] >= SETTLE_S
        for part, m in (("inside", masks.inside), ("outside", masks.outside)):
            for i, key in enumerate(("r1", "r2")):
                res[part][i].append(np.abs(np.asarray(out[key])[m & settled]))
        if f.loss_of_control_reason is not None:
            lost.append(f"seed {SEED0 + h}: {f.loss_of_control_reason} at "
                        f"{f.loss_of_control_time:.0f} s")
        ws = f.truth["wind_speed_true"]
        ts = float(f.truth["time"][1] - f.truth["time"][0])
        d1.append(max_change(ws, int(round(1.0 / ts))))
        d10.append(max_change(ws, int(round(10.0 / ts))))
        max_ws.append(float(ws.max()))
    residuals = {}
    for part, (r1, r2) in res.items():
        a1, a2 = np.concatenate(r1), np.concatenate(r2)
        residuals[part] = {"samples": int(a1.size), **{
            f"{k}_{q}": (float(np.percentile(a, q)) if a.size else math.nan)
            for k, a in (("abs_r1", a1), ("abs_r2", a2)) for q in (50, 99, 99.9)}}
    return {"level": name, "hours": hours, "residuals": residuals, "loss_of_control": lost,
            "max_dws_1s": [float(np.median(d1)), float(np.max(d1))],
            "max_dws_10s": [float(np.median(d10)), float(np.max(d10))],
            "max_wind_speed": [float(np.median(max_ws)), float(np.max(max_ws))]}


def mil_reference(altitude_m: float) -> dict:
    """The standard's low-altitude intensities at ``altitude_m`` (sigma_u, sigma_w [m/s])."""
    out = {}
    for level, w20 in MIL_W20_KT.items():
        su, _, sw, lu, _, lw = dryden_scales(level, altitude_m)
        out[level] = {"W20_kt": w20, "sigma_w": 0.1 * w20 * KT, "sigma_u": su,
                      "sigma_w_model": sw, "L_u_m": lu, "L_w_m": lw,
                      "poe": MIL_POE[level]}
    h_ft = altitude_m / FT
    out["altitude_ft"] = h_ft
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 h per level, 1 h of flights")
    ap.add_argument("--hours", type=int, default=200, help="generator hours per level")
    ap.add_argument("--flight-hours", type=int, default=20, help="flown hours per level")
    ap.add_argument("--json", type=Path, default=Path("examples/output/conditions.json"))
    args = ap.parse_args()
    hours, fhours = (4, 1) if args.quick else (args.hours, args.flight_hours)
    t0 = time.time()
    mil = mil_reference(load_scenario(SCENARIOS_DIR / "fault_free.toml").autopilot.altitude_cmd)
    sig = {lv: dryden_scales(lv if lv != "calm" else "light", 300.0)[0] for lv in LEVELS}
    sig["calm"] *= 0.25
    results = []
    for name in LEVELS:
        nxt = NEXT_UP[name]
        for patches in (True, False):
            low = NEXT_DOWN[name]
            results.append(measure_level(name, hours, patches, sig[nxt] if nxt else None,
                                         sig[low] if low else None))
    flights = [flight_wind_changes(name, fhours) for name in LEVELS] if fhours > 0 else []
    print(f"MIL-HDBK-1797 low altitude at {mil['altitude_ft']:.0f} ft:")
    for lv in MIL_W20_KT:
        m = mil[lv]
        print(f"  {lv:8s} W20 {m['W20_kt']:.0f} kt  sigma_w {m['sigma_w']:.2f} m/s  sigma_u "
              f"{m['sigma_u']:.2f} m/s  L_u {m['L_u_m']:.0f} m  PoE {m['poe']:.0e}")
    print(f"\n{hours} h per level (generator), seeds {SEED0}..{SEED0 + hours - 1}")
    print("| level | patches | sigma_u nominal | rms u/v/w | max abs u_g per h (median, range) "
          "| max dV 1 s per h | max dV 10 s per h | P(abs u > 3/4/5 sigma) | in patch "
          "| patches/h, duration median/time-weighted median/p90/max "
          "| >= next level up (time, minutes rms, longest) | < level below (time) |")
    print("|" + "---|" * 12)
    for r in results:
        mu, d1, d10 = (r["max_abs_u_per_hour"], r["max_change_1s_per_hour"],
                       r["max_change_10s_per_hour"])
        pe = r["p_exceed_3_4_5_sigma"]
        pd = r["patch_duration_s"]
        nxt = ("-" if r["fraction_above_next_level"] is None else
               f"{100 * r['fraction_above_next_level']:.1f} %, "
               f"{100 * r['minutes_rms_above_next_level']:.1f} %, "
               f"{r['longest_stretch_above_next_level_min']} min")
        low = ("-" if r["fraction_below_level_below"] is None else
               f"{100 * r['fraction_below_level_below']:.0f} %")
        print(f"| {r['level']} | {'yes' if r['patches'] else 'no'} | "
              f"{r['sigma_u_nominal']:.2f} | {r['rms_u']:.2f}/{r['rms_v']:.2f}/{r['rms_w']:.2f}"
              f" | {mu['median']:.1f} ({mu['min']:.1f}-{mu['max']:.1f}) | {d1['median']:.1f} "
              f"({d1['min']:.1f}-{d1['max']:.1f}) | {d10['median']:.1f} ({d10['min']:.1f}-"
              f"{d10['max']:.1f}) | {pe[0]:.1e}/{pe[1]:.1e}/{pe[2]:.1e} | "
              f"{100 * r['fraction_in_patch']:.1f} % | {r['patches_per_hour']:.1f}, "
              f"{pd['median']:.0f}/{pd['time_weighted_median']:.0f}/{pd['p90']:.0f}/"
              f"{pd['max']:.0f} s | {nxt} | {low} |")
    print("\nfraction of time the local intensity e(t) sigma_u exceeds the MIL-F-8785C Fig. 10 "
          "curve at 500 ft (PoE: value ft/s), measured (exact for the log-normal envelope)")
    print("| level | patches | " + " | ".join(f"{p:.0e}: {v} ft/s" for p, v in
                                            MIL_POE_CURVE_500FT.items()) + " |")
    print("|" + "---|" * (2 + len(MIL_POE_CURVE_500FT)))
    for r in results:
        m, e = (r["fraction_intensity_above_mil_poe_curve"],
                r["fraction_intensity_above_mil_poe_curve_exact"])
        print(f"| {r['level']} | {'yes' if r['patches'] else 'no'} | " + " | ".join(
            f"{m[k]:.1e} ({e[k]:.1e})" for k in m) + " |")
    print(f"\nflights: {fhours} h per level (seeds {SEED0}..), true horizontal wind speed")
    print("| level | max dW 1 s per h (median, max) | max dW 10 s per h | max wind speed "
          "| loss of control |")
    print("|---|---|---|---|---|")
    for f in flights:
        print(f"| {f['level']} | {f['max_dws_1s'][0]:.1f}, {f['max_dws_1s'][1]:.1f} | "
              f"{f['max_dws_10s'][0]:.1f}, {f['max_dws_10s'][1]:.1f} | "
              f"{f['max_wind_speed'][0]:.1f}, {f['max_wind_speed'][1]:.1f} | "
              f"{len(f['loss_of_control'])} of {f['hours']} "
              f"{'; '.join(f['loss_of_control'])} |")
    print(f"\nfault-free |R1|, |R2| [m/s] of the paper's diagnoser (thresholds out of reach), "
          f"after {SETTLE_S:.0f} s, inside patches / outside (> {GUARD_S:.0f} s from any)")
    print("| level | part | share (guard excluded) | R1 median / p99 / p99.9 "
          "| R2 median / p99 / p99.9 |")
    print("|---|---|---|---|---|")
    for f in flights:
        tot = sum(f["residuals"][p]["samples"] for p in ("inside", "outside"))
        for part in ("inside", "outside"):
            r = f["residuals"][part]
            print(f"| {f['level']} | {part} | {100 * r['samples'] / max(tot, 1):.1f} % | "
                  f"{r['abs_r1_50']:.2f} / {r['abs_r1_99']:.2f} / {r['abs_r1_99.9']:.2f} | "
                  f"{r['abs_r2_50']:.2f} / {r['abs_r2_99']:.2f} / {r['abs_r2_99.9']:.2f} |")
    gauss = [math.erfc(k / math.sqrt(2)) for k in (3, 4, 5)]
    print("\nGaussian P(abs x > 3/4/5 sigma): " + "/".join(f"{p:.1e}" for p in gauss))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"mil": mil, "turbulence": results, "flights": flights,
                                     "hours": hours, "flight_hours": fhours,
                                     "seed0": SEED0}, indent=1))
    print(f"wrote {args.json} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
