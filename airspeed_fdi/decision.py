"""Decision logic of Sections VIII and IX: hold, alarm, isolation and return to normal.

Per sample the logic takes the three GLRT statistics g1..g3 and the residuals R1, R2 with their
least-squares slopes, and decides

* **hold** (Section VIII): estimator *i* is put on hold (open loop, no adaptation) while its
  statistic is at or above ``hold_fraction * gamma_i``, and for as long as an alarm is latched;
* **alarm**: the paper's rule raises it when both R1 and R2 have decided H1 (``g_i >= gamma_i``)
  within the same *suspicion episode* (the stretch during which some statistic stays at or
  above its hold level, so the detectors need not cross their thresholds on the same sample);
  ``alarm_rule = "two_of_three"`` raises it when any two of R1..R3 have;
* **isolation** by the column signatures of Table II, frozen at the alarm onset, while R3 is
  still independent of the faulty reading (Section VII): pitot = {R1, R2}, GPS/wind = {R1, R3},
  propulsion/thrust model = {R2, R3}, anything else undetermined; or (``"direction"``) by
  matching the signed residual offsets with the fault directions of the same table, which
  tolerates the part of a slow fault that the estimators absorbed before they were held;
* **innovation gates** (:class:`InnovationGates`): the estimators skip a sample whose
  innovation is outside its gate, until ``gate_timeout`` s of rejection without a hold open
  the gates again (re-acquisition); **settling** (:func:`detecting`): the detectors are not
  fed before ``settle_time`` (Section VIII-E); each channel's own decision ``d_i``
  (:func:`channel_decisions`);
* **return to normal** (Section IX): the alarm stays latched until R4 (48) <= 1 and H0 of all
  three GLRTs have held together for ``reset_confirm_time`` seconds.  A residual that crosses
  zero quickly has a large slope, so R4 > 1 there and the alarm is not reset.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np

from airspeed_fdi.faults import (  # noqa: F401 - re-exported: the codes' old home
    FAULT_GPS_WIND,
    FAULT_NONE,
    FAULT_PITOT,
    FAULT_PROPULSION,
    FAULT_UNDETERMINED,
)

#: Table II signatures: set of residuals that fire -> fault code
SIGNATURES: dict[frozenset[int], int] = {
    frozenset({1, 2}): FAULT_PITOT,
    frozenset({1, 3}): FAULT_GPS_WIND,
    frozenset({2, 3}): FAULT_PROPULSION,
}


#: fault directions in (R1, R2, R3) for an additive error on one airspeed: a pitot error f
#: moves R1 and R2 by +f; a GPS/wind error e on v_gps2air moves R1 by -e and R3 by +e; a
#: thrust-model error e on v_thrust moves R2 and R3 by -e (Table II with signs).
DIRECTIONS: dict[int, tuple[float, float, float]] = {
    FAULT_PITOT: (1.0, 1.0, 0.0),
    FAULT_GPS_WIND: (-1.0, 0.0, 1.0),
    FAULT_PROPULSION: (0.0, -1.0, -1.0),
}
ISOLATIONS = ("table", "direction")
#: "paper": R1 and R2 both decided H1; "two_of_three": any two of R1..R3; "any": any one
#: channel (the v2 design: each detector's threshold carries its own false-alarm budget)
ALARM_RULES = ("paper", "two_of_three", "any")
#: the clog channel's number in a set of fired channels (R1..R3 are 1..3).  A clog is a
#: pitot fault: the clog channel deciding H1 is evidence for the pitot column of Table II
#: and raises the alarm under every rule.
CLOG = 4
#: |cos| below which the ray isolation calls a fault undetermined (as isolate_direction)
MIN_COS = 0.9
#: index of the absorbed-pitot ray in :func:`signature_rays`
ABSORBED_RAY = 1


def check_alarm_rule(alarm_rule: str) -> str:
    """``alarm_rule`` if it is one of :data:`ALARM_RULES`, else ValueError naming the field."""
    if alarm_rule not in ALARM_RULES:
        raise ValueError(f"alarm_rule: {alarm_rule!r} is not one of {', '.join(ALARM_RULES)}")
    return alarm_rule


def alarm_due(fired: set[int] | frozenset[int], alarm_rule: str) -> bool:
    """The alarm rule on the set of residuals (1..3) that decided H1 in one episode."""
    if CLOG in fired:
        return True
    if alarm_rule == "paper":
        return 1 in fired and 2 in fired
    if alarm_rule == "two_of_three":
        return len(fired) >= 2
    if alarm_rule == "any":
        return len(fired) >= 1
    check_alarm_rule(alarm_rule)
    return False  # pragma: no cover - check_alarm_rule raised


def combined_score(scores: np.ndarray, alarm_rule: str) -> np.ndarray:
    """The alarm rule on normalised scores ``g_i / gamma_i`` (shape (3, N), or (4, N) with
    the clog channel last): the value that reaches 1 when :func:`alarm_due` would (min of R1,
    R2 for ``"paper"``, the second largest of three for ``"two_of_three"``, the largest for
    ``"any"``; the clog row counts on its own)."""
    m = np.asarray(scores, dtype=float)
    check_alarm_rule(alarm_rule)
    if m.shape[0] == CLOG:  # a fourth row is the clog channel: it alarms on its own
        return np.maximum(combined_score(m[:3], alarm_rule), m[3])
    if alarm_rule == "paper":
        return np.minimum(m[0], m[1])
    if alarm_rule == "any":
        return np.max(m, axis=0)
    return np.sort(m, axis=0)[1]


def channel_decisions(g: tuple[float, ...], gammas: tuple[float, ...]) -> tuple[bool, ...]:
    """Each channel's own decision d_i: H1 when its statistic g_i >= gamma_i."""
    if len(g) != len(gammas):
        raise ValueError(f"g: {len(g)} statistics for {len(gammas)} thresholds")
    return tuple(map(operator.ge, g, gammas))


def channel_statistic(g: float, detectors: tuple[Any, ...], extra: list[float]) -> float:
    """A channel's statistic on the primary GLRT's scale when detectors run beside it:
    ``max(g, gamma * s_k / threshold_k)`` over the other detectors' statistics ``s_k``, so
    the channel decides H1 (and holds at ``hold_fraction``) when any detector does."""
    gamma = detectors[0].threshold
    for s, det in zip(extra, detectors[1:], strict=True):
        g = max(g, gamma * s / det.threshold)
    return g


def detecting(time: float, settle_time: float) -> bool:
    """False while the estimators settle (Section VIII-E): the detectors are not fed their
    transients before ``settle_time`` [s] of diagnoser time."""
    return time > settle_time


class InnovationGates:
    """The innovation gates of the wind EKF and the thrust observer, with re-acquisition.

    While the gates are closed (the normal state) an estimator skips a sample whose
    innovation is outside its gate; after ``timeout`` s of continuous rejection with no
    estimator on hold they are released (open) until both innovations are back inside.
    """

    def __init__(self, timeout: float) -> None:
        self.timeout = float(timeout)
        self.gated_time = 0.0  # how long the gates have rejected in a row [s]
        self.released = False  # timed out: open until the innovations are inside

    @property
    def gating(self) -> bool:
        """True when the gates apply to this sample."""
        return not self.released

    def hold_observer(self, logic_hold: bool, outside: bool) -> bool:
        """The observer runs open loop when the logic holds it or its gate rejects."""
        return logic_hold or (not self.released and outside)

    def update(self, obs_outside: bool, ekf_outside: bool, holding: bool, dt: float) -> None:
        """Advance by one sample: innovations outside their gates, any estimator held."""
        if not (obs_outside or ekf_outside):
            self.gated_time = 0.0
            self.released = False
        elif not (holding or self.released):
            self.gated_time += dt
            self.released = self.gated_time >= self.timeout


def isolate(fired: frozenset[int] | set[int]) -> int:
    """Fault code of a set of fired residuals (numbers 1..3) by the signatures of Table II."""
    if not fired:
        return FAULT_NONE
    return SIGNATURES.get(frozenset(fired), FAULT_UNDETERMINED)


def isolate_direction(offsets: tuple[float, float, float], min_cos: float = 0.9) -> int:
    """Fault code from the direction of the residual offsets (x0 of the three GLRT windows).

    The offset vector is matched, up to sign and size, with the fault directions of
    :data:`DIRECTIONS`; the best match wins when its |cosine| is at least ``min_cos``,
    otherwise the fault is undetermined.  Unlike the binary Table II test this does not need
    R3 to stay below its threshold, only to be small next to R1 and R2.
    """
    norm = math.sqrt(sum(o * o for o in offsets))
    if not norm > 0.0:
        return FAULT_UNDETERMINED
    best, best_cos = FAULT_UNDETERMINED, min_cos
    for code, d in DIRECTIONS.items():
        cos = abs(sum(o * di for o, di in zip(offsets, d, strict=True))) / (
            norm * math.sqrt(sum(di * di for di in d)))
        if cos >= best_cos:
            best, best_cos = code, cos
    return best


def signature_rays(k1: float, k2: float) -> tuple[tuple[int, tuple[float, float, float]], ...]:
    """The v2 isolation rays in (R1, R2, R3), unit length, with their fault codes.

    Table II with signs (:data:`DIRECTIONS`): pitot (1, 1, 0), GPS/wind (-1, 0, 1), thrust
    model (0, -1, -1); and the *absorbed pitot* ray (1/K1, 1/K2, 1/K2 - 1/K1): a slow pitot
    fault of rate rho is followed by the wind EKF (steady gain K1) and the thrust observer
    (K2 = L dt) with the steady lags rho/K1 on R1 and rho/K2 on R2, and R3 = R2 - R1
    (docs/v2-design.md 3c).  ``k1``, ``k2`` in (0, 1].
    """
    if not (0.0 < k1 <= 1.0 and 0.0 < k2 <= 1.0):
        raise ValueError(f"gains: the estimator gains K1, K2 must lie in (0, 1], got "
                         f"{k1!r}, {k2!r}")
    rays = [(FAULT_PITOT, DIRECTIONS[FAULT_PITOT]),
            (FAULT_PITOT, (1.0 / k1, 1.0 / k2, 1.0 / k2 - 1.0 / k1)),
            (FAULT_GPS_WIND, DIRECTIONS[FAULT_GPS_WIND]),
            (FAULT_PROPULSION, DIRECTIONS[FAULT_PROPULSION])]
    out = []
    for code, d in rays:
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        out.append((code, (d[0] / n, d[1] / n, d[2] / n)))
    return tuple(out)


def isolate_rays(sizes: tuple[float, float, float],
                 rays: tuple[tuple[int, tuple[float, float, float]], ...],
                 min_cos: float = MIN_COS, r1_normal: float = math.inf) -> tuple[int, float]:
    """(fault code, confidence) of a fault-size vector (R1, R2, R3) [m/s] by its direction.

    The ray with the largest |cos| to ``sizes`` wins (a fault may have either sign); below
    ``min_cos`` the fault is undetermined.  The confidence is that |cos| minus the largest
    |cos| of a ray of another fault code (0..1): the margin by which the decision beats the
    best competing hypothesis (two rays of the same code do not compete).  A zero vector is
    undetermined with confidence 0.

    Where |R1| exceeds ``r1_normal`` [m/s] (the R1 axis of the normal region (48)), the
    propulsion rays are no candidates and the nearer remaining ray wins without a dead zone:
    a propulsion fault leaves the pitot and the GPS-derived airspeed in agreement (R1 = 0 in
    Table II), whereas in closed loop a pitot fault adds a thrust-like part (the autopilot
    answers the wrong reading with the throttle, the held thrust model errs by as much): a
    clogging pitot's mean residual vector lies 28-33 degrees from both the pitot and the
    thrust ray (R2 = R1 + R3 holds identically, so the rays lie in one plane, 60 degrees
    apart).
    """
    s0, s1, s2 = sizes
    norm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if not norm > 0.0:
        return FAULT_UNDETERMINED, 0.0
    excluded = abs(s0) > r1_normal
    if excluded:
        min_cos = 0.0
    cos = [-1.0 if excluded and code == FAULT_PROPULSION else
           abs(s0 * d[0] + s1 * d[1] + s2 * d[2]) / norm for code, d in rays]
    best = 0
    for k in range(1, len(rays)):
        if cos[k] > cos[best]:
            best = k
    code = rays[best][0]
    rival = 0.0
    for k, (other, _) in enumerate(rays):
        if other != code and cos[k] > rival:
            rival = cos[k]
    if cos[best] < min_cos:
        return FAULT_UNDETERMINED, cos[best] - rival
    return code, cos[best] - rival


@dataclass
class Decision:
    """Outcome of one sample of :class:`DecisionLogic`."""

    alarm: bool
    fault_code: int
    hold_ekf: bool
    hold_observer: bool
    normal_restored: bool
    r4: float
    confidence: float = 0.0  #: isolation confidence (ray isolation), 0 without an alarm
    #: at the alarm onset (ray isolation): roll the wind EKF back this many samples, to its
    #: state before the earliest onset of the fired channels' detectors (0 = no roll-back)
    rollback: int = 0


class DecisionLogic:
    """Hold / alarm / isolation / return-to-normal state machine (Sections VIII, IX).

    Args:
        gammas: alarm thresholds (gamma_1, gamma_2, gamma_3) on g1..g3.
        hold_fraction: estimators are held at ``hold_fraction * gamma_i`` (paper: 0.5).
        alarm_rule: ``"paper"`` (R1 and R2) or ``"two_of_three"``.
        r_axis, rdot_axis: ellipse axes R^t [m/s] and dR^t [m/s^2] of (48).
        confirm_time: time [s] that R4 <= 1 and H0 must hold together to confirm normal.
        isolation: ``"table"`` (Table II signatures of the fired residuals, the paper) or
            ``"direction"`` (:func:`isolate_direction` on the residual offsets).
        isolation_time: for this long [s] after the alarm onset the fault code is re-evaluated
            every sample, then frozen: with the estimators on hold the residuals keep growing
            along the fault's direction, while the part of a slow fault the estimators
            absorbed before the hold stays constant (0 = frozen at the onset, the paper).
    """

    def __init__(self, gammas: tuple[float, float, float], hold_fraction: float,
                 alarm_rule: str, r_axis: float, rdot_axis: float,
                 confirm_time: float, isolation: str = "table",
                 isolation_time: float = 0.0) -> None:
        self.gammas = tuple(float(g) for g in gammas)
        self.hold_levels = tuple(hold_fraction * g for g in self.gammas)
        self.alarm_rule = check_alarm_rule(alarm_rule)
        self.r_axis = float(r_axis)
        self.rdot_axis = float(rdot_axis)
        self.confirm_time = float(confirm_time)
        if isolation not in ISOLATIONS:
            raise ValueError(f"isolation: {isolation!r} is not one of {', '.join(ISOLATIONS)}")
        self.isolation = isolation
        self.isolation_time = float(isolation_time)
        self.reset()

    def reset(self) -> None:
        """Back to the fault-free state."""
        self.alarm = False
        self.fault_code = FAULT_NONE
        self.hold_ekf = False
        self.hold_observer = False
        self.normal_restored = False
        self.fired: set[int] = set()  # residuals that decided H1 in this suspicion episode
        self.normal_time = 0.0  # how long R4 <= 1 and H0 have held together [s]
        self.alarm_time = 0.0  # time since the alarm onset [s]
        self.alarm_count = 0

    def r4(self, r1: float, r1_dot: float, r2: float, r2_dot: float) -> float:
        """(48) R4 = (R/R^t)^2 + (dR/dR^t)^2, the larger of its values on R1 and R2 (squares
        as products, correctly rounded, as the kernels and the C core)."""
        q1, q1_dot = r1 / self.r_axis, r1_dot / self.rdot_axis
        q2, q2_dot = r2 / self.r_axis, r2_dot / self.rdot_axis
        a = q1 * q1 + q1_dot * q1_dot
        b = q2 * q2 + q2_dot * q2_dot
        return a if a > b else b

    def _isolate(self, offsets: tuple[float, float, float]) -> int:
        return isolate(self.fired) if self.isolation == "table" else isolate_direction(offsets)

    def _alarm_due(self) -> bool:
        return alarm_due(self.fired, self.alarm_rule)

    def update(self, g: tuple[float, float, float], r1: float, r1_dot: float, r2: float,
               r2_dot: float, dt: float,
               offsets: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Decision:
        """Advance one sample with statistics ``g`` = (g1, g2, g3), residuals and slopes.

        ``offsets`` are the windows' location estimates x0 of R1..R3 [m/s], used by the
        ``"direction"`` isolation.
        """
        g1, g2, g3 = g
        gamma1, gamma2, gamma3 = self.gammas
        r4 = self.r4(r1, r1_dot, r2, r2_dot)
        if not self.alarm:
            # Section VIII: hold each estimator at hold_fraction * gamma_i.
            self.hold_ekf = g1 >= self.hold_levels[0]
            self.hold_observer = g2 >= self.hold_levels[1]
            suspicious = self.hold_ekf or self.hold_observer or g3 >= self.hold_levels[2]
            if suspicious:
                for i, (gi, gamma) in enumerate(((g1, gamma1), (g2, gamma2), (g3, gamma3)), 1):
                    if gi >= gamma:
                        self.fired.add(i)
            else:
                self.fired.clear()  # the suspicion episode ended without an alarm
            if self._alarm_due():
                self.alarm = True
                self.alarm_count += 1
                self.normal_restored = False
                self.fault_code = self._isolate(offsets)
                self.hold_ekf = self.hold_observer = True
                self.normal_time = 0.0
                self.alarm_time = 0.0
        else:
            self.alarm_time += dt
            if self.alarm_time <= self.isolation_time:
                for i, (gi, gamma) in enumerate(((g1, gamma1), (g2, gamma2), (g3, gamma3)), 1):
                    if gi >= gamma:
                        self.fired.add(i)
                self.fault_code = self._isolate(offsets)
            # Section IX: confirm return to normal by R4 <= 1 together with H0 of all GLRTs.
            h0 = g1 < gamma1 and g2 < gamma2 and g3 < gamma3
            self.normal_time = self.normal_time + dt if (r4 <= 1.0 and h0) else 0.0
            if self.normal_time >= self.confirm_time:
                self.alarm = False
                self.fault_code = FAULT_NONE
                self.hold_ekf = self.hold_observer = False
                self.normal_restored = True
                self.fired.clear()
                self.normal_time = 0.0
        return Decision(self.alarm, self.fault_code, self.hold_ekf, self.hold_observer,
                        self.normal_restored, r4)


class RayDecisionLogic(DecisionLogic):
    """The v2 decision: :class:`DecisionLogic` over four channels (R1, R2, R3, clog) with
    isolation by the direction of the mean residual vector since the alarm onset
    (:func:`isolate_rays`).

    * hold: the EKF at ``hold_fraction * gamma_1``, the observer at ``hold_fraction *
      gamma_2`` (as the paper); a statistic of R3 or the clog channel at its hold level
      keeps the suspicion episode open;
    * alarm: :func:`alarm_due` on the channels fired in the episode (``"any"`` for v2; the
      clog channel alone always);
    * isolation: the clog channel alone -> pitot (confidence 1: no other hypothesis explains
      a pitot that stops seeing the gusts the GPS sees); else the rays of ``rays`` on the
      *fault vector*: the mean of the residuals (R1, R2, R3) from the alarm onset to this
      sample.  The residuals are zero-mean without a fault (innovations of estimators that
      track the wind and the thrust), and from the onset on the estimators are held (the
      wind EKF rolled back to before the fault), so the mean is the fault as Table II sees
      it, whatever detector raised the alarm.  (The detectors' own size estimates, used
      before, come from different signatures and onsets per channel: on design flights,
      seeds 7000-7103, they left 80 % of the detected faults undetermined.)  Re-evaluated
      every sample for ``isolation_time`` s after the onset without the rays of
      ``onset_only`` (the absorbed-pitot ray: once the wind EKF is rolled back and held, a
      pitot fault grows along Table II's pitot ray, and the absorbed ray, at |cos| 0.965 to
      the thrust ray, would only confuse thrust faults);
    * roll-back: at the alarm onset :attr:`Decision.rollback` asks for the wind EKF's state
      from before the earliest onset of the fired residual channels' detectors (the wind it
      had before it absorbed part of a slow fault: the frozen reference of issue 13);
    * return to normal: R4 (48) <= 1 and all four channels below their thresholds together
      for ``confirm_time`` s; for a fault isolated as GPS also while the GPS course turned
      by ``gps_return_turn`` rad.  R1 and R3 see a GPS velocity error only through the wind
      estimate, which is held (stale) during the alarm: a wind error e adds about
      |e| cos(course - wind direction) to the along-track residuals and can cancel the
      error on one course for as long as the aircraft holds it (measured: a held-out
      moderate flight restored 545 s after its alarm, on a downwind leg, with the 5 m/s bias
      still on).  Over a turn spanning delta the projection moves by at least
      |e| (1 - cos(delta / 2)): by |e| over half a turn (pi, the default), so a cancelling
      wind error leaves the normal region before the return is confirmed.  R2 (pitot
      against thrust) carries no GPS information, so nothing else can confirm a GPS return.

    Args:
        gammas: (gamma_1, gamma_2, gamma_3, gamma_clog).
        rays: :func:`signature_rays`.
        gps_return_turn: course change [rad] the normal period of a GPS fault must span
            (0 = none).
        the others as :class:`DecisionLogic`.
    """

    def __init__(self, gammas: tuple[float, float, float, float], hold_fraction: float,
                 alarm_rule: str, r_axis: float, rdot_axis: float, confirm_time: float,
                 rays: tuple[tuple[int, tuple[float, float, float]], ...],
                 isolation_time: float = 0.0, onset_only: tuple[int, ...] = (),
                 gps_return_turn: float = 0.0) -> None:
        if len(gammas) != CLOG:
            raise ValueError(f"gammas: expected 4 thresholds (R1, R2, R3, clog), got "
                             f"{len(gammas)}")
        self.rays = tuple((int(c), tuple(float(v) for v in d)) for c, d in rays)
        self.onset_only = tuple(int(k) for k in onset_only)
        #: the rays of the re-evaluation after the onset (the wind EKF rolled back and held)
        self.held_rays = tuple(r for k, r in enumerate(self.rays) if k not in self.onset_only)
        super().__init__(gammas[:3], hold_fraction, alarm_rule, r_axis, rdot_axis,
                         confirm_time, "direction", isolation_time)
        self.gammas = tuple(float(g) for g in gammas)
        self.hold_levels = tuple(hold_fraction * g for g in self.gammas)
        self.gps_return_turn = float(gps_return_turn)

    def reset(self) -> None:
        super().reset()
        self.confidence = 0.0
        self.fault_sum = [0.0, 0.0, 0.0]  # sum of the residuals since the alarm onset [m/s]
        self.fault_count = 0
        # the unwrapped GPS course's extremes over the current normal period [rad]
        self.normal_course_lo = math.nan
        self.normal_course_hi = math.nan

    def _turned(self, course: float) -> bool:
        """Track the course over the normal period; True once a GPS fault's return may be
        confirmed (its span reached ``gps_return_turn``; any other fault at once)."""
        if math.isnan(self.normal_course_lo):
            self.normal_course_lo = self.normal_course_hi = course
        elif not math.isnan(course):
            self.normal_course_lo = min(self.normal_course_lo, course)
            self.normal_course_hi = max(self.normal_course_hi, course)
        if self.fault_code != FAULT_GPS_WIND:
            return True
        return self.normal_course_hi - self.normal_course_lo >= self.gps_return_turn

    def _fire(self, g: tuple[float, ...]) -> None:
        for i, (gi, gamma) in enumerate(zip(g, self.gammas, strict=True), 1):
            if gi >= gamma:
                self.fired.add(i)

    def _isolate_vector(self, residuals: tuple[float, float, float], onset: bool) -> None:
        if onset:
            self.fault_sum = [0.0, 0.0, 0.0]
            self.fault_count = 0
        for i in range(3):
            self.fault_sum[i] += residuals[i]
        self.fault_count += 1
        if self.fired == {CLOG}:
            self.fault_code, self.confidence = FAULT_PITOT, 1.0
        else:
            n = self.fault_count
            mean = (self.fault_sum[0] / n, self.fault_sum[1] / n, self.fault_sum[2] / n)
            self.fault_code, self.confidence = isolate_rays(
                mean, self.rays if onset else self.held_rays, r1_normal=self.r_axis)

    def update(self, g: tuple[float, ...], r1: float, r1_dot: float, r2: float,  # type: ignore[override]
               r2_dot: float, dt: float,
               residuals: tuple[float, float, float] = (0.0, 0.0, 0.0),
               onsets: tuple[int, int, int] = (0, 0, 0),
               course: float = math.nan) -> Decision:
        """Advance one sample: ``g`` = (g1, g2, g3, g_clog) (normalised: 1 = threshold),
        residual levels and slopes [m/s, m/s^2], ``residuals`` this sample's R1..R3 [m/s],
        ``onsets`` the onset (samples ago) of each residual channel's strongest detector,
        ``course`` the unwrapped GPS course [rad] (NaN: none yet)."""
        r4 = self.r4(r1, r1_dot, r2, r2_dot)
        levels = self.hold_levels
        rollback = 0
        if not self.alarm:
            self.hold_ekf = g[0] >= levels[0]
            self.hold_observer = g[1] >= levels[1]
            if self.hold_ekf or self.hold_observer or g[2] >= levels[2] or g[3] >= levels[3]:
                self._fire(g)
            else:
                self.fired.clear()  # the suspicion episode ended without an alarm
            if self._alarm_due():
                self.alarm = True
                self.alarm_count += 1
                self.normal_restored = False
                self._isolate_vector(residuals, True)
                self.hold_ekf = self.hold_observer = True
                # the wind EKF absorbed part of a slow fault before the hold: its state
                # from before the earliest onset of the fired channels is the clean one
                for i in (1, 2, 3):
                    if i in self.fired and onsets[i - 1] + 1 > rollback:
                        rollback = onsets[i - 1] + 1
                self.normal_time = 0.0
                self.normal_course_lo = self.normal_course_hi = math.nan
                self.alarm_time = 0.0
        else:
            self.alarm_time += dt
            if self.alarm_time <= self.isolation_time:
                self._fire(g)
                self._isolate_vector(residuals, False)
            # Section IX with every channel, the clog channel included
            h0 = g[0] < self.gammas[0] and g[1] < self.gammas[1] and \
                g[2] < self.gammas[2] and g[3] < self.gammas[3]
            if r4 <= 1.0 and h0:
                self.normal_time += dt
                turned = self._turned(course)
            else:
                self.normal_time = 0.0
                self.normal_course_lo = self.normal_course_hi = math.nan
                turned = False
            if self.normal_time >= self.confirm_time and turned:
                self.alarm = False
                self.fault_code = FAULT_NONE
                self.confidence = 0.0
                self.hold_ekf = self.hold_observer = False
                self.normal_restored = True
                self.fired.clear()
                self.normal_time = 0.0
                self.normal_course_lo = self.normal_course_hi = math.nan
        return Decision(self.alarm, self.fault_code, self.hold_ekf, self.hold_observer,
                        self.normal_restored, r4, self.confidence, rollback)
