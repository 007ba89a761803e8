"""The whole diagnosis pipeline of Hansen & Blanke, one telemetry sample at a time.

telemetry -> :class:`WindEKF` (R1, (17)) and :class:`ThrustObserver` (R2, (37)) -> the
residual channels of :attr:`DiagnoserConfig.channels` (:mod:`airspeed_fdi.channels`: R1, R2,
R3 (38), each whitened (Fig. 8) and fed to its :class:`CauchyGLRT` (42) and any detectors
beside it) -> :mod:`airspeed_fdi.decision` (innovation gates, settling, hold, alarm rule,
isolation, return to normal (47)-(48)).  With ``detection = "v2"`` the channels are those of
:mod:`airspeed_fdi.v2_channels` (matched Huber GLRs, floating thresholds, the clog channel)
and the decision :class:`~airspeed_fdi.decision.RayDecisionLogic` (``_step_v2``).  This
module only wires them; the record is bound by name to
:data:`airspeed_fdi.signals.OUTPUT_NAMES`.

A sample whose inputs are non-finite or physically impossible is flagged ``input_ok = False``:
no estimator or detector state is updated from it and the previous (finite) outputs are
repeated; the time it spans is integrated by the observer at the next good sample.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from airspeed_fdi import _diagnoser_state, glrt
from airspeed_fdi.atmosphere import isa_density
from airspeed_fdi.channels import RESIDUAL_KINDS, ResidualSample
from airspeed_fdi.channels import residual_r3 as residual_r3  # re-exported: its old home
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.decision import (
    ABSORBED_RAY,
    DecisionLogic,
    InnovationGates,
    RayDecisionLogic,
    channel_decisions,
    channel_statistic,
    detecting,
)
from airspeed_fdi.propeller import PropellerModel
from airspeed_fdi.reset import SlopeEstimator
from airspeed_fdi.signals import BY_NAME, INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.thrust_observer import ThrustObserver
from airspeed_fdi.v2_channels import V2_DETECTORS, V2Channels, v2_design, v2_detector_names
from airspeed_fdi.whitening import ARWhitener
from airspeed_fdi.wind_ekf import WindEKF
from airspeed_fdi.wind_ekf import measurement as wind_measurement

HALF_PI = 0.5 * math.pi
#: pressure altitudes outside this range [m] are not credible for a small UAV
H_P_RANGE = (-1000.0, 20000.0)
#: largest step [s] the observer integrates at once when catching up after bad samples
MAX_SUBSTEP = 0.5

_OUTPUT_DTYPES = {
    "Real": np.float64, "Boolean": np.bool_, "Integer": np.int64,
}
ENGINES = ("auto", "compiled", "reference")
_INF = math.inf
_INPUT_OK = OUTPUT_NAMES.index("input_ok")


_BY_OUTPUT_NAME = operator.itemgetter(*OUTPUT_NAMES)


#: the v2 outputs of a "paper" configuration (and of every record before the first sample)
_NO_V2 = {"turbulence_factor": 1.0, "isolation_confidence": 0.0, "g_clog": 0.0,
          "d_clog": False, "fault_size_r1": 0.0, "fault_size_r2": 0.0, "fault_size_r3": 0.0}
#: first detector of each residual channel in v2_detector_names order
_V2_OFFSETS = (0, len(V2_DETECTORS["r1"]), len(V2_DETECTORS["r1"]) + len(V2_DETECTORS["r2"]))


def _record(**values: Any) -> tuple[Any, ...]:
    """The record's values bound by name, as a tuple in :data:`OUTPUT_NAMES` order."""
    return _BY_OUTPUT_NAME(values)


def _rejected(last: tuple[Any, ...]) -> tuple[Any, ...]:
    """The previous record repeated for a rejected sample, with ``input_ok`` False."""
    return (*last[:_INPUT_OK], False, *last[_INPUT_OK + 1:])


def _load_kernel():  # noqa: ANN202 - the kernel module or None
    """The compiled whole-diagnoser kernel, or None without numba or with
    AIRSPEED_FDI_NO_NUMBA=1 (at import)."""
    if os.environ.get("AIRSPEED_FDI_NO_NUMBA", "") == "1":
        return None
    try:
        from airspeed_fdi import _diagnoser_kernel
    except ImportError:  # pragma: no cover
        return None
    return _diagnoser_kernel if _diagnoser_kernel.AVAILABLE else None


_KERNEL = _load_kernel()


def kernel_available() -> bool:
    """True if the compiled diagnoser kernel is in use (numba importable, not disabled)."""
    return _KERNEL is not None and glrt._KERNEL is not None


def inputs_ok(v_pitot: float, v_gps: float, psi_gps: float, theta: float, n_prop: float,
              alpha: float, h_p: float, v_max: float, n_max: float) -> bool:
    """True when one sample of telemetry is finite and physically possible.

    Speeds must lie in [0, v_max] m/s, the shaft speed in [0, n_max] rev/s, pitch and angle
    of attack within +-pi/2 rad and the pressure altitude within :data:`H_P_RANGE`.
    """
    for value in (v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p):
        if not math.isfinite(value):
            return False
    return (0.0 <= v_pitot <= v_max and 0.0 <= v_gps <= v_max and 0.0 <= n_prop <= n_max
            and abs(theta) <= HALF_PI and abs(alpha) <= HALF_PI
            and H_P_RANGE[0] <= h_p <= H_P_RANGE[1])


class Diagnoser:
    """Airspeed-sensor fault diagnosis: residuals, GLRTs and decision in one object.

    Args:
        config: all parameters; defaults reproduce the paper's scheme.

        engine: ``"auto"`` (the compiled kernel when numba is available, else the objects),
            ``"compiled"`` (ValueError if unavailable) or ``"reference"`` (always the objects).

    ``step`` takes one telemetry sample and returns a record (dict) with the names of
    :data:`airspeed_fdi.signals.OUTPUT_NAMES`; ``run`` does a whole trace.  The object pickles
    and deep-copies with its full state (EKF x and P, observer, GLRT windows, latches).

    The state lives in the component objects (``ekf``, ``observer``, ``whiteners``,
    ``glrts``, ``slopes``, ``logic``: the reference implementation) or, while the compiled
    kernel runs, in flat arrays (:mod:`airspeed_fdi._diagnoser_state`); the two convert
    exactly and whichever is current is used.  Reading a component brings the objects up to
    date (and the next compiled step re-reads them, so they may be changed); ``run`` and
    ``step`` continue one flight in any mix.  Where the kernel cannot finish a sample as the
    objects would (the GLRT's scipy fallback, an input the objects refuse), that sample goes
    through the objects.
    """

    def __init__(self, config: DiagnoserConfig | None = None, engine: str = "auto") -> None:
        if engine not in ENGINES:
            raise ValueError(f"engine: {engine!r} is not one of {', '.join(ENGINES)}")
        if engine == "compiled" and not kernel_available():
            raise ValueError("engine: 'compiled' requested but numba is not importable "
                             "(or AIRSPEED_FDI_NO_NUMBA=1)")
        self.config = config if config is not None else DiagnoserConfig()
        self.engine = engine
        self.reset()

    def reset(self) -> None:
        """Return every estimator, detector and latch to its initial state."""
        c = self.config
        self.propeller = PropellerModel(diameter=c.prop_diameter, k_t0=c.k_t0, k_t1=c.k_t1)
        self._ekf = WindEKF(
            q=(c.ekf_q_wind_speed, c.ekf_q_wind_dir, c.ekf_q_scale), r=c.ekf_r,
            x0=(c.wind_speed0, c.wind_dir0, c.pitot_scale0),
            p0=(c.ekf_p0_wind_speed, c.ekf_p0_wind_dir, c.ekf_p0_scale))
        self._observer = ThrustObserver(
            mass=c.mass, wing_area=c.wing_area, propeller=self.propeller,
            gain=c.observer_gain, model=c.observer_model, theta_uu0=c.theta_uu0,
            theta_uualpha0=c.theta_uualpha0, adaptation_gain=c.adaptation_gain,
            n_max=c.n_max, u_max=c.u_max, theta_uu_max=c.theta_uu_max,
            theta_uualpha_max=c.theta_uualpha_max, alpha_max=c.alpha_max)
        # one residual channel each: whitening (Fig. 8) -> detectors (42) -> slope (47)
        self._channels = c.channels
        self._glrts = tuple(ch.detectors[0].build() for ch in self._channels)
        self._whiteners = tuple(ARWhitener(ch.whitening) for ch in self._channels)
        self._slopes = tuple(SlopeEstimator(int(c.slope_window)) for _ in self._channels)
        self._extra = tuple(tuple(det.build() for det in ch.detectors[1:])
                            for ch in self._channels)  # beside the GLRT: streaming path only
        self._has_extra = any(self._extra)
        # per channel: how its residual is taken from the generators, whether it needs GPS
        self._taps = tuple((RESIDUAL_KINDS[ch.residual].value, ch.needs_gps)
                           for ch in self._channels)
        # detection "v2": matched GLRs, floating thresholds, clog channel, ray isolation
        self._v2 = V2Channels(c) if c.detection == "v2" else None
        if self._v2 is not None:
            self._logic = RayDecisionLogic(
                gammas=(c.gamma1, c.gamma2, c.gamma3, c.gamma_clog),
                hold_fraction=c.hold_fraction, alarm_rule=c.alarm_rule,
                r_axis=c.r4_r_axis, rdot_axis=c.r4_rdot_axis,
                confirm_time=c.reset_confirm_time, rays=self._v2.design.rays,
                isolation_time=c.isolation_time, onset_only=(ABSORBED_RAY,),
                gps_return_turn=c.v2_gps_return_turn_rad)
        else:
            self._logic = DecisionLogic(
                gammas=tuple(ch.threshold for ch in self._channels),
                hold_fraction=c.hold_fraction,
                alarm_rule=c.alarm_rule, r_axis=c.r4_r_axis, rdot_axis=c.r4_rdot_axis,
                confirm_time=c.reset_confirm_time, isolation=c.isolation,
                isolation_time=c.isolation_time)
        self._gates = InnovationGates(c.gate_timeout)
        self._time = 0.0
        self._pending_dt = 0.0  # time spanned by rejected samples, integrated later [s]
        x = self._ekf.x
        g0 = 0.0 if self._v2 is not None else 1.0  # v2: normalised statistics start at 0
        self._last = _record(
            r1=0.0, r2=0.0, r3=0.0, g1=g0, g2=g0, g3=g0, r4=0.0, alarm=False, fault_code=0,
            adaptation_hold=False, normal_restored=False, wind_speed=float(x[0]),
            wind_dir=float(x[1]), pitot_scale=float(x[2]), u_hat=0.0,
            theta_uu=float(c.theta_uu0), v_gps2air=0.0, v_thrust=0.0,
            d1=False, d2=False, d3=False, input_ok=False, **_NO_V2)
        self._objects_current = True  # the objects hold the state
        self._arrays: tuple[np.ndarray, ...] | None = None  # (P, L, F, S) if current
        self._kernel_blocked = False  # the objects cannot be packed (e.g. a numpy GLRT)

    # ------------------------------------------------------------------ state
    def _objects(self) -> None:
        """Bring the objects up to date from the arrays (exact copies)."""
        if not self._objects_current:
            _, lay, F, S = self._arrays
            _diagnoser_state.unpack(self, lay, F, S)
            self._objects_current = True

    def _touch(self) -> None:
        """The objects are about to be read or changed: they become the only current state."""
        self._objects()
        self._arrays = None

    def _compiled(self) -> tuple[np.ndarray, ...] | None:
        """The current state arrays when the kernel is to be used, else None."""
        arrays = self._arrays
        if arrays is not None:
            return arrays
        if self.engine == "reference" or self._kernel_blocked or not kernel_available() \
                or self._has_extra:  # the kernel has only the built-in detector kinds
            return None
        try:
            arrays = _diagnoser_state.pack(self)
        except _diagnoser_state.Incompatible:
            self._kernel_blocked = True
            return None
        self._arrays = arrays
        return arrays

    def __getstate__(self) -> dict[str, Any]:
        self._objects()
        state = self.__dict__.copy()
        state["_arrays"] = None  # the objects pickle; the arrays are rebuilt on demand
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


    def _component(name: str, doc: str) -> property:  # noqa: N805 - class-body helper
        attr = "_" + name

        def get(self: Diagnoser) -> Any:
            self._touch()
            return getattr(self, attr)

        def put(self: Diagnoser, value: Any) -> None:
            self._touch()
            setattr(self, attr, value)
            self._kernel_blocked = False

        return property(get, put, doc=doc)

    ekf = _component("ekf", "The wind EKF (5)-(17) giving R1.")
    observer = _component("observer", "The thrust observer (32)-(37) giving R2.")
    whiteners = _component("whiteners", "The AR prewhitening filters of R1, R2, R3 (Fig. 8).")
    glrts = _component("glrts", "The Cauchy GLRTs (42) on R1, R2, R3.")
    slopes = _component("slopes", "The least-squares slopes (47) of R1, R2, R3.")
    logic = _component("logic", "The hold/alarm/isolation/return-to-normal logic.")
    v2 = _component("v2", "The v2 channels (airspeed_fdi.v2_channels.V2Channels) of a "
                    "detection = 'v2' configuration, else None.")
    del _component

    def set_thresholds(self, config: DiagnoserConfig) -> None:
        """Apply the decision thresholds of ``config`` to the running diagnoser, its state
        kept: gamma_1..3 (and gamma_clog), the hold levels at ``hold_fraction`` of them and,
        for ``detection = "v2"``, every detector's threshold (the FMU's tunable parameters).
        ``config`` must differ from the current one in these fields only (ValueError)."""
        keys = {"gamma1", "gamma2", "gamma3", "gamma_clog", "hold_fraction",
                *(f.name for f in dataclasses.fields(config)
                  if f.name.startswith("threshold_"))}
        other = [f.name for f in dataclasses.fields(config) if f.name not in keys
                 and getattr(config, f.name) != getattr(self.config, f.name)]
        if other:
            raise ValueError(f"{other[0]}: only thresholds can change while diagnosing")
        logic = self.logic  # the objects become current; the kernel re-packs them
        self.config = config
        if self._v2 is None:
            logic.gammas = (config.gamma1, config.gamma2, config.gamma3)
        else:
            logic.gammas = (config.gamma1, config.gamma2, config.gamma3, config.gamma_clog)
            self._v2.thresholds = v2_design(config).thresholds
        logic.hold_levels = tuple(config.hold_fraction * g for g in logic.gammas)

    # the gates' state under the names the state arrays use (airspeed_fdi._diagnoser_state)
    @property
    def _gated_time(self) -> float:
        return self._gates.gated_time

    @_gated_time.setter
    def _gated_time(self, value: float) -> None:
        self._gates.gated_time = value

    @property
    def _gates_released(self) -> bool:
        return self._gates.released

    @_gates_released.setter
    def _gates_released(self, value: bool) -> None:
        self._gates.released = value

    @property
    def time(self) -> float:
        """The diagnoser's clock [s]: the sum of the sample times so far (to 1 ns)."""
        if self._objects_current:
            return self._time
        return float(self._arrays[2][_diagnoser_state.T_TIME])

    @time.setter
    def time(self, value: float) -> None:
        self._touch()
        self._time = float(value)

    # ------------------------------------------------------------------ streaming
    def step(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float,
             n_prop: float, alpha: float, h_p: float, gps_valid: bool,
             dt: float) -> dict[str, Any]:
        """Diagnose one telemetry sample (SI units, angles in rad, n_prop in rev/s).

        Returns a dict with the :data:`OUTPUT_NAMES` keys.  Raises ValueError when ``dt`` is
        not a positive finite number of seconds.
        """
        arrays = self._arrays if self._arrays is not None else self._compiled()
        if arrays is not None:
            if not (dt > 0.0 and dt < _INF):
                raise ValueError(f"dt: the sample time must be a positive number of seconds, "
                                 f"got {dt!r}")
            status, record = _KERNEL.step_record(
                *arrays, float(v_pitot), float(v_gps), float(psi_gps), float(theta),
                float(n_prop), float(alpha), float(h_p), bool(gps_valid), float(dt))
            if status == _KERNEL.OK:
                self._objects_current = False
                return dict(zip(OUTPUT_NAMES, record, strict=True))
        self._touch()  # the reference path (also for a sample the kernel handed back)
        return dict(zip(OUTPUT_NAMES, self._step(
            v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p, gps_valid, dt), strict=True))

    def step_values(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float,
                    n_prop: float, alpha: float, h_p: float, gps_valid: bool,
                    dt: float) -> tuple[Any, ...]:
        """:meth:`step` returning the record as a tuple in :data:`OUTPUT_NAMES` order.

        The same values and types as ``step``, without building a dict (for callers such as
        an FMU that copy the outputs away at once).
        """
        arrays = self._arrays if self._arrays is not None else self._compiled()
        if arrays is not None:
            if not (dt > 0.0 and dt < _INF):
                raise ValueError(f"dt: the sample time must be a positive number of seconds, "
                                 f"got {dt!r}")
            status, record = _KERNEL.step_record(
                *arrays, float(v_pitot), float(v_gps), float(psi_gps), float(theta),
                float(n_prop), float(alpha), float(h_p), bool(gps_valid), float(dt))
            if status == _KERNEL.OK:
                self._objects_current = False
                return record
        self._touch()
        return self._step(v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p, gps_valid, dt)

    def _step(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float,
              n_prop: float, alpha: float, h_p: float, gps_valid: bool,
              dt: float) -> tuple[Any, ...]:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt: the sample time must be a positive number of seconds, "
                             f"got {dt!r}")
        v_pitot, v_gps, psi_gps, theta = float(v_pitot), float(v_gps), float(psi_gps), \
            float(theta)
        n_prop, alpha, h_p = float(n_prop), float(alpha), float(h_p)
        dt = float(dt)  # a numpy dt would make the clock numpy's, rounded differently
        # Rounded to the nanosecond, so that a master's steps (k+1) dt - k dt, which differ
        # from dt in the last bits, give the same clock as a fixed dt.
        self._time = round(self._time + dt, 9)
        if not inputs_ok(v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p,
                         self.config.v_max, self.config.n_max):
            self._pending_dt += dt
            self._last = _rejected(self._last)
            return self._last
        gps_valid = bool(gps_valid)
        c, logic, gates = self.config, self._logic, self._gates
        rho = isa_density(h_p)

        # --- residual generators
        # R2 (37): innovation of the thrust observer, open loop while on hold.  It runs first:
        # it refuses (ValueError, state untouched) a step that would make its state
        # non-finite, and then the whole sample is rejected with nothing changed; only a
        # catch-up over several sub-steps needs a copy to roll back to.
        step_dt = dt + self._pending_dt
        observer_backup = (self._observer.__dict__.copy() if step_dt > MAX_SUBSTEP + dt
                           else None)
        gating = gates.gating  # the gates as they stand before this sample
        # Innovation gate on the prediction u_hat, before the step (open loop this sample).
        obs_outside = c.observer_gate > 0.0 and abs(v_pitot - self._observer.u_hat) > \
            c.observer_gate  # False while u_hat is still NaN (not initialised)
        hold_obs = gates.hold_observer(logic.hold_observer, obs_outside)
        try:
            while step_dt > MAX_SUBSTEP + dt:  # catch up on rejected samples in bounded steps
                self._observer.update(v_pitot, theta, n_prop, MAX_SUBSTEP, rho, alpha,
                                     hold=hold_obs)
                step_dt -= MAX_SUBSTEP
            r_obs = self._observer.update(v_pitot, theta, n_prop, step_dt, rho, alpha,
                                         hold=hold_obs)
        except ValueError:
            if observer_backup is not None:
                self._observer.__dict__.update(observer_backup)
            self._pending_dt += dt
            self._last = _rejected(self._last)
            return self._last
        self._pending_dt = 0.0
        v_thrust = self._observer.v_thrust  # the prediction R2 was taken against
        # R1 (17): innovation of the wind EKF, held (no state change) after detection starts.
        r_ekf = self._ekf.update(v_pitot, v_gps, psi_gps, hold=logic.hold_ekf,
                                 gps_valid=gps_valid, gate=c.ekf_gate if gating else 0.0)
        v_gps2air = self._ekf.v_gps2air
        if not math.isfinite(v_gps2air):  # no GPS sample yet: nothing to compare
            v_gps2air = v_thrust
        ekf_outside = gps_valid and c.ekf_gate > 0.0 and \
            r_ekf * r_ekf > c.ekf_gate * c.ekf_gate * self._ekf.innovation_var
        gates.update(obs_outside, ekf_outside, logic.hold_ekf or logic.hold_observer, dt)

        # --- channels: residual -> whitening (Fig. 8) -> detectors (42); slopes (47)
        sample = ResidualSample(r_ekf, r_obs, v_gps2air, v_thrust)
        feed = detecting(self._time, c.settle_time)
        if self._v2 is not None:
            return self._step_v2(sample, feed, gps_valid, v_pitot, v_gps, psi_gps, dt)
        r, g, levels, slopes = [], [], [], []
        for ch, (value, needs_gps), det, white, slope, extra in zip(
                self._channels, self._taps, self._glrts, self._whiteners, self._slopes,
                self._extra, strict=True):
            live = gps_valid or not needs_gps  # a GPS channel without GPS keeps its state
            x = value(sample) if live else 0.0
            if feed and live:
                w = white.update(x)
                gi = det.update(w)
                if extra:
                    gi = channel_statistic(gi, ch.detectors, [e.update(w) for e in extra])
            else:
                gi = det.statistic if not extra else channel_statistic(
                    det.statistic, ch.detectors, [e.statistic for e in extra])
            slopes.append(slope.update(self._time, x) if live else 0.0)
            r.append(x)
            g.append(gi)
            levels.append(slope.level)

        # --- decision: hold, alarm, isolation, return to normal
        d = logic.update(tuple(g), levels[0], slopes[0], levels[1], slopes[1], dt,
                         tuple(levels))
        d1, d2, d3 = channel_decisions(tuple(g), logic.gammas)
        ekf, obs = self._ekf, self._observer
        if self._has_extra:  # g_i in the record stays the GLRT's own statistic
            g = [det.statistic for det in self._glrts]
        self._last = _record(
            r1=r[0], r2=r[1], r3=r[2], g1=g[0], g2=g[1], g3=g[2], r4=d.r4, alarm=d.alarm,
            fault_code=d.fault_code, adaptation_hold=d.hold_ekf or d.hold_observer,
            normal_restored=d.normal_restored, wind_speed=ekf.v_w, wind_dir=ekf.psi_w,
            pitot_scale=ekf.a, u_hat=obs.u_hat, theta_uu=obs.theta_uu, v_gps2air=v_gps2air,
            v_thrust=v_thrust, d1=d1, d2=d2, d3=d3, input_ok=True, **_NO_V2)
        return self._last

    def _step_v2(self, sample: ResidualSample, feed: bool, gps_valid: bool, v_pitot: float,
                 v_gps: float, psi_gps: float, dt: float) -> tuple[Any, ...]:
        """The channels and decision of ``detection = "v2"`` (airspeed_fdi.v2_channels)."""
        v2, logic, ekf = self._v2, self._logic, self._ekf
        v2.feed_gust(v_pitot)  # the floating-threshold factor follows every good sample
        v2.remember(ekf.v_w, ekf.psi_w, ekf.a)
        if feed and gps_valid:  # the turn gate follows the samples R1 and R3 are fed
            v2.feed_course(psi_gps)
        r, levels, slopes = [], [], []
        for j, ((value, needs_gps), white, slope) in enumerate(zip(
                self._taps, self._whiteners, self._slopes, strict=True)):
            live = gps_valid or not needs_gps  # a GPS channel without GPS keeps its state
            x = value(sample) if live else 0.0
            if feed and live:
                v2.feed_residual(j, white.update(x), x, v_gps)
            slopes.append(slope.update(self._time, x) if live else 0.0)
            r.append(x)
            levels.append(slope.level)
        if feed:  # the optional adaptation drift follows the observer's Theta_uu
            v2.feed_adaptation(self._observer.theta_uu)
        if feed and gps_valid:  # the clog channel compares the pitot with the GPS
            v2.feed_clog(v_pitot, v_gps)
        elif feed:
            v2.gps_lost()
        g, sizes, onsets = [], [], []
        for j in range(3):
            gj, size, onset = v2.channel(j, _V2_OFFSETS[j])
            g.append(gj)
            sizes.append(size)
            onsets.append(onset)
        g_clog = v2.clog_statistic()
        d = logic.update((g[0], g[1], g[2], g_clog), levels[0], slopes[0], levels[1],
                         slopes[1], dt, (r[0], r[1], r[2]),
                         (onsets[0], onsets[1], onsets[2]), v2.course)
        if d.rollback:  # the wind EKF back to its state before the fault's onset
            ekf.v_w, ekf.psi_w, ekf.a = v2.recall(d.rollback)
            theta_ref = v2.drift_reference()  # the optional adaptation drift fired: the
            if theta_ref is not None:  # observer's Theta_uu back to its reference, u_hat to
                self._observer.theta_uu = theta_ref  # the rolled-back EKF's airspeed (9)
                if gps_valid:
                    self._observer.u_hat = wind_measurement(ekf.x, v_gps, psi_gps)
        d1, d2, d3, d_clog = channel_decisions((g[0], g[1], g[2], g_clog), logic.gammas)
        obs = self._observer
        self._last = _record(
            r1=r[0], r2=r[1], r3=r[2], g1=g[0], g2=g[1], g3=g[2], r4=d.r4, alarm=d.alarm,
            fault_code=d.fault_code, adaptation_hold=d.hold_ekf or d.hold_observer,
            normal_restored=d.normal_restored, wind_speed=ekf.v_w, wind_dir=ekf.psi_w,
            pitot_scale=ekf.a, u_hat=obs.u_hat, theta_uu=obs.theta_uu,
            v_gps2air=sample.v_gps2air, v_thrust=sample.v_thrust, d1=d1, d2=d2, d3=d3,
            input_ok=True, turbulence_factor=v2.factor, isolation_confidence=d.confidence,
            g_clog=g_clog, d_clog=d_clog, fault_size_r1=sizes[0], fault_size_r2=sizes[1],
            fault_size_r3=sizes[2])
        return self._last

    # ------------------------------------------------------------------ whole trace
    def run(self, telemetry: Mapping[str, Any], dt: float) -> dict[str, np.ndarray]:
        """Diagnose a whole trace: ``telemetry`` maps input names to equal-length arrays.

        ``alpha`` defaults to 0 and ``gps_valid`` to True when absent; a ``time`` column, if
        present, is copied to the result.  Returns arrays named as :data:`OUTPUT_NAMES`.
        The diagnoser's state carries over, so consecutive calls continue one flight.  With
        the compiled kernel the whole trace runs in one compiled loop; the results are those
        of ``step`` sample by sample.
        """
        return self._run(telemetry, dt, None)

    def run_with_statistics(self, telemetry: Mapping[str, Any], dt: float
                            ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """:meth:`run`, and each v2 detector's statistic over the turbulence factor [nats]
        per sample, keyed ``"<channel>.<detector>"`` (:func:`v2_detector_names`), NaN while
        the detectors are not fed (before ``settle_time``).  ValueError for a configuration
        whose ``detection`` is not ``"v2"``."""
        if self._v2 is None:
            raise ValueError(f"detection: detector statistics need detection = 'v2', got "
                             f"{self.config.detection!r}")
        stats: list[np.ndarray] = []
        out = self._run(telemetry, dt, stats)
        table = stats[0]
        return out, {name: table[:, k].copy()
                     for k, name in enumerate(v2_detector_names(self.config))}

    def _run(self, telemetry: Mapping[str, Any], dt: float,
             stats: list[np.ndarray] | None) -> dict[str, np.ndarray]:
        """:meth:`run`; with ``stats`` (a list) the v2 statistics table (n, detectors) is
        appended to it."""
        columns, gps = _input_columns(telemetry)
        n = gps.size
        arrays = self._compiled() if n else None
        if arrays is None:
            self._touch()
            rows = zip(*(c.tolist() for c in columns), gps.tolist(), strict=True)
            records = np.empty((len(OUTPUT_NAMES), n))  # a row per output
            if stats is None:
                for k, row in enumerate(rows):
                    records[:, k] = self._step(*row, dt)
            else:
                table = np.full((n, len(v2_detector_names(self.config))), np.nan)
                settle = self.config.settle_time
                for k, row in enumerate(rows):
                    records[:, k] = self._step(*row, dt)
                    if detecting(self._time, settle):
                        table[k] = self._v2.statistics()
                stats.append(table)
        else:
            if not (dt > 0.0 and dt < _INF):
                raise ValueError(f"dt: the sample time must be a positive number of seconds, "
                                 f"got {dt!r}")
            table = None
            if stats is not None:
                table = np.full((n, len(v2_detector_names(self.config))), np.nan)
                stats.append(table)
            records = self._run_compiled(arrays, np.stack(columns), gps, float(dt), table)
        out: dict[str, np.ndarray] = {}
        if "time" in telemetry:
            out["time"] = np.asarray(telemetry["time"], dtype=float)
        records = records.reshape(len(OUTPUT_NAMES), n)
        for j, name in enumerate(OUTPUT_NAMES):  # float outputs: views of their rows
            out[name] = records[j].astype(_OUTPUT_DTYPES[BY_NAME[name].kind], copy=False)
        return out

    def _run_compiled(self, arrays: tuple[np.ndarray, ...], X: np.ndarray, gps: np.ndarray,
                      dt: float, stats: np.ndarray | None = None) -> np.ndarray:
        """The trace through the kernel; a sample it hands back goes through the objects.
        ``stats``: the v2 statistics table to fill (n, detectors), or None.  Returns the
        records as (outputs, n): a contiguous row per output."""
        n = gps.size
        records = np.empty((len(OUTPUT_NAMES), n))
        settle = self.config.settle_time
        k = 0
        while True:
            if stats is None:
                k = _KERNEL.run_trace(*arrays, X, gps, dt, k, records)
            else:
                k = _KERNEL.run_trace_stats(*arrays, X, gps, dt, k, records, stats)
            self._objects_current = False
            if k >= n:
                return records
            self._touch()
            records[:, k] = self._step(*X[:, k].tolist(), bool(gps[k]), dt)
            if stats is not None and detecting(self._time, settle):
                stats[k] = self._v2.statistics()
            k += 1
            arrays = self._compiled()
            if arrays is None:  # cannot happen for objects the kernel packed before
                for j in range(k, n):
                    records[:, j] = self._step(*X[:, j].tolist(), bool(gps[j]), dt)
                    if stats is not None and detecting(self._time, settle):
                        stats[j] = self._v2.statistics()
                return records


def _input_columns(telemetry: Mapping[str, Any]) -> tuple[list[np.ndarray], np.ndarray]:
    """The input columns of a telemetry mapping, checked for presence and length: the seven
    real inputs as float64 arrays (INPUT_NAMES order) and gps_valid as a bool array."""
    optional = {"alpha": 0.0, "gps_valid": True}
    lengths = {}
    for name in INPUT_NAMES:
        if name in telemetry:
            lengths[name] = len(telemetry[name])
        elif name not in optional:
            raise ValueError(f"telemetry: the signal {name!r} is missing "
                             f"(needed: {', '.join(INPUT_NAMES)})")
    if len(set(lengths.values())) > 1:
        detail = ", ".join(f"{k}={v}" for k, v in lengths.items())
        raise ValueError(f"telemetry: signals have different lengths ({detail})")
    n = next(iter(lengths.values()))
    columns = []
    for name in INPUT_NAMES:
        if name in telemetry:
            col = np.asarray(telemetry[name])
            col = col.astype(bool) if name == "gps_valid" else col.astype(float)
        else:
            col = np.full(n, optional[name], dtype=bool if name == "gps_valid" else float)
        columns.append(np.ascontiguousarray(col))
    gps = columns.pop(INPUT_NAMES.index("gps_valid"))
    return columns, gps


def detector_statistics(config: DiagnoserConfig, telemetry: Mapping[str, Any],
                        dt: float) -> dict[str, np.ndarray]:
    """Per-sample statistic of every v2 detector over the turbulence factor [nats], keyed
    ``"<channel>.<detector>"`` (:func:`airspeed_fdi.v2_detector_names`), from one run of a
    fresh :class:`Diagnoser` with ``config`` over ``telemetry`` (the run whose record the
    same call would give), NaN before ``settle_time``.  Thresholds are fitted on these:
    ``threshold_<channel>_<detector>`` compares against them.  ``config.detection`` must be
    ``"v2"`` (ValueError otherwise)."""
    return Diagnoser(config).run_with_statistics(telemetry, dt)[1]
