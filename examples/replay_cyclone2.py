"""Real flight data through the replay: the Cyclone2 tailsitter, fault free and with faults
injected into its logged pitot signal (the paper's Section VIII-C method: the real noise stays).

Data: 87 s of forward flight of TU Delft MAVLab's Cyclone2 tailsitter (``test.mat`` of
tudelft/propeller_airspeed_sensor, DOI 10.4121/8bcecbac-5478-4595-b629-4378feac6dcb,
CC BY 4.0; see ../shared/data/cyclone2/README.md).  It is read in place, never copied.

    python examples/replay_cyclone2.py                    # -> out/cyclone2/
    python examples/replay_cyclone2.py --figures docs/logs --update-trace

What it does:

1. converts the 500 Hz .mat into the project's telemetry (SI, names of TELEMETRY_NAMES) and
   resamples it causally to 10 Hz with the library's zero-order hold -> a telemetry CSV;
   ``--update-trace`` also writes it as the regression trace tests/data/cyclone2_telemetry.csv;
2. fits a DiagnoserConfig for this aircraft on the fault-free data (below);
3. calibrates the thresholds gamma_1..3 on the fault-free replay ((43)-(44));
4. replays it fault free and with injected steps, ramps and a clog, through the same
   ``read_log`` + ``replay`` path as ``airspeed-fdi replay``, and prints what is detected
   and how fast (a Markdown table, also written to out/cyclone2/results.md).

Conversions (the tailsitter's body frame is that of a multicopter: the thrust axis is -z,
theta = 0 in hover and about -1.2 rad in forward flight):

* equivalent fixed-wing pitch theta_fw = theta + pi/2: the elevation of the thrust axis
  (the body x axis of a conventional aircraft, along which the pitot and (18) act) above
  the horizon; 15-30 deg in this flight, with the flight path at 0-10 deg, i.e. an angle of
  attack of about 17 deg;
* v_gps = hypot(Vnorth, Veast), psi_gps = atan2(Veast, Vnorth) (course over ground);
* n_prop = rpm / 60; h_p = -integral of Vdown (no altitude channel; field at sea level);
* no throttle and no angle of attack are logged (alpha = 0, flagged by the reader).

Configuration for the Cyclone2 (the library defaults describe the 70 kg Banshee):

* mass 1.0 kg, wing area 0.2 m^2 (0.9 m span; area estimated), propeller 8 in (0.2032 m;
  two propellers, the logged rpm stands for both, so k_T is for the pair);
* k_T0 from the hover at the start (J = 0, thrust = weight along the thrust axis:
  k_T0 = m g sin(theta_fw) / (rho n^2 d^4));
* k_T1 from the cruise propulsive power: thrust = eta_m eta_p V I / u with the ESC-motor
  efficiency eta_m = 0.87 (measured by the data set's authors) and an assumed propeller
  efficiency eta_p = 0.6, k_T = thrust / (rho n^2 d^4) regressed on J with k_T0 fixed (in
  cruise J stays near 0.6, so the force balance alone cannot separate k_T0, k_T1 and
  Theta_uu: n^2, n u and u^2 are nearly proportional);
* Theta_uu0 by least squares on the force balance (18) with (3) and (29) on the fault-free
  forward flight; it comes out positive: at 17 deg angle of attack the lift leans forward
  along the thrust axis more than the drag pulls back;
* pitot noise variance ekf_r from the sample-to-sample pitot differences; settle_time 15 s
  (the default 150 s is longer than the flight); n_max 200 rev/s (9600 rpm is logged);
  observer gain L = 1.5 1/s (the default 0.5 leaves R2 twice as wide on this aircraft);
* thresholds: the fault-free replay (15-85 s; the back-transition to hover after 85 s is
  not fixed-wing flight and is not replayed) run with the alarm off, each statistic fitted
  by the Weibull law (43) and gamma_i from (44) for 0.01 false alarms per hour.  One 70 s
  flight is a thin base for a tail fit (the paper pools many flights), and this aircraft's
  residuals are smooth and slowly wandering, so the statistics and thresholds come out
  huge (1e36 .. 1e69): only their ratio to the faulty statistics matters.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from airspeed_fdi.atmosphere import G0_M_S2, isa_density
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.inject import FaultSpec
from airspeed_fdi.logs.plot import plot_replay
from airspeed_fdi.logs.replay import replay, summary_text, write_result
from airspeed_fdi.logs.table import LogTelemetry, RawLog, Stream, build_table
from airspeed_fdi.thresholds import design_threshold

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("CYCLONE2_MAT", ROOT.parent / "shared/data/cyclone2/test.mat"))
TRACE = ROOT / "tests/data/cyclone2_telemetry.csv"
CREDIT = """\
Cyclone2 tailsitter forward flight, 10 Hz telemetry derived from test.mat of
tudelft/propeller_airspeed_sensor (TU Delft MAVLab),
DOI 10.4121/8bcecbac-5478-4595-b629-4378feac6dcb.
Licence CC BY 4.0 (https://creativecommons.org/licenses/by/4.0/). Changes: signals converted to SI
telemetry (theta = theta_tailsitter + pi/2, v_gps/psi_gps from Vnorth/Veast, n_prop = rpm/60,
h_p = -integral of Vdown), resampled 500 Hz -> 10 Hz by causal zero-order hold
(airspeed_fdi.logs.resample). Written by examples/replay_cyclone2.py --update-trace."""

MASS_KG = 1.0
WING_AREA_M2 = 0.2
PROP_DIAMETER_M = 8 * 0.0254
ETA_MOTOR = 0.87  # ESC-motor efficiency measured by the data set's authors
ETA_PROP = 0.6  # assumed propeller efficiency in cruise
HOVER_S = (0.0, 3.5)  # the hover before the transition
FORWARD_S = (8.0, 84.0)  # forward flight used for fitting
SETTLE_S = 15.0  # diagnosis starts here (the estimators converge first)
STOP_S = 85.0  # the back-transition to hover after this is not fixed-wing flight
OBSERVER_GAIN = 1.5  # L of (32): halves R2's fault-free spread here against the default 0.5
P_FALSE_ALARM_PER_HOUR = 0.01


# ----------------------------------------------------------------------------- conversion
def load_cyclone2(path: Path = DATA) -> tuple[RawLog, dict[str, np.ndarray]]:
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


def convert(csv_path: Path, data: Path = DATA) -> tuple[LogTelemetry, dict[str, np.ndarray]]:
    """Write the 10 Hz telemetry CSV and return it as read back by ``read_log``."""
    raw, extra = load_cyclone2(data)
    table = build_table(raw, data)  # causal ZOH 500 Hz -> 10 Hz (hover pitch is dropped)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(csv_path, comment=CREDIT, only_logged=True)
    return read_log(csv_path), extra


# ----------------------------------------------------------------------------- calibration
def _smooth(x: np.ndarray, width: int = 10) -> np.ndarray:
    """Centred moving average (for fitting only, not for the diagnosis)."""
    good = np.isfinite(x)
    k = np.ones(width) / width
    num = np.convolve(np.where(good, x, 0.0), k, mode="same")
    den = np.convolve(good.astype(float), k, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0.99, num / den, np.nan)


def fit_config(log: LogTelemetry, extra: dict[str, np.ndarray]) -> tuple[DiagnoserConfig,
                                                                            dict[str, float]]:
    """The Cyclone2 configuration fitted on its fault-free data (see the module docstring)."""
    tel = log.telemetry
    t = tel["time"]
    raw_t = extra["t"]
    # k_T0 from the hover: thrust = m g sin(theta_fw) at J = 0
    hover = (raw_t >= HOVER_S[0]) & (raw_t < HOVER_S[1])
    mat = load_cyclone2()[0].streams
    theta_h = mat["theta"].x[hover]
    n_h = mat["n_prop"].x[hover]
    rho0 = float(isa_density(0.0))
    k_t0 = float(np.mean(MASS_KG * G0_M_S2 * np.sin(theta_h) / (rho0 * n_h**2
                                                               * PROP_DIAMETER_M**4)))
    # forward flight, smoothed for differentiation
    u = _smooth(tel["v_pitot"])
    du = np.gradient(u, log.dt)
    theta = _smooth(tel["theta"])
    n = _smooth(tel["n_prop"])
    rho = isa_density(np.clip(tel["h_p"], -100.0, 2000.0))
    power = _smooth(np.interp(t + log.report.t0_log_s, raw_t, extra["power_w"]))
    use = (t >= FORWARD_S[0]) & (t < FORWARD_S[1]) & np.isfinite(u + du + theta + n + power)
    d = PROP_DIAMETER_M
    # k_T1: thrust from propulsive power, k_T = k_T0 + k_T1 J through the hover k_T0
    thrust = ETA_MOTOR * ETA_PROP * power / np.maximum(u, 1.0)
    k_t = thrust / (rho * n**2 * d**4)
    J = u / (n * d)
    k_t1 = float(np.sum((k_t[use] - k_t0) * J[use]) / np.sum(J[use] ** 2))
    # Theta_uu: (18) m (du + g sin theta) = T_nn n^2 + T_nu n u + 1/2 rho S u^2 Theta_uu
    y = MASS_KG * (du + G0_M_S2 * np.sin(theta)) - rho * (k_t0 * d**4 * n**2
                                                          + k_t1 * d**3 * n * u)
    x = 0.5 * rho * WING_AREA_M2 * u**2
    theta_uu = float(np.sum(y[use] * x[use]) / np.sum(x[use] ** 2))
    force_rms = float(np.sqrt(np.mean((y[use] - theta_uu * x[use]) ** 2)))
    v = tel["v_pitot"][use]
    ekf_r = float(np.var(np.diff(v)) / 2.0)
    config = DiagnoserConfig().replace(
        mass=MASS_KG, wing_area=WING_AREA_M2, prop_diameter=PROP_DIAMETER_M,
        k_t0=k_t0, k_t1=k_t1, theta_uu0=theta_uu, n_max=200.0, u_max=30.0,
        ekf_r=max(ekf_r, 0.01), settle_time=SETTLE_S, v_max=60.0,
        ekf_p0_wind_speed=4.0, observer_gain=OBSERVER_GAIN)
    fit = {"k_t0": k_t0, "k_t1": k_t1, "J_zero_thrust": -k_t0 / k_t1, "theta_uu0": theta_uu,
           "force_rms_n": force_rms, "ekf_r": ekf_r, "mean_J": float(np.mean(J[use])),
           "mean_thrust_n": float(np.mean(thrust[use]))}
    return config, fit


def calibrate_thresholds(log: LogTelemetry, config: DiagnoserConfig,
                         p_hour: float = P_FALSE_ALARM_PER_HOUR) -> DiagnoserConfig:
    """gamma_1..3 from the fault-free replay: Weibull fit (43) of the settled statistics,
    threshold (44) for ``p_hour`` false alarms per hour."""
    free = config.replace(gamma1=1e300, gamma2=1e300, gamma3=1e300)
    out = replay(log, free).outputs
    t = log.telemetry["time"]
    settled = (t > config.settle_time + config.glrt_window * log.dt) & out["input_ok"]
    gammas = {}
    for i in (1, 2, 3):
        g = np.asarray(out[f"g{i}"], float)[settled]
        g = g[np.isfinite(g) & (g > 0)]
        gammas[f"gamma{i}"] = max(design_threshold([g], p_hour, log.dt).gamma, 1.0)
    return config.replace(**gammas)


# ----------------------------------------------------------------------------- runs
#: the cases drawn (figures) and summarised one by one
CASES = [
    None,
    FaultSpec("step", 35.0, amplitude=5.0),
    FaultSpec("step", 35.0, amplitude=-5.0),
    FaultSpec("ramp", 45.0, amplitude=5.0, slope=0.35),
    FaultSpec("clog", 30.0, tau_s=5.0),
]
#: the sweep: each fault at each onset
SWEEP_FAULTS = [("step", 5.0, 0.0), ("step", -5.0, 0.0), ("step", 8.0, 0.0),
                ("step", -8.0, 0.0), ("step", 3.0, 0.0), ("ramp", 5.0, 0.35),
                ("ramp", 7.5, 0.5)]
SWEEP_ONSETS = (25.0, 35.0, 45.0, 55.0, 65.0)
FIGURES = ("cyclone2_fault_free", "cyclone2_step+5@35", "cyclone2_ramp+5x0.35@45")


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def run_cases(log: LogTelemetry, config: DiagnoserConfig, out: Path,
              figures: Path | None = None) -> list[str]:
    """Replay, draw and summarise each of CASES (and draw three of them, smaller, into
    ``figures``); returns a Markdown table."""
    rows = ["| case | alarm after onset [s] | isolated as | first crossing g1 / g2 / g3 "
            "after onset [s] | alarms before onset |", "|---|---|---|---|---|"]
    for fault in CASES:
        res = replay(log, config, fault)
        stem = "cyclone2_" + (fault.slug if fault else "fault_free")
        write_result(res, out, stem)
        if figures is not None and stem in FIGURES:
            figures.mkdir(parents=True, exist_ok=True)
            plot_replay(res, figures / f"{stem}.png", dpi=72)
        s = res.summary
        print(f"--- {fault.label if fault else 'fault free'}")
        print("\n".join("  " + line for line in summary_text(s).splitlines()))
        if fault is None:
            rows.append(f"| fault free | {len(s['alarms'])} alarm(s) | - | - | - |")
            continue
        f = s["fault"]
        cross = " / ".join(_fmt(v) for v in f["first_crossing_delay_s"].values())
        rows.append(f"| {fault.label} | {_fmt(f['delay_s']) if f['detected'] else 'missed'} "
                    f"| {f['isolated_as'] or '-'} | {cross} | "
                    f"{s['false_alarms_before_onset']} |")
    return rows


def run_sweep(log: LogTelemetry, config: DiagnoserConfig) -> list[str]:
    """Detection delay [s] of each fault at each onset (Markdown; '-' = not detected)."""
    head = " | ".join(f"T_f = {t:g} s" for t in SWEEP_ONSETS)
    rows = [f"| fault | {head} |", "|---" * (len(SWEEP_ONSETS) + 1) + "|"]
    for kind, amp, slope in SWEEP_FAULTS:
        cells = []
        for onset in SWEEP_ONSETS:
            fault = FaultSpec(kind, onset, amplitude=amp, slope=slope)
            s = replay(log, config, fault).summary
            f = s["fault"]
            cell = _fmt(f["delay_s"]) if f["detected"] else "-"
            if f["detected"] and f["fault_code"] != 1:
                cell += f" ({f['isolated_as']})"
            cells.append(cell)
        label = f"step {amp:+g} m/s" if kind == "step" else f"ramp {amp:+g} m/s, {slope} m/s^2"
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DATA, help="path of the Cyclone2 test.mat")
    ap.add_argument("--out", type=Path, default=ROOT / "out/cyclone2")
    ap.add_argument("--update-trace", action="store_true",
                    help=f"rewrite the regression trace {TRACE.relative_to(ROOT)}")
    ap.add_argument("--figures", type=Path, default=None,
                    help="also draw three cases (72 dpi) into this folder, e.g. docs/logs")
    args = ap.parse_args(argv)
    if not args.data.is_file():
        print(f"replay_cyclone2: {args.data} not found (set CYCLONE2_MAT or --data)",
              file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "cyclone2_telemetry.csv"
    log, extra = convert(csv_path, args.data)
    print(log.report.text())
    if args.update_trace:
        TRACE.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(csv_path, TRACE)
        print(f"regression trace written: {TRACE} ({TRACE.stat().st_size // 1024} KB)")
    config, fit = fit_config(log, extra)
    print("fitted on the fault-free flight: " + ", ".join(f"{k} = {v:.4g}"
                                                           for k, v in fit.items()))
    replayed = log.window(None, STOP_S)
    config = calibrate_thresholds(replayed, config)
    print(f"thresholds for {P_FALSE_ALARM_PER_HOUR} false alarms/h: gamma1 = "
          f"{config.gamma1:.4g}, gamma2 = {config.gamma2:.4g}, gamma3 = {config.gamma3:.4g}")
    config.to_toml(args.out / "cyclone2_config.toml")
    cases = run_cases(replayed, config, args.out, args.figures)
    sweep = run_sweep(replayed, config)
    text = "\n".join(cases) + "\n\nDetection delay [s] by onset:\n\n" + "\n".join(sweep)
    (args.out / "results.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
