"""The Cyclone2 regression trace tests/data/cyclone2_telemetry.csv from the original data set.

Data: 87 s of forward flight of TU Delft MAVLab's Cyclone2 tailsitter (``test.mat`` of
tudelft/propeller_airspeed_sensor, DOI 10.4121/8bcecbac-5478-4595-b629-4378feac6dcb,
CC BY 4.0), read where you keep it, never copied:

    python examples/cyclone2_trace.py --data PATH/test.mat [--update-trace]

converts the 500 Hz .mat into the project's telemetry (SI, names of TELEMETRY_NAMES),
resamples it causally to 10 Hz with the library's zero-order hold and writes the CSV
(``--update-trace``: as the regression trace).  examples/replay_cyclone2.py then fits,
calibrates and replays it.

Conversions (the tailsitter's body frame is that of a multicopter: the thrust axis is -z,
theta = 0 in hover and about -1.2 rad in forward flight):

* equivalent fixed-wing pitch theta_fw = theta + pi/2: the elevation of the thrust axis
  (the body x axis of a conventional aircraft, along which the pitot and (18) act) above
  the horizon; 15-30 deg in this flight, with the flight path at 0-10 deg;
* v_gps = hypot(Vnorth, Veast), psi_gps = atan2(Veast, Vnorth) (course over ground);
* n_prop = rpm / 60; h_p = -integral of Vdown (no altitude channel; field at sea level);
* no throttle and no angle of attack are logged (alpha = 0, flagged by the reader).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from airspeed_fdi.atmosphere import G0_M_S2, isa_density
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.table import LogTelemetry, RawLog, Stream, build_table

ROOT = Path(__file__).resolve().parents[1]
TRACE = ROOT / "tests/data/cyclone2_telemetry.csv"
CREDIT = """\
Cyclone2 tailsitter forward flight, 10 Hz telemetry derived from test.mat of
tudelft/propeller_airspeed_sensor (TU Delft MAVLab),
DOI 10.4121/8bcecbac-5478-4595-b629-4378feac6dcb.
Licence CC BY 4.0 (https://creativecommons.org/licenses/by/4.0/). Changes: signals converted to SI
telemetry (theta = theta_tailsitter + pi/2, v_gps/psi_gps from Vnorth/Veast, n_prop = rpm/60,
h_p = -integral of Vdown), resampled 500 Hz -> 10 Hz by causal zero-order hold
(airspeed_fdi.logs.resample). Written by examples/cyclone2_trace.py --update-trace."""
MASS_KG = 1.0
PROP_DIAMETER_M = 8 * 0.0254
HOVER_S = (0.0, 3.5)  # the hover before the transition (pitch is in the .mat only)


# ----------------------------------------------------------------------------- conversion
def load_cyclone2(path: Path) -> tuple[RawLog, dict[str, np.ndarray]]:
    """The .mat as reader streams (500 Hz, SI) plus the electrical power [W] for the fit."""
    import scipy.io

    d = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)["data"]
    t = np.asarray(d.t, dtype=float)
    vdown = np.asarray(d.Vdown, dtype=float)
    # h_p = -integral of Vdown (trapezoid, causal: each value uses past samples only)
    h = -np.concatenate(([0.0], np.cumsum(0.5 * (vdown[1:] + vdown[:-1]) * np.diff(t))))
    src = "test.mat:"
    raw = RawLog(format="cyclone2-mat", streams={
        "v_pitot": Stream(t, np.asarray(d.airspeed, float), src + "airspeed"),
        "v_gps": Stream(t, np.hypot(d.Vnorth, d.Veast), src + "hypot(Vnorth, Veast)"),
        "psi_gps": Stream(t, np.arctan2(d.Veast, d.Vnorth), src + "atan2(Veast, Vnorth)"),
        "theta": Stream(t, np.asarray(d.theta, float) + math.pi / 2, src + "theta + pi/2",
                        "equivalent fixed-wing pitch"),
        "n_prop": Stream(t, np.asarray(d.rpm, float) / 60.0, src + "rpm / 60"),
        "h_p": Stream(t, h, src + "-integral(Vdown)", "altitude above the start"),
        "gps_valid": Stream(t, np.ones_like(t), src + "(GPS/INS always valid)"),
    })
    extra = {"t": t, "power_w": np.asarray(d.voltage, float) * np.asarray(d.current, float),
             "vdown": vdown}
    return raw, extra


def convert(csv_path: Path, data: Path) -> tuple[LogTelemetry, dict[str, np.ndarray]]:
    """Write the 10 Hz telemetry CSV and return it as read back by ``read_log``."""
    raw, extra = load_cyclone2(data)
    table = build_table(raw, data)  # causal ZOH 500 Hz -> 10 Hz (hover pitch is dropped)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(csv_path, comment=CREDIT, only_logged=True)
    return read_log(csv_path), extra


def hover_k_t0(data: Path) -> float:
    """Static thrust coefficient k_T0 from the hover: thrust = weight along the thrust axis
    at J = 0, k_T0 = m g sin(theta_fw) / (rho n^2 d^4) (both propellers: the logged rpm
    stands for the pair).  The 10 Hz trace drops the hover pitch, so it is taken here."""
    s = load_cyclone2(data)[0].streams
    hover = (s["theta"].t >= HOVER_S[0]) & (s["theta"].t < HOVER_S[1])
    n = s["n_prop"].x[hover]
    return float(np.mean(MASS_KG * G0_M_S2 * np.sin(s["theta"].x[hover])
                         / (float(isa_density(0.0)) * n**2 * PROP_DIAMETER_M**4)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="path of the Cyclone2 test.mat")
    ap.add_argument("--out", type=Path, default=ROOT / "out/cyclone2")
    ap.add_argument("--update-trace", action="store_true",
                    help=f"rewrite the regression trace {TRACE.relative_to(ROOT)}")
    args = ap.parse_args(argv)
    if not args.data.is_file():
        print(f"cyclone2_trace: {args.data} not found", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "cyclone2_telemetry.csv"
    log, _ = convert(csv_path, args.data)
    print(log.report.text())
    print(f"k_T0 from the hover: {hover_k_t0(args.data):.4g} (examples/replay_cyclone2.py "
          "passes it as known)")
    if args.update_trace:
        TRACE.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(csv_path, TRACE)
        print(f"regression trace written: {TRACE} ({TRACE.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
