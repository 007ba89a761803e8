"""Diagnoser v2 channels: matched Huber GLRs on R1..R3, floating thresholds, the clog channel.

docs/v2-design.md section 4.  Per sample, for ``detection = "v2"``:

* **channels R1, R2, R3**: the AR(2)-whitened residual (the channel's whitener, Fig. 8) feeds
  a Huber (c = ``v2_huber_c``) matched step GLR (window ``v2_step_window_s``,
  :class:`~airspeed_fdi.detectors.StepGLR`), a matched ramp GLR (``v2_ramp_window_s``,
  :class:`~airspeed_fdi.detectors.RampGLR`) and, on R1 and R2, a step GLR whose signature is
  the estimator's innovation after a unit step, (1 - K)^k, through the same whitening
  (Willsky & Jones 1976; Basseville & Nikiforov 1993, 7.2).  K is derived, not a parameter:
  K1 = P / (P + r), P = (q + sqrt(q^2 + 4 q r)) / 2, the steady Riccati gain of the wind EKF's
  random-walk wind state (q = ``ekf_q_wind_speed``, r = ``ekf_r``); K2 = L dt, the thrust
  observer's output injection per sample (L = ``observer_gain``, dt = ``v2_sample_time``);
* **persistent jumps** (:class:`~airspeed_fdi.detectors.PersistentJump`, docs/v2-design.md
  section 8): R2's raw residual (``r2.jump``) and, in R3's channel, the GPS ground speed
  (``r3.gps_jump``) must clear the ``v2_jump_reference_s`` before the jump for
  ``v2_jump_persist_s``: a step's onset, which neither a gust nor a noise spike makes;
* **floating thresholds** (Balzano, Fravolini et al. 2018): a
  :class:`~airspeed_fdi.detectors.GustIntensity` on the pitot's first differences gives
  ``factor`` = max(1, P / P_ref) >= 1; every statistic is divided by it;
* **clog channel**: :class:`~airspeed_fdi.detectors.VarianceDrop` of the pitot's block means
  against the GPS ground speed's over the same window (two-sample F form), blocks of
  ``clog_block_s``, windows ``clog_min_window_s``..``clog_max_window_s``;
* **adaptation drift** (optional, ``v2_drift_horizon_s`` > 0; docs/v2-design.md section 9):
  :class:`~airspeed_fdi.detectors.AdaptationDrift` of the thrust observer's Theta_uu, which
  stores the slow faults (pitot ramps, thrust losses) that R1..R3 lose to the estimators, in
  R2's channel as ``r2.theta_drift`` (its name and threshold after the clog's).  The
  compiled kernel (airspeed_fdi/_v2_kernel.py) and the C core (fmu_src/native) run it too.

A channel's statistic g is the largest of ``stat_d / (factor * threshold_d)`` over its
detectors (1 = the calibrated threshold), and its fault size that detector's size estimate:
the step b [m/s], or the ramp's rate times its age (onset + 1 samples) [m/s].  The decision
(hold, alarm, ray isolation, return to normal) is :class:`airspeed_fdi.decision.
RayDecisionLogic`; the detector names ``"<channel>.<detector>"`` (:func:`v2_detector_names`)
are the keys of :func:`airspeed_fdi.detector_statistics` and, as ``threshold_<channel>_
<detector>``, the configuration's threshold fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from airspeed_fdi.decision import signature_rays
from airspeed_fdi.detectors import (
    AdaptationDrift,
    AdaptationDriftParams,
    GustIntensity,
    GustIntensityParams,
    MatchedGLRParams,
    PersistentJump,
    PersistentJumpParams,
    RampGLR,
    StepGLR,
    VarianceDrop,
    VarianceDropParams,
    kalman_innovation_signature,
    whiten_signature,
)

#: residual channels and the clog channel, with their detectors, in output order
V2_DETECTORS: dict[str, tuple[str, ...]] = {
    "r1": ("step_huber", "ramp_huber", "step_kf"),
    "r2": ("step_huber", "ramp_huber", "step_kf", "jump"),
    "r3": ("step_huber", "ramp_huber", "gps_jump"),
    "clog": ("variance_drop",),
}
RESIDUAL_CHANNELS = ("r1", "r2", "r3")
#: largest persist / reference span of the persistent jump [samples] (the C core's buffer)
MAX_JUMP_SAMPLES = 64
#: detectors under the turn gate (``v2_turn_gate_rad``): the long-window GLRs of the
#: channels that depend on the wind estimate.  On a straight leg a wind-estimate error
#: along the track is absorbed (pitot bias and along-track wind are indistinguishable
#: there); a heading change shows it in R1 and R3 as a slow transient of the size of the
#: error times the heading change, which a 10-30 s GLR integrates like a fault (the six
#: largest fault-free block maxima of these detectors on 12 design hours, seeds
#: 7000-7103, all fell in turns of 0.8-2.0 rad).  R2 (pitot - thrust model) does not
#: depend on the wind, and step_kf's short signature does not integrate the transient.
TURN_GATED = {("r1", "step_huber"), ("r1", "ramp_huber"), ("r3", "step_huber"),
              ("r3", "ramp_huber")}
#: the detector kinds of a residual channel: "step" (size b), "ramp" (size rate x age)
STEP, RAMP = 0, 1
_KINDS = {"step_huber": STEP, "ramp_huber": RAMP, "step_kf": STEP, "jump": STEP,
          "gps_jump": STEP}
#: what a detector is fed (default: the channel's whitened residual): "raw" = the channel's
#: residual before whitening (a step's onset is a jump of the residual; whitening spreads
#: it over the AR signature); "gps_speed" = the GPS ground speed (a GPS velocity error jumps
#: its along-track part at once, while the aircraft's along-track acceleration, a fraction
#: of g, moves the true ground speed by ~1 m/s in 0.3 s at most; the EKF would absorb the
#: error in R1/R3 within ~2.5 s)
INPUTS = {"jump": "raw", "gps_jump": "gps_speed"}
#: the optional adaptation drift (``v2_drift_horizon_s`` > 0): (channel, detector); fed the
#: thrust observer's Theta_uu, its statistic and threshold come after the clog's
DRIFT = ("r2", "theta_drift")


def threshold_field(channel: str, detector: str) -> str:
    """The DiagnoserConfig field holding a detector's threshold [nats]."""
    return f"threshold_{channel}_{detector}"


def drift_enabled(config: Any) -> bool:
    """True when the configuration runs the adaptation drift (``v2_drift_horizon_s`` > 0)."""
    return config is not None and getattr(config, "v2_drift_horizon_s", 0.0) > 0.0


def v2_detector_names(config: Any = None) -> tuple[str, ...]:
    """The v2 detectors as ``"<channel>.<detector>"``, in the order of
    :func:`airspeed_fdi.detector_statistics`: the same for every v2 configuration, and
    ``"r2.theta_drift"`` after them when ``config`` runs the adaptation drift."""
    names = tuple(f"{ch}.{det}" for ch, dets in V2_DETECTORS.items() for det in dets)
    return names + (f"{DRIFT[0]}.{DRIFT[1]}",) if drift_enabled(config) else names


#: index of the clog detector in v2_detector_names (its threshold's place), and of the
#: optional adaptation drift after it
CLOG_INDEX = len(v2_detector_names()) - 1
DRIFT_INDEX = CLOG_INDEX + 1


def estimator_gains(config: Any) -> tuple[float, float]:
    """(K1, K2): the steady gains through which a pitot step reaches R1 and R2.

    K1 = P / (P + r) with P = (q + sqrt(q^2 + 4 q r)) / 2, the steady-state Riccati solution
    of the wind EKF's airspeed channel (a random-walk wind speed, process noise q =
    ``ekf_q_wind_speed`` per sample, measurement variance r = ``ekf_r``); K2 = L dt, the
    thrust observer's output injection (32) over one sample.
    """
    q, r = config.ekf_q_wind_speed, config.ekf_r
    p = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r))
    return p / (p + r), config.observer_gain * config.v2_sample_time


def _samples(config: Any, name: str, per: float | None = None) -> int:
    """A duration field in samples of ``per`` seconds (default the sample time)."""
    return int(round(getattr(config, name) / (per or config.v2_sample_time)))


def check_v2_config(config: Any) -> None:
    """ValueError naming the field when a v2 configuration cannot be built: a window of
    fewer than 3 samples, a block shorter than a sample, derived gains outside (0, 1], or
    detectors beside the paper's GLRTs (``extra_detectors``, not used by v2)."""
    where = "DiagnoserConfig"
    for name in ("v2_step_window_s", "v2_ramp_window_s"):
        n = _samples(config, name)
        if n < 3:
            raise ValueError(f"{where}.{name}: the window must hold at least 3 samples of "
                             f"v2_sample_time = {config.v2_sample_time:g} s, got {n}")
    for name in ("v2_jump_persist_s", "v2_jump_reference_s"):
        n = _samples(config, name)
        if not 1 <= n <= MAX_JUMP_SAMPLES:
            raise ValueError(f"{where}.{name}: must be 1 to {MAX_JUMP_SAMPLES} samples of "
                             f"v2_sample_time = {config.v2_sample_time:g} s, got {n}")
    if config.v2_gust_tau_s < config.v2_sample_time:
        raise ValueError(f"{where}.v2_gust_tau_s: must be at least one sample "
                         f"({config.v2_sample_time:g} s), got {config.v2_gust_tau_s!r}")
    if _samples(config, "clog_block_s") < 1:
        raise ValueError(f"{where}.clog_block_s: must be at least one sample "
                         f"({config.v2_sample_time:g} s), got {config.clog_block_s!r}")
    lo = _samples(config, "clog_min_window_s", config.clog_block_s)
    hi = _samples(config, "clog_max_window_s", config.clog_block_s)
    if lo < 3:
        raise ValueError(f"{where}.clog_min_window_s: the window must hold at least 3 blocks "
                         f"of clog_block_s = {config.clog_block_s:g} s, got {lo}")
    if hi < lo:
        raise ValueError(f"{where}.clog_max_window_s: must be >= clog_min_window_s "
                         f"({config.clog_min_window_s:g} s), got {config.clog_max_window_s!r}")
    k1, k2 = estimator_gains(config)
    if not k1 > 0.0:
        raise ValueError(f"{where}.ekf_q_wind_speed: v2 derives the EKF's gain from it; "
                         f"must be > 0, got {config.ekf_q_wind_speed!r}")
    if not k2 <= 1.0:
        raise ValueError(f"{where}.observer_gain: observer_gain * v2_sample_time must be "
                         f"<= 1 (a per-sample gain), got {k2!r}")
    if config.extra_detectors:
        raise ValueError(f"{where}.extra_detectors: detectors beside the paper's GLRTs are "
                         f"not used with detection = 'v2'; leave it empty")
    if drift_enabled(config):
        for name in ("v2_drift_horizon_s", "v2_drift_reference_s", "v2_drift_average_s"):
            if _samples(config, name) < 1:
                raise ValueError(f"{where}.{name}: must be at least one sample of "
                                 f"v2_sample_time = {config.v2_sample_time:g} s, got "
                                 f"{getattr(config, name)!r}")
        if _samples(config, "v2_drift_average_s") > _samples(config, "v2_drift_horizon_s"):
            raise ValueError(f"{where}.v2_drift_average_s: must be <= v2_drift_horizon_s "
                             f"({config.v2_drift_horizon_s:g} s), got "
                             f"{config.v2_drift_average_s!r}")


@dataclass(frozen=True)
class V2Design:
    """Everything the v2 channels derive from a configuration (numbers the kernel packs)."""

    step_window: int  #: samples
    ramp_window: int  #: samples
    gains: tuple[float, float]  #: (K1, K2)
    #: per residual channel: (whitening a1, a2), sigma [m/s]
    whitening: tuple[tuple[float, float], ...]
    sigmas: tuple[float, float, float]
    #: thresholds [nats] in v2_detector_names order
    thresholds: tuple[float, ...]
    gust: GustIntensityParams
    clog: VarianceDropParams
    rays: tuple[tuple[int, tuple[float, float, float]], ...]
    turn_gate: float  #: course span [rad] above which the TURN_GATED detectors are ignored
    jump: tuple[int, int] = (3, 3)  #: persistent jump: (persist, reference) [samples]
    drift: AdaptationDriftParams | None = None  #: the adaptation drift, None = off


def v2_design(config: Any) -> V2Design:
    """The derived v2 numbers of a configuration (windows, gains, thresholds, rays)."""
    check_v2_config(config)
    k1, k2 = estimator_gains(config)
    whitening = tuple((getattr(config, f"{ch}_ar1"), getattr(config, f"{ch}_ar2"))
                      for ch in RESIDUAL_CHANNELS)
    sigmas = tuple(getattr(config, f"{ch}_sigma") for ch in RESIDUAL_CHANNELS)
    thresholds = tuple(getattr(config, threshold_field(*name.split(".")))
                       for name in v2_detector_names(config))
    gust = GustIntensityParams(tau=config.v2_gust_tau_s / config.v2_sample_time,
                               sigma_ref=config.v2_gust_p_ref, clip=config.v2_gust_clip,
                               difference=True)
    clog = VarianceDropParams(
        window=_samples(config, "clog_max_window_s", config.clog_block_s),
        min_samples=_samples(config, "clog_min_window_s", config.clog_block_s),
        block=_samples(config, "clog_block_s"), reference="external",
        reference_gain=config.clog_ratio, reference_clip=config.v2_gust_clip,
        difference=True)
    drift = None
    if drift_enabled(config):
        drift = AdaptationDriftParams(average=_samples(config, "v2_drift_average_s"),
                                      horizon=_samples(config, "v2_drift_horizon_s"),
                                      reference=_samples(config, "v2_drift_reference_s"),
                                      sigma=config.v2_drift_sigma)
    return V2Design(_samples(config, "v2_step_window_s"), _samples(config, "v2_ramp_window_s"),
                    (k1, k2), whitening, sigmas, thresholds, gust, clog,
                    signature_rays(k1, k2), float(config.v2_turn_gate_rad),
                    (_samples(config, "v2_jump_persist_s"),
                     _samples(config, "v2_jump_reference_s")), drift)


def _detector(config: Any, design: V2Design, j: int, name: str
              ) -> StepGLR | RampGLR | PersistentJump:
    ar, sigma = design.whitening[j], design.sigmas[j]
    if name in INPUTS:  # the persistent jumps (raw residual or GPS speed)
        return PersistentJump(PersistentJumpParams(persist=design.jump[0],
                                                   reference=design.jump[1], sigma=sigma))
    if name == "ramp_huber":
        return RampGLR(MatchedGLRParams(window=design.ramp_window, sigma=sigma, ar=ar,
                                        robust="huber", huber_c=config.v2_huber_c))
    signature: tuple = ()
    if name == "step_kf":  # the step as the estimator lets it through, then whitened
        n = design.step_window
        signature = tuple(float(v) for v in whiten_signature(
            kalman_innovation_signature(design.gains[j], n), ar))
    return StepGLR(MatchedGLRParams(window=design.step_window, sigma=sigma, ar=ar,
                                    robust="huber", huber_c=config.v2_huber_c,
                                    signature=signature))


class V2Channels:
    """The v2 detectors of one diagnoser (module docstring): streaming reference objects.

    ``feed_gust`` every accepted sample, ``feed_residual`` per residual channel with its
    whitened sample (after settling, with a GPS fix where the channel needs one),
    ``feed_clog`` with the pitot reading and the GPS ground speed; then ``channel`` and
    ``clog_statistic`` give the normalised statistics and sizes.  Picklable.
    """

    def __init__(self, config: Any) -> None:
        self.design = design = v2_design(config)
        self.detectors = tuple(tuple(_detector(config, design, j, name)
                                     for name in V2_DETECTORS[ch])
                               for j, ch in enumerate(RESIDUAL_CHANNELS))
        self.kinds = tuple(tuple(_KINDS[name] for name in V2_DETECTORS[ch])
                           for ch in RESIDUAL_CHANNELS)
        self.inputs = tuple(tuple(INPUTS.get(name, "whitened") for name in V2_DETECTORS[ch])
                            for ch in RESIDUAL_CHANNELS)
        #: per detector: its window [samples] if under the turn gate, else 0
        self.gate_windows = tuple(tuple(det.params.window if (ch, name) in TURN_GATED else 0
                                        for det, name in zip(dets, V2_DETECTORS[ch],
                                                             strict=True))
                                  for ch, dets in zip(RESIDUAL_CHANNELS, self.detectors,
                                                      strict=True))
        # the unwrapped GPS course [rad] of the samples fed to R1/R3, newest first (the
        # turn gate's span over a detector's window)
        self.courses = np.zeros(design.ramp_window)
        self.course_count = 0
        self.course_last: float | None = None  # last course as given [rad]
        self.course_unwrapped = 0.0
        self.thresholds = design.thresholds
        self.gust = GustIntensity(design.gust)
        self.clog = VarianceDrop(design.clog)
        #: the adaptation drift of the thrust observer's Theta_uu (R2's channel), or None
        self.drift = None if design.drift is None else AdaptationDrift(design.drift)
        # the wind EKF's recent states (v_w, psi_w, a), newest first, for the roll-back at
        # the alarm onset: long enough to reach before the oldest candidate onset (with the
        # adaptation drift: its horizon, the onset it reports)
        reach = design.ramp_window if design.drift is None else max(design.ramp_window,
                                                                      design.drift.horizon)
        self.history = np.zeros((reach + 2, 3))
        self.history_count = 0

    def remember(self, v_w: float, psi_w: float, a: float) -> None:
        """Keep the wind EKF's state after this sample (newest first)."""
        h = self.history
        h[1:] = h[:-1]
        h[0, 0], h[0, 1], h[0, 2] = v_w, psi_w, a
        self.history_count = min(self.history_count + 1, h.shape[0])

    def recall(self, back: int) -> tuple[float, float, float]:
        """The EKF state ``back`` samples before the newest (capped at the oldest kept)."""
        k = min(back, self.history_count - 1)
        return float(self.history[k, 0]), float(self.history[k, 1]), float(self.history[k, 2])

    @property
    def factor(self) -> float:
        """The floating-threshold factor max(1, P / P_ref) >= 1."""
        return self.gust.factor

    def feed_gust(self, v_pitot: float) -> None:
        self.gust.update(v_pitot)

    @property
    def course(self) -> float:
        """The unwrapped GPS course of the last sample fed to R1/R3 [rad] (NaN: none yet)."""
        return math.nan if self.course_last is None else self.course_unwrapped

    def feed_course(self, psi_gps: float) -> None:
        """The GPS course [rad] of a sample fed to R1/R3, unwrapped (each change taken
        into (-pi, pi]), into the newest-first history of the turn gate."""
        if self.course_last is None:
            u = psi_gps
        else:
            d = psi_gps - self.course_last
            while d > math.pi:
                d -= 2.0 * math.pi
            while d <= -math.pi:
                d += 2.0 * math.pi
            u = self.course_unwrapped + d
        self.course_last, self.course_unwrapped = psi_gps, u
        c = self.courses
        c[1:] = c[:-1]
        c[0] = u
        self.course_count = min(self.course_count + 1, c.size)

    def course_span(self, window: int) -> float:
        """max - min of the course over the newest ``window`` fed samples [rad]."""
        n = min(window, self.course_count)
        if n == 0:
            return 0.0
        c = self.courses[:n]
        return float(c.max() - c.min())

    def _gated(self, window: int) -> bool:
        return window > 0 and self.course_span(window) > self.design.turn_gate

    def feed_residual(self, j: int, e: float, r: float, v_gps: float) -> None:
        """Channel ``j`` (0..2): one sample to each detector [m/s], as :data:`INPUTS` says:
        the whitened residual ``e``, the raw residual ``r`` or the GPS ground speed
        ``v_gps`` (given with a GPS fix, i.e. whenever R1 and R3 are fed)."""
        for det, source in zip(self.detectors[j], self.inputs[j], strict=True):
            det.update(e if source == "whitened" else r if source == "raw" else v_gps)

    def gps_lost(self) -> None:
        """No GPS fix on this sample: the GPS-speed detectors forget their windows (the
        ground speed may have changed by the time the fix is back)."""
        for dets, sources in zip(self.detectors, self.inputs, strict=True):
            for det, source in zip(dets, sources, strict=True):
                if source == "gps_speed":
                    det.reset()

    def feed_adaptation(self, theta_uu: float) -> None:
        """The thrust observer's Theta_uu after this sample (fed with the residuals, after
        settling) to the adaptation drift, if the configuration runs it."""
        if self.drift is not None:
            self.drift.update(theta_uu)

    def drift_reference(self) -> float | None:
        """At an alarm onset: the adaptation drift's frozen reference, the mean Theta_uu of
        the span that ended ``v2_drift_horizon_s`` ago, when the drift is over its threshold
        (it took part in the alarm), else None.  The diagnoser puts the observer's Theta_uu
        back to it before holding the observer: what the adaptation absorbed of the fault
        then shows in R2 and R3 (a pitot fault along (1, 1, 0), a thrust fault along
        (0, -1, -1)) instead of staying in the held parameter."""
        det = self.drift
        if det is None or det.count < det.window.size \
                or det.statistic / self.factor < self.thresholds[DRIFT_INDEX]:
            return None
        return float(det.window[det.params.horizon:].mean())

    def feed_clog(self, v_pitot: float, v_gps: float) -> None:
        self.clog.set_reference(v_gps)
        self.clog.update(v_pitot)

    def statistics(self) -> list[float]:
        """Every detector's statistic over the factor [nats], v2_detector_names order (0
        for a detector under the turn gate while it is closed)."""
        f = self.factor
        out = [0.0 if self._gated(w) else det.statistic / f
               for dets, ws in zip(self.detectors, self.gate_windows, strict=True)
               for det, w in zip(dets, ws, strict=True)]
        out.append(self.clog.statistic / f)
        if self.drift is not None:
            out.append(self.drift.statistic / f)
        return out

    def channel(self, j: int, offset: int) -> tuple[float, float, int]:
        """(g, size, onset) of residual channel ``j``: the largest stat / (factor threshold)
        over its detectors (``offset``: index of its first detector in the names), that
        detector's size estimate [m/s] and its onset (samples ago)."""
        f = self.factor
        g, size, onset = -1.0, 0.0, 0
        for k, (det, kind) in enumerate(zip(self.detectors[j], self.kinds[j], strict=True)):
            if self._gated(self.gate_windows[j][k]):  # in a turn: 0, no size
                if 0.0 > g:
                    g, size, onset = 0.0, 0.0, 0
                continue
            v = det.statistic / f / self.thresholds[offset + k]
            if v > g:
                g = v
                size = det.estimate * (det.onset + 1) if kind == RAMP else det.estimate
                onset = det.onset
        if j == 1 and self.drift is not None:  # R2's channel: the adaptation drift
            v = self.drift.statistic / f / self.thresholds[DRIFT_INDEX]
            if v > g:  # no size in m/s (its estimate is a change of Theta_uu)
                g, size, onset = v, 0.0, self.drift.onset
        return g, size, onset

    def clog_statistic(self) -> float:
        """g_clog: the clog statistic over factor and threshold."""
        return self.clog.statistic / self.factor / self.thresholds[CLOG_INDEX]
