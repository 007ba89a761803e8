"""Fault profiles and their effect on sensors and propulsion.

Pitot faults added to the reading, as the paper adds them to recorded data
(v*_pitot = v_pitot + f):

    step (45)   f = 0 for t < T_f,  f = A_s for t >= T_f
    ramp (46)   f = 0 for t < T_f,  f = s_r (t - T_f) on [T_f, T_f + A_r/s_r],  f = A_r after
                ((46) prints s_r t; the ramp that is continuous at T_f, s_r (t - T_f), is meant)
    icing       under-reading growing at ``rate`` to ``magnitude`` (m/s), held until
                onset + duration_s, then back to zero linearly over recovery_s
    spikes      from onset for duration_s: each sample with ``probability`` a spike of
                +-magnitude or (one in two) a dropout to 0 m/s

Pitot clogging is physical, in the pneumatic line (:mod:`airspeed_fdi.plant.sensors`): the
inlet closes linearly over ``duration_s`` after onset, trapping the total pressure; the trapped
pressure leaks to the static side with time constant ``time_constant_s`` (0 = sealed). The
reading then no longer follows airspeed but follows altitude (static pressure) and the leak.

GPS: ``gps_bias`` adds ``magnitude`` m/s to v_gps, ``gps_course`` adds ``magnitude`` rad to
psi_gps (step, or ramp at ``rate`` as (46)). Propulsion: ``thrust_loss`` scales k_T by
(1 - magnitude); ``prop_damage`` scales k_T by (1 - magnitude) and k_Q by (1 - 0.6 magnitude)
(a lost blade tip unloads the shaft too); ``engine_failure`` cuts engine torque to zero
(over ``duration_s`` if given). Ramps at ``rate`` (1/s) apply to the propulsion faults too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airspeed_fdi.params import param

FAULT_TYPES = ("none", "pitot_step", "pitot_ramp", "pitot_clog", "icing", "pitot_spikes",
               "gps_bias", "gps_course", "thrust_loss", "prop_damage", "engine_failure")
PITOT_FAULTS = ("pitot_step", "pitot_ramp", "pitot_clog", "icing", "pitot_spikes")
PROPULSION_FAULTS = ("thrust_loss", "prop_damage", "engine_failure")


@dataclass(frozen=True)
class FaultSpec:
    """One fault of a scenario; which fields matter depends on ``type`` (see module doc)."""

    type: str = param("none", "", "fault type", choices=FAULT_TYPES)
    onset_s: float = param(0.0, "s", "fault onset time T_f", lo=0.0)
    magnitude: float = param(0.0, "m/s | rad | 1", "A_s, A_r, icing depth, spike size, "
                             "GPS bias, or fraction lost (propulsion)")
    rate: float = param(0.0, "m/s2 | rad/s | 1/s", "ramp slope s_r (0 = step)", lo=0.0)
    duration_s: float = param(0.0, "s", "icing: until recovery; spikes: window; clog: "
                              "closing time; 0 = default", lo=0.0)
    recovery_s: float = param(60.0, "s", "icing: time to recover", lo=0.0)
    time_constant_s: float = param(0.0, "s", "clog: leak of trapped pressure (0 = sealed)",
                                   lo=0.0)
    probability: float = param(0.01, "1", "spikes: probability per sample", lo=0.0, hi=1.0)


def step_profile(t: float, onset: float, amplitude: float) -> float:
    """(45) f = 0 for t < T_f, A_s for t >= T_f."""
    return amplitude if t >= onset else 0.0


def ramp_profile(t: float, onset: float, amplitude: float, slope: float) -> float:
    """(46) f = 0 before T_f, s_r (t - T_f) until |f| = |A_r|, then A_r."""
    if t < onset:
        return 0.0
    if slope <= 0.0:
        return amplitude
    f = slope * (t - onset)
    return amplitude if f >= abs(amplitude) else (f if amplitude >= 0.0 else -f)


def icing_profile(t: float, onset: float, depth: float, rate: float, hold_s: float,
                  recovery_s: float) -> float:
    """Under-reading [m/s] (<= 0): grows at ``rate`` to ``depth``, recovers after hold_s."""
    if t < onset:
        return 0.0
    t_rec = onset + hold_s
    if t < t_rec:
        return -ramp_profile(t, onset, abs(depth), rate)
    at_rec = -ramp_profile(t_rec, onset, abs(depth), rate)
    if recovery_s <= 0.0 or t >= t_rec + recovery_s:
        return 0.0
    return at_rec * (1.0 - (t - t_rec) / recovery_s)


class Faults:
    """The scenario's fault applied sample by sample (picklable: spec + Generator)."""

    def __init__(self, spec: FaultSpec, flight_duration: float, rng: np.random.Generator):
        self.spec = spec
        self.type = spec.type
        self.rng = rng
        dur = spec.duration_s
        if spec.type == "pitot_spikes":
            self.end = spec.onset_s + dur if dur > 0 else flight_duration + 1.0
        elif spec.type == "icing":
            self.end = spec.onset_s + dur + spec.recovery_s
        else:
            self.end = float("inf")
        self.clog_close_s = dur if dur > 0 else 30.0

    def active(self, t: float) -> bool:
        """Truth flag: the fault is present (onset reached and not recovered)."""
        return self.type != "none" and self.spec.onset_s <= t < self.end

    def pitot_line(self, t: float) -> tuple[float, float]:
        """(inlet open fraction, leak rate [1/s]) of the pitot line (clogging)."""
        s = self.spec
        if self.type != "pitot_clog" or t < s.onset_s:
            return 1.0, 0.0
        frac = max(0.0, 1.0 - (t - s.onset_s) / self.clog_close_s)
        leak = 1.0 / s.time_constant_s if s.time_constant_s > 0 else 0.0
        return frac, leak

    def pitot_additive(self, t: float, reading: float) -> float:
        """Faulty pitot reading from the (quantised) healthy-line reading at time ``t``."""
        s = self.spec
        if self.type == "pitot_step":
            return reading + step_profile(t, s.onset_s, s.magnitude)
        if self.type == "pitot_ramp":
            return reading + ramp_profile(t, s.onset_s, s.magnitude, s.rate)
        if self.type == "icing":
            return reading + icing_profile(t, s.onset_s, s.magnitude, s.rate, s.duration_s,
                                           s.recovery_s)
        if self.type == "pitot_spikes" and self.active(t):
            u = self.rng.random()
            if u < s.probability:
                if u < 0.5 * s.probability:
                    return 0.0
                return reading + (s.magnitude if self.rng.random() < 0.5 else -s.magnitude)
        return reading

    def gps(self, t: float, v_gps: float, psi_gps: float) -> tuple[float, float]:
        s = self.spec
        if self.type == "gps_bias":
            return max(v_gps + ramp_profile(t, s.onset_s, s.magnitude, s.rate), 0.0), psi_gps
        if self.type == "gps_course":
            return v_gps, psi_gps + ramp_profile(t, s.onset_s, s.magnitude, s.rate)
        return v_gps, psi_gps

    def propulsion(self, t: float) -> tuple[float, float, float]:
        """(k_T scale, k_Q scale, engine torque scale) at time ``t``."""
        s = self.spec
        if self.type not in ("thrust_loss", "prop_damage", "engine_failure") \
                or t < s.onset_s:
            return 1.0, 1.0, 1.0
        if self.type == "engine_failure":
            if s.duration_s > 0:
                return 1.0, 1.0, max(0.0, 1.0 - (t - s.onset_s) / s.duration_s)
            return 1.0, 1.0, 0.0
        loss = ramp_profile(t, s.onset_s, s.magnitude, s.rate)
        if self.type == "thrust_loss":
            return 1.0 - loss, 1.0, 1.0
        return 1.0 - loss, 1.0 - 0.6 * loss, 1.0
