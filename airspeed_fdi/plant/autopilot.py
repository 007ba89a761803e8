"""Autopilot: square-pattern waypoint tracking, altitude hold, airspeed hold on the pitot.

Runs once per telemetry sample on MEASURED signals (GPS position/course, pressure altitude,
pitot airspeed), like the Banshee's avionics:

    guidance   straight lines between waypoints (Beard & McLain's vector field):
               chi_d = chi_leg - chi_inf (2/pi) atan(k_path e_y), switch one turn radius early
    course     phi_c = atan(k_chi wrap(chi_d - chi_gps) v_gps / g), |phi_c| <= phi_max
    altitude   gamma_c = k_h (h_c - h_p),  |gamma_c| <= gamma_max
    speed      delta_T = delta_trim + K_p e + K_i int e,  e = V_c - v_pitot_filtered,
               anti-windup by clamping; fail-safe (speed_hold_enable false): delta_T fixed
    schedule   roll-loop gain k = (V_design / v_pitot)^2 (dynamic-pressure scheduling);
               in fail-safe the schedule uses V_design (no pitot), the "less agile" mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from airspeed_fdi.params import param

PATTERNS = ("square",)


@dataclass(frozen=True)
class ControlGains:
    """Autopilot gains and limits of the aircraft (``models/<aircraft>.toml [control]``)."""

    bank_max: float = param(unit="rad", description="bank limit phi_max", lo=0.0, hi=1.2,
                            strict_lo=True)
    gamma_max: float = param(unit="rad", description="flight-path angle limit", lo=0.0,
                             hi=0.5, strict_lo=True)
    k_course: float = param(unit="1/s", description="course-to-turn-rate gain k_chi", lo=0.0,
                            strict_lo=True)
    k_path: float = param(unit="1/m", description="cross-track gain k_path", lo=0.0)
    chi_inf: float = param(unit="rad", description="approach angle far from the line",
                           lo=0.0, hi=1.57)
    k_altitude: float = param(unit="rad/m", description="altitude gain k_h", lo=0.0)
    tau_gamma: float = param(unit="s", description="flight-path (pitch) loop time constant",
                             lo=0.0, strict_lo=True)
    load_factor_max: float = param(unit="1", description="normal load factor limit of the "
                                   "pitch loop", lo=1.0, strict_lo=True)
    k_phi: float = param(unit="1/s", description="roll loop: aileron per bank error", lo=0.0)
    k_p: float = param(unit="1", description="roll loop: aileron per roll rate", lo=0.0)
    speed_kp: float = param(unit="1/(m/s)", description="throttle per airspeed error", lo=0.0)
    speed_ki: float = param(unit="1/(m s)", description="throttle per integrated error",
                            lo=0.0)
    speed_filter_s: float = param(unit="s", description="low-pass on v_pitot for the speed "
                                  "loop", lo=0.0)
    schedule_v_min: float = param(unit="m/s", description="lowest airspeed used in the gain "
                                  "schedule", lo=0.0, strict_lo=True)


@dataclass(frozen=True)
class AutopilotSpec:
    """Scenario commands for the autopilot."""

    airspeed_cmd: float = param(50.0, "m/s", "commanded airspeed V_c", lo=20.0, hi=90.0)
    altitude_cmd: float = param(300.0, "m", "commanded altitude h_c", lo=30.0, hi=6000.0)
    pattern: str = param("square", "", "waypoint pattern", choices=PATTERNS)
    side_length: float = param(3000.0, "m", "side of the square pattern", lo=200.0)
    center_north: float = param(0.0, "m", "pattern centre, north")
    center_east: float = param(0.0, "m", "pattern centre, east")
    clockwise: bool = param(True, "", "fly the square clockwise (right turns)")
    failsafe_throttle: float | None = param(None, "1", "fixed throttle of the fail-safe "
                                            "mode (default: trim throttle)", lo=0.0, hi=1.0)


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def square_waypoints(spec: AutopilotSpec) -> list[tuple[float, float]]:
    """Corners (north, east) of the square, in flying order."""
    h = 0.5 * spec.side_length
    cn, ce = spec.center_north, spec.center_east
    corners = [(cn + h, ce - h), (cn + h, ce + h), (cn - h, ce + h), (cn - h, ce - h)]
    return corners if spec.clockwise else corners[::-1]


class Autopilot:
    """Discrete autopilot state (waypoint index, speed integrator, filtered airspeed)."""

    def __init__(self, spec: AutopilotSpec, gains: ControlGains, trim_throttle: float,
                 design_airspeed: float, dt: float, g: float) -> None:
        self.spec = spec
        self.k = gains
        self.dt = dt
        self.g = g
        self.v_design = design_airspeed
        self.trim_throttle = trim_throttle
        self.failsafe_throttle = (trim_throttle if spec.failsafe_throttle is None
                                  else spec.failsafe_throttle)
        self.waypoints = square_waypoints(spec)
        self.wp = 0  #: index of the waypoint flown towards
        self.integral = 0.0
        self.v_filt = spec.airspeed_cmd
        self.turn_radius = spec.airspeed_cmd**2 / (g * math.tan(gains.bank_max))

    def start_leg(self, north: float, east: float) -> None:
        """Pick the leg whose line passes nearest the start position (fly towards its end)."""
        best, best_d = 0, float("inf")
        for i in range(len(self.waypoints)):
            a, b = self.waypoints[i - 1], self.waypoints[i]
            d = _distance_to_segment(north, east, a, b)
            if d < best_d:
                best, best_d = i, d
        self.wp = best

    def guidance(self, north: float, east: float) -> float:
        """Desired course chi_d [rad] on the current leg; switches legs near the corner."""
        a = self.waypoints[self.wp - 1]
        b = self.waypoints[self.wp]
        leg_n, leg_e = b[0] - a[0], b[1] - a[1]
        leg_len = math.hypot(leg_n, leg_e)
        qn, qe = leg_n / leg_len, leg_e / leg_len
        along = (north - a[0]) * qn + (east - a[1]) * qe
        if along >= leg_len - self.turn_radius:
            self.wp = (self.wp + 1) % len(self.waypoints)
            return self.guidance_on_leg(north, east)
        return self._course(north, east, a, qn, qe)

    def guidance_on_leg(self, north: float, east: float) -> float:
        a = self.waypoints[self.wp - 1]
        b = self.waypoints[self.wp]
        leg_n, leg_e = b[0] - a[0], b[1] - a[1]
        leg_len = math.hypot(leg_n, leg_e)
        return self._course(north, east, a, leg_n / leg_len, leg_e / leg_len)

    def _course(self, north: float, east: float, a: tuple[float, float], qn: float,
                qe: float) -> float:
        chi_leg = math.atan2(qe, qn)
        e_y = -qe * (north - a[0]) + qn * (east - a[1])
        return chi_leg - self.k.chi_inf * (2.0 / math.pi) * math.atan(self.k.k_path * e_y)

    def command(self, v_pitot: float, h_p: float, v_gps: float, psi_gps: float,
                north: float, east: float, speed_hold: bool) -> tuple[float, float, float,
                                                                      float]:
        """(gamma_c, phi_c, throttle_c, roll-gain schedule) from this sample's measurements."""
        k = self.k
        chi_d = self.guidance(north, east)
        turn_rate = k.k_course * wrap_pi(chi_d - psi_gps)
        phi_c = math.atan(turn_rate * max(v_gps, 10.0) / self.g)
        phi_c = min(max(phi_c, -k.bank_max), k.bank_max)
        gamma_c = min(max(k.k_altitude * (self.spec.altitude_cmd - h_p), -k.gamma_max),
                      k.gamma_max)
        if k.speed_filter_s > 0.0:
            self.v_filt += (v_pitot - self.v_filt) * (1.0 - math.exp(-self.dt /
                                                                     k.speed_filter_s))
        else:
            self.v_filt = v_pitot
        if speed_hold:
            err = self.spec.airspeed_cmd - self.v_filt
            base = self.trim_throttle + k.speed_kp * err
            new_int = self.integral + k.speed_ki * err * self.dt
            thr = base + new_int
            # anti-windup: integrate only while unsaturated or when it unwinds
            if (thr < 1.0 or err < 0.0) and (thr > 0.0 or err > 0.0):
                self.integral = new_int
            thr = min(max(base + self.integral, 0.0), 1.0)
            v_sched = max(self.v_filt, k.schedule_v_min)
        else:
            thr = self.failsafe_throttle
            v_sched = self.v_design
        sched = (self.v_design / v_sched) ** 2
        return gamma_c, phi_c, thr, sched


def _distance_to_segment(n: float, e: float, a: tuple[float, float],
                         b: tuple[float, float]) -> float:
    dn, de = b[0] - a[0], b[1] - a[1]
    L2 = dn * dn + de * de
    s = min(max(((n - a[0]) * dn + (e - a[1]) * de) / L2, 0.0), 1.0)
    return math.hypot(n - a[0] - s * dn, e - a[1] - s * de)
