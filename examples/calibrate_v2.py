"""Provisional v2 calibration of models/diagnoser_banshee.toml from fault-free flights.

    .venv/bin/python examples/calibrate_v2.py                       # print the values
    .venv/bin/python examples/calibrate_v2.py --write models/diagnoser_banshee.toml

A quick calibration (the campaign's >= 50 h tail fit replaces the thresholds): fault-free
flights of models/scenarios/fault_free_light.toml and fault_free.toml (moderate, patchy),
calibration seeds SEEDS (1000-1999 are calibration seeds; evaluations use others),
HOURS_PER_FLIGHT each, everything after the settling time:

1. residuals R1..R3 of the diagnoser with no alarm and no hold (gamma_i = 1e300), pooled over
   both levels (one operating point for the mixture), by
   :func:`airspeed_fdi.identify.v2noise.fit_v2_noise` (what ``airspeed-fdi fit`` does for a
   v2 base):
   - AR(2) whitening of each residual (least squares, :func:`airspeed_fdi.whitening.fit_ar`),
   - sigma_i = 1.4826 MAD of the whitened residual,
   - gust reference v2_gust_p_ref = sqrt(median(d^2) / median(chi2_1)) of the pitot's first
     differences d (a robust std of d),
   - clog_ratio = median |1-s-mean differences| of the pitot over those of the GPS;
2. with those, every v2 detector's statistic over the turbulence factor
   (:func:`airspeed_fdi.detector_statistics`, again with no hold): threshold = MARGIN x its
   largest value over all calibration hours.

Deterministic: the flights are seeded, the fits closed-form.  The flights are cached in /tmp
by scenario, seed, duration and a hash of the plant's sources.
"""

from __future__ import annotations

import argparse
import hashlib
import pickle
import time
from pathlib import Path

import numpy as np

from airspeed_fdi import DiagnoserConfig, detector_statistics, v2_detector_names
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.identify.v2noise import fit_v2_noise
from airspeed_fdi.plant import load_scenario, simulate_flight
from airspeed_fdi.v2_channels import threshold_field

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1
LEVELS = {"light": "fault_free_light.toml", "moderate": "fault_free.toml"}
SEEDS = (1000, 1001, 1002, 1003, 1004)
HOURS_PER_FLIGHT = 1.0
#: thresholds at this many times the largest calibration value (a stated margin for the
#: tail beyond 10 h, until the tail-fit calibration replaces them)
MARGIN = 1.25
NO_ALARM = {"gamma1": 1e300, "gamma2": 1e300, "gamma3": 1e300, "gamma_clog": 1e300}


def fly(level: str, seed: int, duration: float) -> dict[str, np.ndarray]:
    """Telemetry of one fault-free flight (cached)."""
    sources = sorted((ROOT / "airspeed_fdi" / "plant").glob("*.py")) + [
        ROOT / "models" / "banshee.toml", ROOT / "models" / "scenarios" / LEVELS[level]]
    key = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:12]
    cache = Path(f"/tmp/v2cal_{level}_{seed}_{int(duration)}_{key}.pkl")
    if cache.exists():
        with cache.open("rb") as fh:
            return pickle.load(fh)
    sc = load_scenario(ROOT / "models" / "scenarios" / LEVELS[level])
    tel = dict(simulate_flight(sc.with_overrides(
        {"flight.seed": seed, "flight.duration_s": duration})).telemetry)
    with cache.open("wb") as fh:
        pickle.dump(tel, fh)
    return tel


def calibrate(base: DiagnoserConfig, flights: list[dict[str, np.ndarray]]
              ) -> tuple[DiagnoserConfig, dict[str, float]]:
    """The calibrated v2 configuration and the largest calibration value per detector."""
    settle = base.settle_time
    segments = []
    for tel in flights:  # step 1: the residuals with no alarm and no hold
        out = Diagnoser(base.replace(detection="paper", **{
            k: v for k, v in NO_ALARM.items() if k != "gamma_clog"})).run(tel, DT)
        m = out["time"] > settle
        segments.append({**{f"r{i}": out[f"r{i}"][m] for i in (1, 2, 3)},
                         "v_pitot": tel["v_pitot"][m], "v_gps": tel["v_gps"][m]})
    values = fit_v2_noise(segments, DT, base.clog_block_s).values
    cfg = base.replace(detection="v2", **values)
    peak = dict.fromkeys(v2_detector_names(cfg), 0.0)
    for tel in flights:
        st = detector_statistics(cfg.replace(**NO_ALARM), tel, DT)
        for name, s in st.items():
            peak[name] = max(peak[name], float(np.nanmax(s)))
    thresholds = {threshold_field(*name.split(".")): float(f"{MARGIN * v:.3g}")
                  for name, v in peak.items()}
    return cfg.replace(**thresholds), peak


HEADER = """\
# The calibrated Banshee diagnoser: what users and the FMU get (detection = "v2",
# docs/v2-design.md section 4).  Estimator settings as calibrated for the paper's scheme
# (docs/tuning.md); v2 whitening, sigmas, gust reference, clog ratio and the provisional
# per-detector thresholds from examples/calibrate_v2.py: {hours:g} fault-free hours (light and
# moderate, seeds {seeds}), thresholds = {margin:g} x the largest floated statistic.  The
# paper's scheme is models/presets/paper.toml.
"""


def toml_text(cfg: DiagnoserConfig, hours: float) -> str:
    """The configuration as the shipped file: flat keys, the v2 thresholds and sigmas as
    channel tables."""
    import tomli_w

    flat = cfg.to_dict()
    tables: dict[str, dict] = {}
    for name in v2_detector_names(cfg):
        ch, det = name.split(".")
        tables.setdefault(ch, {}).setdefault("detectors", {})[det] = {
            "threshold": flat.pop(threshold_field(ch, det))}
    for ch in ("r1", "r2", "r3"):
        tables[ch] = {"sigma": flat.pop(f"{ch}_sigma"), **tables[ch]}
    tables["clog"] = {"ratio": flat.pop("clog_ratio"), **tables["clog"]}
    flat.pop("extra_detectors")
    text = tomli_w.dumps({"diagnoser": {**flat, "channels": tables}})
    header = HEADER.format(hours=hours, seeds=f"{SEEDS[0]}-{SEEDS[-1]}", margin=MARGIN)
    return header + text


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, help="write the configuration to this TOML file")
    ap.add_argument("--hours", type=float, default=HOURS_PER_FLIGHT,
                    help="hours per flight (default %(default)s)")
    ap.add_argument("--base", type=Path, default=ROOT / "models" / "diagnoser_banshee.toml",
                    help="configuration whose estimator settings are kept "
                         "(default %(default)s)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    base = DiagnoserConfig.from_toml(args.base).replace(
        gamma1=1.0, gamma2=1.0, gamma3=1.0, gamma_clog=1.0, alarm_rule="any")
    flights = [fly(level, seed, 3600.0 * args.hours) for level in LEVELS for seed in SEEDS]
    print(f"{len(flights)} flights ({time.perf_counter() - t0:.0f} s)")
    cfg, peak = calibrate(base, flights)
    hours = sum(float(np.sum(f["time"] > base.settle_time)) for f in flights) * DT / 3600.0
    for name, v in peak.items():
        print(f"{name:22s} calibration max {v:9.3f} nats -> threshold "
              f"{getattr(cfg, threshold_field(*name.split('.'))):.3g}")
    for key in ("r1_ar1", "r1_ar2", "r2_ar1", "r2_ar2", "r3_ar1", "r3_ar2", "r1_sigma",
                "r2_sigma", "r3_sigma", "v2_gust_p_ref", "clog_ratio"):
        print(f"{key} = {getattr(cfg, key)}")
    print(f"{hours:.2f} calibration hours after settling ({time.perf_counter() - t0:.0f} s)")
    if args.write:
        args.write.write_text(toml_text(cfg, round(hours, 1)))
        assert DiagnoserConfig.from_toml(args.write) == cfg
        print(f"wrote {args.write}")


if __name__ == "__main__":
    main()
