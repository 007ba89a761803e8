"""Realism of the simulated flights against the paper's real Banshee flights.

Runs the paper's diagnoser configuration on the fault-free scenarios (calm = the paper's
conditions, MIL-HDBK-1797 light, moderate) and prints the figures the paper reports for its
18 real flights:

* pitot noise: sensor error against the truth, and what one can measure on a real record
  (v_pitot minus its 2 s centred moving average, level flight)   paper: ~0.5 m/s
* observer innovation R2 standard deviation in level flight      paper: 0.23 m/s (Fig. 6)
* tails of R1: excess kurtosis, mean log-likelihood of a Cauchy fit minus a normal fit
  (> 0: Cauchy-like, as Fig. 8)
* Weibull (b_w, k_w) of the fault-free GLRT statistic g1 on R1  paper: b_w = 19, k_w = 0.6

The statistics are taken with the detectors' alarm and hold thresholds out of reach
(gamma_i = 1e300), i.e. as the paper collected H0 data for calibration; the alarms the
default thresholds would have raised on the same flights are counted separately.

    python examples/realism.py [--scenarios fault_free_calm ...] [--seeds 1 2 3] [--duration 1800]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from scipy import stats

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight
from airspeed_fdi.thresholds import weibull_fit

SETTLE_S = 300.0  #: estimators settle first (the paper starts diagnosis "a while after")
LEVEL_BANK = 0.05  #: |bank| below this [rad] counts as level flight


def robust_sd(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def measure(name: str, seed: int, duration: float) -> dict[str, float]:
    sc = load_scenario(SCENARIOS_DIR / f"{name}.toml").with_overrides(
        {"seed": seed, "duration_s": duration})
    flight = simulate_flight(sc)
    tel, tr = flight.telemetry, flight.truth
    h0 = dataclasses.replace(DiagnoserConfig(), gamma1=1e300, gamma2=1e300, gamma3=1e300)
    out = Diagnoser(h0).run(tel, dt=sc.flight.sample_time_s)
    default = Diagnoser(DiagnoserConfig()).run(tel, dt=sc.flight.sample_time_s)
    t = tel["time"]
    use = t >= SETTLE_S
    level_flight = use & (np.abs(tr["bank"]) < LEVEL_BANK)
    err = tel["v_pitot"] - tr["v_air_true"] * np.cos(tr["alpha_true"]) * np.cos(tr["beta_true"])
    vp = tel["v_pitot"]
    trend = np.convolve(vp, np.ones(21) / 21, mode="same")
    r1, r2 = out["r1"][use], out["r2"][level_flight]
    c_loc, c_scale = stats.cauchy.fit(r1)
    n_mu, n_sd = stats.norm.fit(r1)
    dll = float(stats.cauchy.logpdf(r1, c_loc, c_scale).mean()
                - stats.norm.logpdf(r1, n_mu, n_sd).mean())
    g1 = out["g1"][use]
    g1 = g1[np.isfinite(g1) & (g1 > 0)]
    b_w, k_w = weibull_fit(g1)
    alarm = default["alarm"]
    return {"pitot_err_sd": float(err[use].std()), "pitot_err_robust": robust_sd(err[use]),
            "pitot_hf_sd": float((vp - trend)[level_flight].std()),
            "r2_sd": float(r2.std()), "r2_robust": robust_sd(r2),
            "r1_sd": float(r1.std()), "r1_kurtosis": float(stats.kurtosis(r1)),
            "r1_cauchy_minus_normal_ll": dll, "r1_cauchy_scale": float(c_scale),
            "g1_b": float(b_w), "g1_k": float(k_w), "g1_median": float(np.median(g1)),
            "false_alarm": float(alarm[use].any()),
            "first_alarm_s": float(t[np.argmax(alarm)]) if alarm.any() else float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+",
                    default=["fault_free_calm", "fault_free_light", "fault_free"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    ap.add_argument("--duration", type=float, default=1800.0)
    args = ap.parse_args()
    keys = ("pitot_err_sd", "pitot_err_robust", "pitot_hf_sd", "r2_sd", "r2_robust", "r1_sd",
            "r1_kurtosis", "r1_cauchy_minus_normal_ll", "r1_cauchy_scale", "g1_b", "g1_k",
            "g1_median", "false_alarm")
    print(f"fault-free square pattern, {args.duration:.0f} s per flight, seeds {args.seeds}; "
          "statistics after the first 300 s")
    print(f"{'':28s}" + "".join(f"{lv:>17s}" for lv in args.scenarios))
    rows: dict[str, list[float]] = {k: [] for k in keys}
    t0 = time.perf_counter()
    for name in args.scenarios:
        res = [measure(name, s, args.duration) for s in args.seeds]
        for k in keys:
            rows[k].append(float(np.mean([r[k] for r in res])))
    paper = {"pitot_hf_sd": "~0.5", "r2_sd": "0.23", "r1_cauchy_minus_normal_ll": "> 0",
             "g1_b": "19", "g1_k": "0.6", "false_alarm": "0"}
    for k in keys:
        vals = "".join(f"{v:17.3g}" for v in rows[k])
        print(f"{k:28s}{vals}   paper: {paper.get(k, '-')}")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
