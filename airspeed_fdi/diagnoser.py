"""The whole diagnosis pipeline of Hansen & Blanke, one telemetry sample at a time.

telemetry -> :class:`WindEKF` (R1, (17)) and :class:`ThrustObserver` (R2, (37)) -> R3 (38)
-> three :class:`CauchyGLRT` detectors (42) -> :class:`DecisionLogic` (hold, alarm, isolation,
return to normal (47)-(48)).

A sample whose inputs are non-finite or physically impossible is flagged ``input_ok = False``:
no estimator or detector state is updated from it and the previous (finite) outputs are
repeated; the time it spans is integrated by the observer at the next good sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from airspeed_fdi.atmosphere import isa_density
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.decision import DecisionLogic
from airspeed_fdi.glrt import CauchyGLRT
from airspeed_fdi.propeller import PropellerModel
from airspeed_fdi.reset import SlopeEstimator
from airspeed_fdi.signals import BY_NAME, INPUT_NAMES, OUTPUT_NAMES
from airspeed_fdi.thrust_observer import ThrustObserver
from airspeed_fdi.whitening import ARWhitener
from airspeed_fdi.wind_ekf import WindEKF

HALF_PI = 0.5 * math.pi
#: pressure altitudes outside this range [m] are not credible for a small UAV
H_P_RANGE = (-1000.0, 20000.0)
#: largest step [s] the observer integrates at once when catching up after bad samples
MAX_SUBSTEP = 0.5

_OUTPUT_DTYPES = {
    "Real": np.float64, "Boolean": np.bool_, "Integer": np.int64,
}


def residual_r3(v_gps2air: float, v_thrust: float) -> float:
    """(38) R3 = v_gps2air - v_thrust [m/s]: the two redundant airspeeds compared."""
    return v_gps2air - v_thrust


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

    ``step`` takes one telemetry sample and returns a record (dict) with the names of
    :data:`airspeed_fdi.signals.OUTPUT_NAMES`; ``run`` does a whole trace.  The object pickles
    and deep-copies with its full state (EKF x and P, observer, GLRT windows, latches).
    """

    def __init__(self, config: DiagnoserConfig | None = None) -> None:
        self.config = config if config is not None else DiagnoserConfig()
        self.reset()

    def reset(self) -> None:
        """Return every estimator, detector and latch to its initial state."""
        c = self.config
        self.propeller = PropellerModel(diameter=c.prop_diameter, k_t0=c.k_t0, k_t1=c.k_t1)
        self.ekf = WindEKF(
            q=(c.ekf_q_wind_speed, c.ekf_q_wind_dir, c.ekf_q_scale), r=c.ekf_r,
            x0=(c.wind_speed0, c.wind_dir0, c.pitot_scale0),
            p0=(c.ekf_p0_wind_speed, c.ekf_p0_wind_dir, c.ekf_p0_scale))
        self.observer = ThrustObserver(
            mass=c.mass, wing_area=c.wing_area, propeller=self.propeller,
            gain=c.observer_gain, model=c.observer_model, theta_uu0=c.theta_uu0,
            theta_uualpha0=c.theta_uualpha0, adaptation_gain=c.adaptation_gain,
            n_max=c.n_max, u_max=c.u_max, theta_uu_max=c.theta_uu_max,
            theta_uualpha_max=c.theta_uualpha_max, alpha_max=c.alpha_max)
        window = int(c.glrt_window)
        self.glrts = tuple(CauchyGLRT(window, null_scale=c.null_scale) for _ in range(3))
        self.whiteners = (ARWhitener((c.r1_ar1, c.r1_ar2)), ARWhitener((c.r2_ar1, c.r2_ar2)),
                          ARWhitener((c.r3_ar1, c.r3_ar2)))
        self.slopes = tuple(SlopeEstimator(int(c.slope_window)) for _ in range(3))
        self.logic = DecisionLogic(
            gammas=(c.gamma1, c.gamma2, c.gamma3), hold_fraction=c.hold_fraction,
            alarm_rule=c.alarm_rule, r_axis=c.r4_r_axis, rdot_axis=c.r4_rdot_axis,
            confirm_time=c.reset_confirm_time, isolation=c.isolation,
            isolation_time=c.isolation_time)
        self.time = 0.0
        self._pending_dt = 0.0  # time spanned by rejected samples, integrated later [s]
        self._gated_time = 0.0  # how long the innovation gates have rejected in a row [s]
        self._gates_released = False  # gates timed out: open until innovations are inside
        x = self.ekf.x
        self._last: tuple[Any, ...] = (
            0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, False, 0, False, False,
            float(x[0]), float(x[1]), float(x[2]), 0.0, float(c.theta_uu0), 0.0, 0.0,
            False, False, False, False)

    # ------------------------------------------------------------------ streaming
    def step(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float,
             n_prop: float, alpha: float, h_p: float, gps_valid: bool,
             dt: float) -> dict[str, Any]:
        """Diagnose one telemetry sample (SI units, angles in rad, n_prop in rev/s).

        Returns a dict with the :data:`OUTPUT_NAMES` keys.  Raises ValueError when ``dt`` is
        not a positive finite number of seconds.
        """
        return dict(zip(OUTPUT_NAMES, self._step(
            v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p, gps_valid, dt), strict=True))

    def _step(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float,
              n_prop: float, alpha: float, h_p: float, gps_valid: bool,
              dt: float) -> tuple[Any, ...]:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt: the sample time must be a positive number of seconds, "
                             f"got {dt!r}")
        v_pitot, v_gps, psi_gps, theta = float(v_pitot), float(v_gps), float(psi_gps), \
            float(theta)
        n_prop, alpha, h_p = float(n_prop), float(alpha), float(h_p)
        # Rounded to the nanosecond, so that a master's steps (k+1) dt - k dt, which differ
        # from dt in the last bits, give the same clock as a fixed dt.
        self.time = round(self.time + dt, 9)
        if not inputs_ok(v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p,
                         self.config.v_max, self.config.n_max):
            self._pending_dt += dt
            self._last = (*self._last[:-1], False)
            return self._last
        gps_valid = bool(gps_valid)
        logic = self.logic
        rho = isa_density(h_p)

        # R2 (37): innovation of the thrust observer, open loop while on hold.  It runs first:
        # it refuses (ValueError, state untouched) a step that would make its state
        # non-finite, and then the whole sample is rejected with nothing changed; only a
        # catch-up over several sub-steps needs a copy to roll back to.
        step_dt = dt + self._pending_dt
        observer_backup = (self.observer.__dict__.copy() if step_dt > MAX_SUBSTEP + dt
                           else None)
        c = self.config
        gating = not self._gates_released
        # Innovation gate on the prediction u_hat, before the step (open loop this sample).
        obs_outside = c.observer_gate > 0.0 and abs(v_pitot - self.observer.u_hat) > \
            c.observer_gate  # False while u_hat is still NaN (not initialised)
        hold_obs = logic.hold_observer or (gating and obs_outside)
        try:
            while step_dt > MAX_SUBSTEP + dt:  # catch up on rejected samples in bounded steps
                self.observer.update(v_pitot, theta, n_prop, MAX_SUBSTEP, rho, alpha,
                                     hold=hold_obs)
                step_dt -= MAX_SUBSTEP
            r2 = self.observer.update(v_pitot, theta, n_prop, step_dt, rho, alpha,
                                      hold=hold_obs)
        except ValueError:
            if observer_backup is not None:
                self.observer.__dict__.update(observer_backup)
            self._pending_dt += dt
            self._last = (*self._last[:-1], False)
            return self._last
        self._pending_dt = 0.0
        v_thrust = self.observer.v_thrust  # the prediction R2 was taken against
        # R1 (17): innovation of the wind EKF, held (no state change) after detection starts.
        r1 = self.ekf.update(v_pitot, v_gps, psi_gps, hold=logic.hold_ekf, gps_valid=gps_valid,
                             gate=c.ekf_gate if gating else 0.0)
        v_gps2air = self.ekf.v_gps2air
        if not math.isfinite(v_gps2air):  # no GPS sample yet: nothing to compare
            v_gps2air = v_thrust
        ekf_outside = gps_valid and c.ekf_gate > 0.0 and \
            r1 * r1 > c.ekf_gate * c.ekf_gate * self.ekf.innovation_var
        # Gates open again after gate_timeout s of continuous rejection without a hold, and
        # stay open until the innovations are back inside (re-acquisition).
        if not (obs_outside or ekf_outside):
            self._gated_time = 0.0
            self._gates_released = False
        elif not (logic.hold_ekf or logic.hold_observer or self._gates_released):
            self._gated_time += dt
            self._gates_released = self._gated_time >= c.gate_timeout
        # R3 (38): GPS+wind airspeed against thrust airspeed.
        r3 = residual_r3(v_gps2air, v_thrust)

        glrt1, glrt2, glrt3 = self.glrts
        white1, white2, white3 = self.whiteners
        if not gps_valid:  # R1 and R3 need GPS
            r1 = r3 = 0.0
        if self.time <= self.config.settle_time:
            # Estimators settle (Section VIII-E); detectors are not fed their transients.
            g1, g2, g3 = glrt1.statistic, glrt2.statistic, glrt3.statistic
        else:  # GLRT (42) on the prewhitened residuals (Fig. 8)
            if gps_valid:
                g1 = glrt1.update(white1.update(r1))
                g3 = glrt3.update(white3.update(r3))
            else:  # the GPS detectors keep their last statistic
                g1, g3 = glrt1.statistic, glrt3.statistic
            g2 = glrt2.update(white2.update(r2))
        # (47) least-squares slopes and levels of R1..R3 over the slope window.
        s1, s2, s3 = self.slopes
        r1_dot = s1.update(self.time, r1) if gps_valid else 0.0
        r2_dot = s2.update(self.time, r2)
        if gps_valid:
            s3.update(self.time, r3)
        # R4 (48) on the least-squares level and slope of R1, R2 (a sample-wise R would leave
        # the ellipse on noise alone); isolation by the signed levels of the raw residuals
        # (whitening keeps only 1 - sum a_i of an offset).
        d = logic.update((g1, g2, g3), s1.level, r1_dot, s2.level, r2_dot, dt,
                         (s1.level, s2.level, s3.level))

        ekf = self.ekf
        self._last = (
            r1, r2, r3, g1, g2, g3, d.r4, d.alarm, d.fault_code,
            d.hold_ekf or d.hold_observer, d.normal_restored,
            ekf.v_w, ekf.psi_w, ekf.a, self.observer.u_hat,
            self.observer.theta_uu, v_gps2air, v_thrust,
            g1 >= c.gamma1, g2 >= c.gamma2, g3 >= c.gamma3, True)
        return self._last

    # ------------------------------------------------------------------ whole trace
    def run(self, telemetry: Mapping[str, Any], dt: float) -> dict[str, np.ndarray]:
        """Diagnose a whole trace: ``telemetry`` maps input names to equal-length arrays.

        ``alpha`` defaults to 0 and ``gps_valid`` to True when absent; a ``time`` column, if
        present, is copied to the result.  Returns arrays named as :data:`OUTPUT_NAMES`.
        The diagnoser's state carries over, so consecutive calls continue one flight.
        """
        columns = _input_columns(telemetry)
        records = [self._step(*row, dt) for row in zip(*columns, strict=True)]
        out: dict[str, np.ndarray] = {}
        if "time" in telemetry:
            out["time"] = np.asarray(telemetry["time"], dtype=float)
        for j, name in enumerate(OUTPUT_NAMES):
            dtype = _OUTPUT_DTYPES[BY_NAME[name].kind]
            out[name] = np.array([rec[j] for rec in records], dtype=dtype)
        return out


def _input_columns(telemetry: Mapping[str, Any]) -> list[list[Any]]:
    """The input columns of a telemetry mapping as lists, checked for presence and length."""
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
            columns.append(col.tolist())
        else:
            columns.append([optional[name]] * n)
    return columns
