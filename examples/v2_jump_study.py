"""The design-flight measurements behind the persistent jumps (docs/v2-design.md section 8).

    .venv/bin/python examples/v2_jump_study.py              # 12 fault-free hours per level
    .venv/bin/python examples/v2_jump_study.py --hours 4    # quicker, noisier

Design flights only: seeds from 7600 (calibration flights use seeds from 0, evaluation
flights from 1 000 000).  Per turbulence level (light, moderate), with the v2 preset:

1. **R2**: the 60-s block maxima of fault-free flights and the value at the onset of 3 and
   4 m/s pitot steps of each candidate statistic on R2's raw residual, in sigma (``r2_sigma``)
   over sqrt(turbulence factor): the gap between the p newest and the n previous samples
   (``gap p,n``: the shipped form is 3,3), the same with the mean of the n as the reference
   (``mean 3,3``: a spike leaving the reference passes), and the difference of the two
   windows' medians (``median 5,5``);
2. **GPS**: the same for the GPS ground speed (``speed``, the shipped ``r3.gps_jump``) and for
   the velocity vector's jump (``vector``: the north and east gaps' norm), in m/s, at the
   onset of a 5 m/s GPS speed bias.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from airspeed_fdi import Diagnoser, DiagnoserConfig
from airspeed_fdi.campaign.backend import make_flight
from airspeed_fdi.campaign.evaluate import onset_fraction
from airspeed_fdi.campaign.tasks import FlightTask

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "models" / "diagnoser_banshee.toml"
DT = 0.1
SEED0 = 7600
SETTLE = 1500  # samples (150 s)
BLOCK = 600  # samples (60 s)
LEVELS = ("light", "moderate")


def windows(x: np.ndarray, p: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) per sample k: the p newest samples and the n before them (NaN at the start)."""
    full = np.full((x.size, p + n), np.nan)
    full[p + n - 1:] = sliding_window_view(x, p + n)
    return full[:, n:], full[:, :n]


def gap(x: np.ndarray, p: int, n: int) -> np.ndarray:
    """Signed gap of the persistent jump (airspeed_fdi.detectors.persistent_jump)."""
    a, b = windows(x, p, n)
    up = a.min(1) - b.max(1)
    down = b.min(1) - a.max(1)
    return np.where(np.maximum(up, down) > 0.0, np.where(up >= down, up, -down), 0.0)


def mean_ref(x: np.ndarray, p: int, n: int) -> np.ndarray:
    a, b = windows(x, p, n)
    d = a - b.mean(1, keepdims=True)
    return np.maximum(d.min(1), (-d).min(1))


def median_diff(x: np.ndarray, p: int, n: int) -> np.ndarray:
    a, b = windows(x, p, n)
    return np.abs(np.median(a, 1) - np.median(b, 1))


R2_VARIANTS = {"gap 3,3": (gap, 3, 3), "gap 3,5": (gap, 3, 5), "gap 5,5": (gap, 5, 5),
               "mean 3,3": (mean_ref, 3, 3), "median 5,5": (median_diff, 5, 5)}


def task(kind: str, seed: int, level: str) -> FlightTask:
    if kind == "h0":
        return FlightTask(kind="h0", seed=seed, duration_s=3600.0, turbulence=level,
                          settle_s=150.0)
    shift = round(60.0 * onset_fraction(seed), 1)
    size = {"step3": 3.0, "step4": 4.0, "gps_bias": 5.0}[kind]
    return FlightTask(kind="gps_bias" if kind == "gps_bias" else "step", seed=seed,
                      duration_s=330.0 + shift, turbulence=level, magnitude=size,
                      onset_s=300.0 + shift, settle_s=150.0)


def one(args: tuple[str, int, str]) -> tuple[str, str, dict[str, np.ndarray]]:
    kind, seed, level = args
    flight = make_flight(task(kind, seed, level))
    cfg = DiagnoserConfig.from_toml(PRESET)
    out = Diagnoser(cfg).run(flight.telemetry, DT)
    scale = np.sqrt(np.maximum(np.asarray(out["turbulence_factor"]), 1.0))
    r2 = np.asarray(out["r2"], float)
    tel = flight.telemetry
    v = np.asarray(tel["v_gps"], float)
    psi = np.asarray(tel["psi_gps"], float)
    series = {name: np.abs(np.nan_to_num(f(r2, p, n))) / cfg.r2_sigma / scale
              for name, (f, p, n) in R2_VARIANTS.items()}
    series["speed"] = np.abs(gap(v, 3, 3))
    series["vector"] = np.hypot(gap(v * np.cos(psi), 3, 3), gap(v * np.sin(psi), 3, 3))
    if kind == "h0":  # (a patchy moderate flight may end early in a loss of control)
        m = max((v.size - SETTLE - 10) // BLOCK, 0)
        return kind, level, {k: np.nan_to_num(s[SETTLE:SETTLE + m * BLOCK]).reshape(
            m, BLOCK).max(1) for k, s in series.items()}
    k0 = int(round(flight.onset_s / DT))
    if k0 + 8 > v.size:  # control lost before the onset's window: no value
        return kind, level, {k: np.zeros(0) for k in series}
    return kind, level, {k: np.array([np.nanmax(s[k0:k0 + 8])]) for k, s in series.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=int, default=12, help="fault-free hours per level")
    ap.add_argument("--faults", type=int, default=12, help="fault flights per kind and level")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    jobs = [("h0", SEED0 + i, lv) for lv in LEVELS for i in range(args.hours)]
    jobs += [(k, SEED0 + 100 + 100 * j + i, lv) for j, k in enumerate(("step3", "step4",
                                                                      "gps_bias"))
             for lv in LEVELS for i in range(args.faults)]
    acc: dict[tuple[str, str], dict[str, list[np.ndarray]]] = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for kind, level, res in ex.map(one, jobs):
            for name, v in res.items():
                acc.setdefault((kind, level), {}).setdefault(name, []).append(v)

    def stat(kind: str, level: str, name: str) -> Any:
        return np.concatenate(acc[(kind, level)][name])

    for level in LEVELS:
        print(f"\n{level}: {args.hours} fault-free hours, {args.faults} flights per fault")
        print("  R2 [sigma / sqrt(factor)]  fault-free max  q99.9 | 3 m/s median (x max) "
              "| 4 m/s median, p10")
        for name in R2_VARIANTS:
            h0 = stat("h0", level, name)
            s3, s4 = stat("step3", level, name), stat("step4", level, name)
            print(f"  {name:<12} {h0.max():14.2f} {np.quantile(h0, 0.999):6.2f} | "
                  f"{np.median(s3):5.2f} (x{np.median(s3) / h0.max():.2f}) | "
                  f"{np.median(s4):5.2f}, {np.quantile(s4, 0.1):5.2f}")
        print("  GPS [m/s]     fault-free max  q99.9 | 5 m/s bias median, min")
        for name in ("speed", "vector"):
            h0, gb = stat("h0", level, name), stat("gps_bias", level, name)
            print(f"  {name:<12} {h0.max():14.2f} {np.quantile(h0, 0.999):6.2f} | "
                  f"{np.median(gb):5.2f}, {gb.min():5.2f}")


if __name__ == "__main__":
    main()
