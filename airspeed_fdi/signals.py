"""Names, units and descriptions of the signals that cross module and FMU boundaries.

The diagnoser's inputs are the telemetry names the simulator, the log readers and the FMUs
share; its outputs are the record fields of :meth:`airspeed_fdi.Diagnoser.step`.  Every other
module takes its names from here, so a master can wire FMUs by name.
"""

from __future__ import annotations

from typing import NamedTuple

from airspeed_fdi.faults import FAULT_CODE_DESCRIPTION


class Signal(NamedTuple):
    name: str
    unit: str  #: SI unit ("" for dimensionless or Boolean/Integer)
    kind: str  #: "Real", "Boolean" or "Integer"
    description: str


DIAGNOSER_INPUTS: tuple[Signal, ...] = (
    Signal("v_pitot", "m/s", "Real", "airspeed measured by the pitot tube"),
    Signal("v_gps", "m/s", "Real", "ground speed from GPS"),
    Signal("psi_gps", "rad", "Real", "course over ground from GPS"),
    Signal("theta", "rad", "Real", "pitch angle from the IMU"),
    Signal("n_prop", "1/s", "Real", "propeller shaft speed"),
    Signal("alpha", "rad", "Real", "angle-of-attack estimate of the autopilot"),
    Signal("h_p", "m", "Real", "pressure altitude"),
    Signal("gps_valid", "", "Boolean", "GPS fix valid"),
)

DIAGNOSER_OUTPUTS: tuple[Signal, ...] = (
    Signal("r1", "m/s", "Real", "R1 (17): pitot minus GPS+wind airspeed (EKF innovation)"),
    Signal("r2", "m/s", "Real", "R2 (37): pitot minus thrust-observer airspeed"),
    Signal("r3", "m/s", "Real", "R3 (38): GPS+wind airspeed minus thrust airspeed"),
    Signal("g1", "1", "Real", "GLRT statistic L_G (42) on R1 (v2: largest detector "
           "statistic over its threshold, 1 = threshold)"),
    Signal("g2", "1", "Real", "GLRT statistic L_G (42) on R2 (v2: largest detector "
           "statistic over its threshold, 1 = threshold)"),
    Signal("g3", "1", "Real", "GLRT statistic L_G (42) on R3 (v2: largest detector "
           "statistic over its threshold, 1 = threshold)"),
    Signal("r4", "1", "Real", "return-to-normal test quantity R4 (48), max over R1 and R2"),
    Signal("alarm", "", "Boolean", "latched fault alarm"),
    Signal("fault_code", "", "Integer", FAULT_CODE_DESCRIPTION),
    Signal("adaptation_hold", "", "Boolean", "estimators on hold (open loop)"),
    Signal("normal_restored", "", "Boolean", "return to normal confirmed after an alarm"),
    Signal("wind_speed", "m/s", "Real", "estimated wind speed v_w"),
    Signal("wind_dir", "rad", "Real", "estimated wind direction psi_w (towards which it blows)"),
    Signal("pitot_scale", "1", "Real", "estimated pitot scale factor a of (6)"),
    Signal("u_hat", "m/s", "Real", "thrust observer's forward-speed estimate"),
    Signal("theta_uu", "1", "Real", "adapted aerodynamic parameter Theta_uu"),
    Signal("v_gps2air", "m/s", "Real", "airspeed from GPS ground speed and estimated wind"),
    Signal("v_thrust", "m/s", "Real", "airspeed expected from the propeller thrust"),
    Signal("d1", "", "Boolean", "R1's own decision: g1 >= gamma1 (H1)"),
    Signal("d2", "", "Boolean", "R2's own decision: g2 >= gamma2 (H1)"),
    Signal("d3", "", "Boolean", "R3's own decision: g3 >= gamma3 (H1)"),
    Signal("input_ok", "", "Boolean", "this sample's inputs were finite and physical"),
    # diagnoser v2 (docs/v2-design.md); for detection = "paper": 1, 0, 0, false, 0, 0, 0
    Signal("turbulence_factor", "1", "Real", "floating thresholds: every v2 threshold is "
           "currently raised x this factor (>= 1) by the on-line gust intensity"),
    Signal("isolation_confidence", "1", "Real", "|cos| margin of the isolated fault's ray "
           "(to the mean residual vector since the alarm) over the best ray of another "
           "fault (0..1); 0 with no alarm"),
    Signal("g_clog", "1", "Real", "clog channel statistic (variance drop of the pitot "
           "against GPS), 1 = calibrated threshold"),
    Signal("d_clog", "", "Boolean", "clog channel's own decision: g_clog >= gamma_clog"),
    Signal("fault_size_r1", "m/s", "Real", "fault size on R1 estimated by its strongest "
           "detector"),
    Signal("fault_size_r2", "m/s", "Real", "fault size on R2 estimated by its strongest "
           "detector"),
    Signal("fault_size_r3", "m/s", "Real", "fault size on R3 estimated by its strongest "
           "detector"),
)

#: telemetry the simulator and log readers provide (the diagnoser's inputs plus these)
TELEMETRY_EXTRA: tuple[Signal, ...] = (
    Signal("time", "s", "Real", "time since start of record"),
    Signal("throttle", "1", "Real", "throttle command, 0..1"),
)

INPUT_NAMES: tuple[str, ...] = tuple(s.name for s in DIAGNOSER_INPUTS)
OUTPUT_NAMES: tuple[str, ...] = tuple(s.name for s in DIAGNOSER_OUTPUTS)
TELEMETRY_NAMES: tuple[str, ...] = ("time", *INPUT_NAMES, "throttle")
BY_NAME: dict[str, Signal] = {s.name: s for s in DIAGNOSER_INPUTS + DIAGNOSER_OUTPUTS
                              + TELEMETRY_EXTRA}
