"""The design-flight measurements behind the second v2 iteration (docs/v2-design.md section 7).

    .venv/bin/python examples/v2_iteration_study.py             # 6 flights per fault and level
    .venv/bin/python examples/v2_iteration_study.py --flights 2 # quicker, noisier

Design flights only: seeds from 7000 (calibration flights use seeds from 0, evaluation
flights from 1 000 000). Per turbulence level (light, moderate): fault flights with the onset
at 300 s (steps 3, 5, 10 m/s; ramps 4, 6 m/s at 0.35 m/s^2; GPS bias 5 m/s; thrust loss 30 %;
clog) and fault-free hours. Measured, with the configuration given by ``--config`` (default
the v2 preset):

1. **hold**: the fraction of fault-free time an estimator is held, and the fault-free alarms,
   at the configuration's hold level and at the paper's 0.5 (detectors run with their
   thresholds, the alarm thresholds at 1e300 so that only the hold acts);
2. **isolation**: per fault family the detections within the goal's window and the fault
   code after ``isolation_time``, beside the code the detectors' size estimates
   (``fault_size_r1..3``) give on the Table II rays;
3. **turns**: the course span over 30 s (how often the turn gate is closed) and the largest
   fault-free block maxima of the turn-gated detectors with the gate closed and open.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.backend import FlightData, make_flight
from airspeed_fdi.campaign.tasks import FAULT_CLASS, FlightTask
from airspeed_fdi.decision import isolate_rays, signature_rays
from airspeed_fdi.faults import FAULT_SHORT, rising_edges
from airspeed_fdi.v2_channels import TURN_GATED, estimator_gains

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1
SEED0 = 7000
ONSET_S = 300.0
SETTLE_S = 150.0
BLOCK = 600  # samples: 60-s blocks
#: (kind, magnitude, rate, window after the fault is complete [s], flight length [s])
FAULTS = (("step", 3.0, None, 10.0, 420.0), ("step", 5.0, None, 10.0, 420.0),
          ("step", 10.0, None, 10.0, 420.0), ("ramp", 4.0, 0.35, 60.0, 420.0),
          ("ramp", 6.0, 0.35, 60.0, 420.0), ("gps_bias", 5.0, None, 30.0, 900.0),
          ("thrust_loss", 0.3, 0.005, 60.0, 900.0), ("clog", None, None, 900.0, 900.0))


def tasks(flights: int, h0_hours: int) -> list[FlightTask]:
    out, seed = [], SEED0
    for level in ("light", "moderate"):
        for kind, mag, rate, _, length in FAULTS:
            for _ in range(flights):
                out.append(FlightTask(kind=kind, seed=seed, duration_s=length,
                                      turbulence=level, magnitude=mag, rate=rate,
                                      onset_s=ONSET_S, settle_s=SETTLE_S))
                seed += 1
        for _ in range(h0_hours):
            out.append(FlightTask(kind="h0", seed=seed, duration_s=3600.0, turbulence=level,
                                  settle_s=SETTLE_S))
            seed += 1
    return out


def _window_end(kind: str, mag: float | None, rate: float | None, window: float) -> float:
    complete = (mag / rate if kind == "ramp" else 60.0 if kind == "thrust_loss" else 0.0)
    return ONSET_S + complete + window


def _no_alarm(cfg: DiagnoserConfig, hold_fraction: float) -> DiagnoserConfig:
    """Alarms off (gammas 1e300), the hold at ``hold_fraction`` of the thresholds (the hold
    level is hold_fraction x gamma: the fraction is scaled down by the gammas' 1e300)."""
    return dataclasses.replace(cfg, gamma1=1e300, gamma2=1e300, gamma3=1e300,
                               gamma_clog=1e300, hold_fraction=hold_fraction * 1e-300)


def one(args: tuple[FlightTask, str]) -> dict[str, Any]:
    task, config = args
    cfg = DiagnoserConfig.from_toml(config)
    flight: FlightData = make_flight(task)
    tel, t = flight.telemetry, np.asarray(flight.telemetry["time"])
    onset = flight.onset_s if flight.onset_s is not None else math.inf
    ff = (t >= SETTLE_S) & (t < min(onset, t[-1]))
    res: dict[str, Any] = {"task": task, "hours": float(ff.sum()) * DT / 3600.0,
                           "loss_of_control": flight.loss_of_control_s}
    out = Diagnoser(cfg).run(tel, DT)
    edges = rising_edges(out["alarm"])
    res["false_alarms"] = int(np.sum(ff[edges]))
    if task.kind == "h0":
        for name, hf in (("preset", cfg.hold_fraction), ("paper 0.5", 0.5)):
            o = Diagnoser(_no_alarm(cfg, hf)).run(tel, DT)
            res[f"held {name}"] = float(np.mean(o["adaptation_hold"][ff]))
            o2 = Diagnoser(dataclasses.replace(cfg, hold_fraction=hf)).run(tel, DT)
            res[f"alarms {name}"] = int(np.sum(ff[rising_edges(o2["alarm"])]))
        course = np.unwrap(np.asarray(tel["psi_gps"], float))
        m = BLOCK // 2  # 30 s
        span = np.array([np.ptp(course[max(i - m + 1, 0):i + 1]) for i in range(t.size)])
        res["span_30s"] = span[ff]
        for gate, key in ((cfg.v2_turn_gate_rad, "gated"), (1e9, "ungated")):
            _, st = Diagnoser(dataclasses.replace(cfg, v2_turn_gate_rad=gate)
                              ).run_with_statistics(tel, DT)
            for ch, det in sorted(TURN_GATED):
                v = np.nan_to_num(st[f"{ch}.{det}"][ff], nan=0.0)
                res[f"max {ch}.{det} {key}"] = float(v.max()) if v.size else 0.0
        return res
    kind, mag, rate = task.kind, task.magnitude, task.rate
    window = next(w for k, mg, _, w, _ in FAULTS if k == kind and mg == mag)
    end = _window_end(kind, mag, rate, window)
    after = [int(e) for e in edges if onset <= t[e] <= end]
    if after:
        e = after[0]
        k = min(e + int(round(cfg.isolation_time / DT)), t.size - 1)
        sizes = tuple(float(out[f"fault_size_r{i}"][e]) for i in (1, 2, 3))
        code_sizes, _ = isolate_rays(sizes, signature_rays(*estimator_gains(cfg)))
        res.update(delay=float(t[e] - onset), code=int(out["fault_code"][k]),
                   code_sizes=int(code_sizes))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default=str(ROOT / "models" / "diagnoser_banshee.toml"))
    ap.add_argument("--flights", type=int, default=6, help="fault flights per family/level")
    ap.add_argument("--h0-hours", type=int, default=4, help="fault-free hours per level")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        results = list(ex.map(one, [(task, args.config) for task in tasks(args.flights,
                                                                           args.h0_hours)]))
    print(f"{len(results)} flights in {time.perf_counter() - t0:.0f} s ({args.config})")
    for level in ("light", "moderate"):
        rs = [r for r in results if r["task"].turbulence == level]
        h0 = [r for r in rs if r["task"].kind == "h0"]
        hours = sum(r["hours"] for r in rs)
        print(f"\n== {level}: {hours:.1f} fault-free h, false alarms at the preset "
              f"{sum(r['false_alarms'] for r in rs)}")
        for name in ("preset", "paper 0.5"):
            print(f"  hold {name:9s}: held {np.mean([r[f'held {name}'] for r in h0]):.4%} of "
                  f"fault-free time, alarms {sum(r[f'alarms {name}'] for r in h0)} in "
                  f"{sum(r['hours'] for r in h0):.1f} h")
        span = np.concatenate([r["span_30s"] for r in h0])
        print(f"  course span over 30 s > gate: {np.mean(span > 0.3):.0%} of the time")
        for ch, det in sorted(TURN_GATED):
            g = max(r[f"max {ch}.{det} gated"] for r in h0)
            u = max(r[f"max {ch}.{det} ungated"] for r in h0)
            print(f"  largest fault-free {ch}.{det}: {u:7.1f} nats ungated, {g:7.1f} gated")
        by = defaultdict(list)
        for r in rs:
            if r["task"].kind != "h0":
                by[(r["task"].kind, r["task"].magnitude)].append(r)
        for (kind, mag), group in by.items():
            det = [r for r in group if "delay" in r]
            codes = Counter(FAULT_SHORT.get(r["code"], str(r["code"])) for r in det)
            by_sizes = Counter(FAULT_SHORT.get(r["code_sizes"], str(r["code_sizes"]))
                               for r in det)
            delay = f"median {np.median([r['delay'] for r in det]):.1f} s" if det else ""
            print(f"  {kind} {mag}: detected {len(det)}/{len(group)} {delay}; isolated "
                  f"(true {FAULT_CLASS[kind]}) {dict(codes)}; by the size estimates "
                  f"{dict(by_sizes)}")


if __name__ == "__main__":
    main()
