"""Real flight data through fit, calibrate and replay: the Cyclone2 tailsitter.

The three commands a user with another aircraft runs (docs/your-aircraft.md), on 87 s of
forward flight of TU Delft MAVLab's Cyclone2 tailsitter (tests/data/cyclone2_telemetry.csv,
CC BY 4.0, made by examples/cyclone2_trace.py from the data set):

    python examples/replay_cyclone2.py            # -> out/cyclone2/

1. ``airspeed-fdi fit`` on the forward flight (8-84 s) with the data-sheet values below:
   it fits k_T1 and Theta_uu by the force balance (18) (cruise J stays near 0.6: both are
   reported as poorly determined), the pitot noise and the prewhitening;
2. ``airspeed-fdi calibrate --logs`` on the replayed stretch (0-85 s; the back-transition to
   hover after 85 s is not fixed-wing flight) for 0.01 false alarms per hour, with 10-s blocks
   (one 70 s flight has barely one minute after settling: the report says how thin that is);
3. ``airspeed-fdi replay`` fault free and with injected steps, a ramp and a clog, and a table
   of what was detected how fast (out/cyclone2/results.md).

Data-sheet values: mass 1.0 kg, wing area 0.2 m^2 (0.9 m span, area estimated), propeller
8 in (two propellers, the logged rpm stands for both, so k_T is for the pair), k_T0 = 0.2998
from the hover at the start (thrust = weight at J = 0; examples/cyclone2_trace.py), settle time
15 s (the default 150 s is longer than the flight), observer gain L = 1.5 1/s (the default 0.5
leaves R2 twice as wide here), initial wind variance 4 m^2/s^2, v_max 60 m/s.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from airspeed_fdi.cli import main as cli

ROOT = Path(__file__).resolve().parents[1]
TRACE = ROOT / "tests/data/cyclone2_telemetry.csv"
KNOWN = ["mass=1.0", "wing_area=0.2", "prop_diameter=0.2032", "k_t0=0.2998",
         "settle_time=15", "observer_gain=1.5", "ekf_p0_wind_speed=4", "v_max=60"]
FIT_WINDOW = "8:84"  #: forward flight used for fitting [s]
STOP_S = 85.0  #: the back-transition to hover after this is not fixed-wing flight
RATE = 0.01  #: false alarms per hour
CASES = [None, "step:5@35", "step:-5@35", "step:8@35", "step:-8@35", "step:3@35",
         "step:5@65", "ramp:5,0.35@45", "clog:5@30"]


def run(args: list[str]) -> None:
    print("$ airspeed-fdi " + " ".join(args))
    code = cli(args)
    if code != 0:
        raise SystemExit(code)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", type=Path, default=TRACE, help="the Cyclone2 telemetry CSV")
    ap.add_argument("--out", type=Path, default=ROOT / "out/cyclone2")
    ap.add_argument("--base", type=Path, default=None,
                    help="the design fitted (default: the library's, the paper's scheme); "
                    "models/diagnoser_banshee.toml: the shipped diagnoser v2")
    ap.add_argument("--figures", type=Path, default=None,
                    help="also draw three cases (72 dpi) into this folder, e.g. docs/logs")
    args = ap.parse_args(argv)
    out = args.out
    aircraft, cal = out / "cyclone2.toml", out / "calibration"
    base = [] if args.base is None else ["--base", str(args.base)]
    run(["fit", f"{args.log}@{FIT_WINDOW}", "--out", str(aircraft), *base, "--known", *KNOWN])
    run(["calibrate", "--logs", f"{args.log}@:{STOP_S:g}", "--config", str(aircraft),
         "--false-alarm-rate", str(RATE), "--block", "10", "--out", str(cal)])
    rows = ["| case | alarm after onset [s] | isolated as | alarms before onset |",
            "|---|---|---|---|"]
    for case in CASES:
        extra = ["--inject", case] if case else []
        run(["replay", str(args.log), "--config", str(cal / "thresholds.toml"), "--stop",
             f"{STOP_S:g}", "--out", str(out / "replay"), "--no-plot", *extra])
        s = json.loads(_summary(out / "replay", args.log.stem, case).read_text())
        if case is None:
            rows.append(f"| fault free | {len(s['alarms'])} alarm(s) | - | - |")
            continue
        f = s["fault"]
        delay = f"{f['delay_s']:.1f}" if f["detected"] else "missed"
        rows.append(f"| {f['label']} | {delay} | {f['isolated_as'] or '-'} | "
                    f"{s['false_alarms_before_onset']} |")
    if args.figures is not None:
        _figures(args.log, cal / "thresholds.toml", args.figures)
    text = "\n".join(rows)
    (out / "results.md").write_text(text + "\n")
    print(text)
    return 0


def _figures(log_path: Path, config_path: Path, folder: Path) -> None:
    """The fault-free replay, a +5 m/s step and a ramp, small (72 dpi), as in docs/logs.md."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.logs import read_log
    from airspeed_fdi.logs.inject import parse_fault
    from airspeed_fdi.logs.plot import plot_replay
    from airspeed_fdi.logs.replay import replay

    config = DiagnoserConfig.from_toml(config_path)
    log = read_log(log_path, config=config).window(None, STOP_S)
    for name, case in (("fault_free", None), ("step+5@35", "step:5@35"),
                       ("ramp+5x0.35@45", "ramp:5,0.35@45")):
        fault = parse_fault(case) if case else None
        plot_replay(replay(log, config, fault), folder / f"cyclone2_{name}.png", dpi=72)


def _summary(folder: Path, stem: str, case: str | None) -> Path:
    """The summary ``replay`` wrote for this case (its name carries the fault's slug)."""
    from airspeed_fdi.logs.inject import parse_fault

    slug = "" if case is None else f"_{parse_fault(case).slug}"
    return folder / f"{stem}_replay{slug}_summary.json"


if __name__ == "__main__":
    sys.exit(main())
