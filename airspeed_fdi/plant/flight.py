"""The step-able aircraft simulation and the whole-flight function built on it.

``AircraftSim(scenario)`` holds the state of one flight; each :meth:`AircraftSim.step`
advances one telemetry sample: the autopilot acts on the last sample's measurements, the
dynamics are integrated with fixed-step RK4 at the internal rate, the sensors sample the new
state. :func:`simulate_flight_steps` is exactly the loop of ``step`` (so an FMU calling
``step`` per communication step reproduces it bit for bit); :func:`simulate_flight` runs the
same flight in one compiled loop (:mod:`airspeed_fdi.plant.kernel`, equal bit for bit, tested)
when numba is there. All state is plain floats, tuples, numpy arrays and
``numpy.random.Generator`` objects: the simulator pickles and deep-copies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.plant import backend as backends
from airspeed_fdi.plant import dynamics as dyn
from airspeed_fdi.plant import isa
from airspeed_fdi.plant.autopilot import Autopilot, square_waypoints
from airspeed_fdi.plant.conditions import (
    DISTURBANCE_TRUTH_KEYS,
    disturbance_truth,
    disturbance_truth_columns,
)
from airspeed_fdi.plant.envelope import RollMonitor, loss_of_control
from airspeed_fdi.plant.faults import Faults, ramp_profile
from airspeed_fdi.plant.scenario import AircraftModel, Scenario
from airspeed_fdi.plant.sensors import N_ALPHA, N_HP, N_NPROP, N_THETA, Sensors, quantise
from airspeed_fdi.plant.trim import trim_level
from airspeed_fdi.plant.wind import Turbulence, gust_block, gust_list, mean_wind

TELEMETRY_KEYS = ("time", "v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p",
                  "gps_valid", "throttle")
TRUTH_KEYS = ("time", "v_air_true", "wind_speed_true", "wind_dir_true", "fault_active",
              "fault_value", "v_pitot_healthy", "wind_speed_mean", "wind_dir_mean", "north",
              "east", "altitude", "airspeed_mean_air", "gamma", "heading", "bank",
              "alpha_true", "beta_true", "theta_true", "n_prop_true", "thrust", "drag",
              "advance_ratio", "mass", "v_ground", "course", "throttle_effective",
              "autopilot_mode", "roll_rate", "roll_rate_rms", *DISTURBANCE_TRUTH_KEYS)
BOOL_KEYS = ("gps_valid", "fault_active", "in_patch")
BLOCK_SAMPLES = 600  #: turbulence/gust block length in telemetry samples


def pack_params(model: AircraftModel, g: float = isa.G0) -> tuple[float, ...]:
    """The parameter tuple of :mod:`airspeed_fdi.plant.dynamics` (indices P_*)."""
    a, pr, c = model.airframe, model.propulsion, model.control
    values = {
        dyn.P_MASS_EMPTY: a.mass_empty, dyn.P_S: a.wing_area, dyn.P_CLA: a.cl_alpha,
        dyn.P_A0: a.alpha_0, dyn.P_CD0: a.cd0, dyn.P_K: a.k_induced,
        dyn.P_TAU_R: a.roll_time_constant, dyn.P_PDA: a.roll_rate_per_aileron,
        dyn.P_TAU_A: a.aileron_time_constant, dyn.P_AIL_MAX: a.aileron_max,
        dyn.P_VD: a.design_airspeed, dyn.P_D: pr.diameter, dyn.P_KT0: pr.kt_0,
        dyn.P_KT1: pr.kt_1, dyn.P_KT2: pr.kt_2, dyn.P_KQ0: pr.kq_0, dyn.P_KQ1: pr.kq_1,
        dyn.P_KQ2: pr.kq_2, dyn.P_JMAX: pr.j_max, dyn.P_INERTIA: pr.inertia,
        dyn.P_QPK: pr.torque_peak, dyn.P_NPK: pr.n_torque_peak, dyn.P_NW: pr.n_torque_width,
        dyn.P_IDLE: pr.idle_fraction, dyn.P_NMAX: pr.n_max, dyn.P_F0: pr.friction_0,
        dyn.P_F1: pr.friction_1, dyn.P_TAU_E: pr.throttle_time_constant, dyn.P_BSFC: pr.bsfc,
        dyn.P_TAU_GAM: c.tau_gamma, dyn.P_KPHI: c.k_phi, dyn.P_KP: c.k_p, dyn.P_G: g,
        dyn.P_NZ_MAX: c.load_factor_max,
    }
    assert len(values) == dyn.N_PARAM
    return tuple(float(values[i]) for i in range(dyn.N_PARAM))


@dataclass
class Flight:
    """One simulated flight: telemetry (the diagnoser's inputs), truth and how it ended."""

    telemetry: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    scenario: Scenario
    loss_of_control_time: float | None = None
    loss_of_control_reason: str | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.telemetry["time"][-1])

    def to_csv(self, directory: str | Path) -> tuple[Path, Path]:
        """Write ``telemetry.csv`` and ``truth.csv`` (first column ``time``) to ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, table in (("telemetry", self.telemetry), ("truth", self.truth)):
            keys = list(table)
            data = np.column_stack([np.asarray(table[k], dtype=float) for k in keys])
            path = directory / f"{name}.csv"
            np.savetxt(path, data, delimiter=",", header=",".join(keys), comments="",
                       fmt="%.10g")
            paths.append(path)
        return paths[0], paths[1]


class AircraftSim:
    """Step-able simulation of one scenario (see module docstring)."""

    def __init__(self, scenario: Scenario) -> None:
        self._init_models(scenario)
        self._new_block()
        self._kb = 1  # the initial sample reads the first disturbance sample
        self.u = self._inputs()
        self.sample = self._measure()
        self._kb = 0
        self._check_envelope(self.sample)

    def _init_models(self, scenario: Scenario) -> None:
        """Everything up to the first sample: models, trim, generators (seeded, drawn)."""
        self.scenario = scenario
        model, fl = scenario.aircraft, scenario.flight
        self.backend = backends.resolve(fl.backend)
        self._advance, self._aero = backends.functions(self.backend)
        self.sample_time = fl.sample_time_s
        self.nsub = int(round(fl.internal_rate_hz * fl.sample_time_s))
        self.dt = self.sample_time / self.nsub
        self.params = pack_params(model)
        self.g = self.params[dyn.P_G]
        rng_turb, rng_sens, rng_gust, rng_fault = (
            np.random.Generator(np.random.PCG64(s))
            for s in np.random.SeedSequence(fl.seed).spawn(4))
        ap = scenario.autopilot
        self.trim = trim_level(self.params, ap.airspeed_cmd, ap.altitude_cmd,
                               model.airframe.fuel_mass)
        self.turbulence = Turbulence(scenario.wind.turbulence, scenario.wind.turbulence_scale,
                                     ap.altitude_cmd, ap.airspeed_cmd, self.dt, rng_turb,
                                     scenario.wind.turbulence_intermittency,
                                     scenario.wind.patch_length_m)
        self.gusts = gust_list(scenario.wind, fl.duration_s, rng_gust)
        self.faults = Faults(scenario.fault, fl.duration_s, rng_fault)
        self.autopilot = Autopilot(ap, model.control, self.trim.throttle,
                                   model.airframe.design_airspeed, self.sample_time, self.g)
        # start mid-way along the leg flown first, trimmed, heading along the leg
        wps = square_waypoints(ap)
        a, b = wps[-1], wps[0]
        north0, east0 = 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])
        psi0 = math.atan2(b[1] - a[1], b[0] - a[0])
        y = [0.0] * dyn.N_STATE
        y[dyn.X_N], y[dyn.X_E], y[dyn.X_H] = north0, east0, ap.altitude_cmd
        y[dyn.X_V], y[dyn.X_PSI] = ap.airspeed_cmd, psi0
        y[dyn.X_NPROP], y[dyn.X_THR] = self.trim.n_prop, self.trim.throttle
        y[dyn.X_FUEL] = model.airframe.fuel_mass
        self.y = tuple(y)
        self.autopilot.start_leg(north0, east0)
        self.commands = (0.0, 0.0, self.trim.throttle, 1.0)
        self.speed_hold = True
        rho0 = isa.density(ap.altitude_cmd)
        p_s0 = isa.pressure(ap.altitude_cmd)
        p_t0 = p_s0 + 0.5 * rho0 * ap.airspeed_cmd**2
        self.sensors = Sensors(model.sensors, self.sample_time, rng_sens, p_t0)
        self.mass_nominal = model.airframe.mass
        self.roll_monitor = RollMonitor(model.envelope.roll_rms_window_s, self.sample_time)
        self.k_sample = 0
        self.time = 0.0
        self.done = False
        self.loss_of_control_time: float | None = None
        self.loss_of_control_reason: str | None = None
        self._block_start = 0  # internal-step index where the current block starts
        self._kb = 0  # internal-step index within the block

    # ---------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        """State without the (possibly compiled) dynamics functions: re-resolved on load."""
        state = self.__dict__.copy()
        del state["_advance"], state["_aero"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._advance, self._aero = backends.functions(self.backend)

    # ---------------------------------------------------------------- disturbances
    def _new_block(self) -> None:
        n = BLOCK_SAMPLES * self.nsub
        tu, tv, tw, env = self.turbulence.block_with_envelope(n)
        t = (self._block_start + np.arange(n)) * self.dt
        gn, ge, gd = gust_block(self.gusts, t)
        arrays = (tu, tv, tw, gn, ge, gd)
        if self.backend == "python":
            self._dist = tuple(x.tolist() for x in arrays)
        else:
            self._dist = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in arrays)
        self._envelope = env.tolist()

    def _disturbance_truth(self) -> dict[str, float | bool]:
        """The turbulence and patch truth of the sample just integrated (conditions.py)."""
        k = max(self._kb - 1, 0)
        return disturbance_truth(float(self._dist[0][k]), float(self._dist[1][k]),
                                 float(self._dist[2][k]), self._envelope[k],
                                 self.turbulence.sigmas[0])

    def _inputs(self) -> tuple[float, ...]:
        gam_c, phi_c, thr_c, sched = self.commands
        kt, kq, eng = self.faults.propulsion(self.time)
        h = self.y[dyn.X_H]
        wn, we, dwn, dwe = mean_wind(self.scenario.wind, h)
        return (gam_c, phi_c, thr_c, sched, kt, kq, eng, isa.density(h), wn, we, dwn, dwe, h)

    # ---------------------------------------------------------------- stepping
    def step(self, speed_hold_enable: bool = True) -> dict[str, Any]:
        """Advance one telemetry sample and return it (telemetry and truth names).

        ``speed_hold_enable`` false selects the fixed-throttle fail-safe mode for this
        sample. On a finished flight (duration reached or control lost) this returns the
        last sample again with ``done`` true.
        """
        if self.done:
            return {**self.sample, "done": True}
        s = self.sample
        self.speed_hold = bool(speed_hold_enable)
        self.commands = self.autopilot.command(
            s["v_pitot"], s["h_p"], s["v_gps"], s["psi_gps"], self._gps_north, self._gps_east,
            self.speed_hold)
        self.u = self._inputs()
        if self._kb + self.nsub > BLOCK_SAMPLES * self.nsub:
            self._block_start += BLOCK_SAMPLES * self.nsub
            self._kb = 0
            self._new_block()
        y_new = self._advance(self.y, self.u, self.params, *self._dist, self._kb, self.nsub,
                              self.dt)
        self._kb += self.nsub
        self.k_sample += 1
        self.time = self.k_sample * self.sample_time
        if not math.isfinite(sum(y_new)):  # a NaN or inf anywhere in the state
            self._finish("non-finite state")
            return {**self.sample, "done": True}
        self.y = y_new
        sample = self._measure()
        self.sample = sample
        self._check_envelope(sample)
        if self.time >= self.scenario.flight.duration_s - 1e-9:
            self.done = True
        sample["done"] = self.done
        return sample

    def _finish(self, reason: str) -> None:
        self.done = True
        self.loss_of_control_time = self.time
        self.loss_of_control_reason = reason

    def _check_envelope(self, s: dict[str, Any]) -> None:
        reason = loss_of_control(s["v_air_true"], self._alpha_t,
                                 self.scenario.aircraft.airframe.alpha_stall, s["bank"],
                                 s["gamma"], s["altitude"], s["roll_rate_rms"],
                                 self.scenario.aircraft.envelope)
        if reason is not None:
            self._finish(reason)

    # ---------------------------------------------------------------- sensors + truth
    def _measure(self) -> dict[str, Any]:
        y, u, t, p = self.y, self.u, self.time, self.params
        k = max(self._kb - 1, 0)
        dist = [d[k] for d in self._dist]
        a = self._aero(y, u, p, *dist)
        self._alpha_t = float(a[dyn.A_ALPHA_T])
        sens, sp = self.sensors, self.sensors.p
        row = sens._next_noise()
        h = y[dyn.X_H]
        rho = u[dyn.U_RHO]
        p_s = isa.pressure(h)
        vrel, alpha_t, beta = a[dyn.A_VREL], a[dyn.A_ALPHA_T], a[dyn.A_BETA]
        u_body = vrel * math.cos(alpha_t) * math.cos(beta)  # (6)
        k_in, leak = self.faults.pitot_line(t)
        healthy, lined = sens.pitot(u_body, rho, p_s, k_in, leak, sens.pitot_noise(row))
        healthy = quantise(healthy, sp.pitot_quantum)
        lined = quantise(lined, sp.pitot_quantum)
        v_pitot = self.faults.pitot_additive(t, lined)
        # ground velocity: air-relative velocity plus the mean wind (kinematics of dynamics)
        v, gam, psi, phi = y[dyn.X_V], y[dyn.X_GAM], y[dyn.X_PSI], y[dyn.X_PHI]
        wn, we = u[dyn.U_WN] + u[dyn.U_DWN_DH] * (h - u[dyn.U_H0]), \
            u[dyn.U_WE] + u[dyn.U_DWE_DH] * (h - u[dyn.U_H0])
        cg, sg, cp, spsi = math.cos(gam), math.sin(gam), math.cos(psi), math.sin(psi)
        v_n, v_e = v * cg * cp + wn, v * cg * spsi + we
        v_gps, psi_gps, gps_n, gps_e, gps_valid = sens.gps(v_n, v_e, y[dyn.X_N], y[dyn.X_E],
                                                           row)
        v_gps, psi_gps = self.faults.gps(t, v_gps, psi_gps)
        self._gps_north, self._gps_east = gps_n, gps_e
        sens.sample_index += 1
        alpha_b = a[dyn.A_ALPHA_B]
        theta_true = gam + alpha_b * math.cos(phi)
        theta = theta_true + sens.theta_bias + sp.theta_noise * row[N_THETA]
        n_prop = y[dyn.X_NPROP] + sp.n_prop_noise * row[N_NPROP]
        h_p = quantise(isa.pressure_altitude(p_s) + sens.h_p_bias + sp.h_p_noise * row[N_HP],
                       sp.h_p_quantum)
        # the autopilot's alpha estimate: lift balance on the measured airspeed
        af = self.scenario.aircraft.airframe
        n_z = a[dyn.A_FUP] / (a[dyn.A_MASS] * self.g)
        q_meas = 0.5 * isa.density_at_pressure(p_s) * max(v_pitot, 15.0) ** 2
        alpha_hat = af.alpha_0 + n_z * self.mass_nominal * self.g / (q_meas * af.wing_area
                                                                     * af.cl_alpha)
        alpha_hat = min(max(alpha_hat + sp.alpha_noise * row[N_ALPHA], -0.5), 0.5)
        # truth: total wind at the aircraft (mean + turbulence + gust), NED
        wx, wy, wz = a[dyn.A_WX], a[dyn.A_WY], a[dyn.A_WZ]
        w_n = wn + wx * cg * cp - wy * spsi + wz * sg * cp
        w_e = we + wx * cg * spsi + wy * cp + wz * sg * spsi
        fault_active = self.faults.active(t)
        if self.faults.type in ("gps_bias", "gps_course"):
            fs = self.faults.spec
            fault_value = ramp_profile(t, fs.onset_s, fs.magnitude, fs.rate)
        elif self.faults.type in ("thrust_loss", "prop_damage", "engine_failure"):
            kt, kq, eng = self.faults.propulsion(t)
            fault_value = 1.0 - (eng if self.faults.type == "engine_failure" else kt)
        else:
            fault_value = v_pitot - healthy
        return {
            "time": t, "v_pitot": v_pitot, "v_gps": v_gps, "psi_gps": psi_gps, "theta": theta,
            "n_prop": n_prop, "alpha": alpha_hat, "h_p": h_p, "gps_valid": gps_valid,
            "throttle": self.commands[2],
            "v_air_true": vrel, "wind_speed_true": math.hypot(w_n, w_e),
            "wind_dir_true": math.atan2(w_e, w_n) % (2.0 * math.pi),
            "fault_active": fault_active, "fault_value": fault_value,
            "v_pitot_healthy": healthy, "wind_speed_mean": math.hypot(wn, we),
            "wind_dir_mean": math.atan2(we, wn) % (2.0 * math.pi),
            "north": y[dyn.X_N], "east": y[dyn.X_E], "altitude": h, "airspeed_mean_air": v,
            "gamma": gam, "heading": psi % (2.0 * math.pi), "bank": phi,
            "alpha_true": alpha_t, "beta_true": beta, "theta_true": theta_true,
            "n_prop_true": y[dyn.X_NPROP], "thrust": a[dyn.A_THRUST], "drag": a[dyn.A_DRAG],
            "advance_ratio": a[dyn.A_J], "mass": a[dyn.A_MASS],
            "v_ground": math.hypot(v_n, v_e), "course": math.atan2(v_e, v_n) % (2 * math.pi),
            "throttle_effective": y[dyn.X_THR], "autopilot_mode": 1.0 if self.speed_hold
            else 0.0, "roll_rate": y[dyn.X_P],
            "roll_rate_rms": self.roll_monitor.update(y[dyn.X_P]),
            **self._disturbance_truth(),
        }

    _gps_north = 0.0  #: last GPS position fix (the autopilot navigates on it) [m]
    _gps_east = 0.0
    _alpha_t = 0.0  #: true angle of attack of the last sample, for the stall check [rad]


def simulate_flight(scenario: Scenario,
                    speed_hold_enable: bool | np.ndarray | None = None) -> Flight:
    """Simulate a whole flight: the loop of :meth:`AircraftSim.step`, compiled.

    ``speed_hold_enable``: None/True (speed hold throughout), False (fail-safe throughout), or
    a boolean array per step. The flight ends at the scenario's duration or at loss of
    control (arrays then end at ``loss_of_control_time``, all finite).

    With the numba backend the whole flight runs in one compiled loop
    (:mod:`airspeed_fdi.plant.kernel`) that gives the step loop's flight bit for bit;
    the Python backend runs :func:`simulate_flight_steps`.
    """
    n_steps, enable = _enable_per_step(scenario, speed_hold_enable)
    if backends.resolve(scenario.flight.backend) != "numba":
        return simulate_flight_steps(scenario, speed_hold_enable)
    from airspeed_fdi.plant import kernel

    sim = AircraftSim.__new__(AircraftSim)
    sim._init_models(scenario)
    out, n, reason, lost_t, dist = kernel.run_compiled(sim, n_steps, enable)
    row = {k: i for i, k in enumerate(kernel.OUT_KEYS)}
    tables = []
    for keys in (TELEMETRY_KEYS, TRUTH_KEYS):
        keys = [k for k in keys if k in row]
        # one block per table (so holding the telemetry does not hold the truth), a row each
        block = out[[row[k] for k in keys], :n]
        tables.append({k: (block[i] != 0.0 if k in BOOL_KEYS else block[i])
                       for i, k in enumerate(keys)})
    # the disturbance truth: sample 0 reads disturbance 0, sample i > 0 the last internal
    # step of its interval, (i * nsub - 1), as AircraftSim._measure
    idx = np.maximum(np.arange(n) * sim.nsub - 1, 0)
    tu, tv, tw, env = (x[idx] for x in dist)
    tables[1].update(disturbance_truth_columns(tu, tv, tw, env, sim.turbulence.sigmas[0]))
    return Flight(telemetry=tables[0], truth=tables[1], scenario=scenario,
                  loss_of_control_time=lost_t, loss_of_control_reason=reason,
                  info=_info(sim, n, "compiled"))


def simulate_flight_steps(scenario: Scenario,
                          speed_hold_enable: bool | np.ndarray | None = None) -> Flight:
    """:func:`simulate_flight` as the plain loop of :meth:`AircraftSim.step` (the reference).

    What an FMU calling ``step`` per communication step reproduces; the compiled kernel is
    tested against it.
    """
    sim = AircraftSim(scenario)
    n_steps, enable = _enable_per_step(scenario, speed_hold_enable)
    samples = [sim.sample]
    for i in range(n_steps):
        if sim.done:
            break
        s = sim.step(bool(enable[i]))
        if s["done"] and sim.loss_of_control_reason == "non-finite state":
            break
        samples.append(s)
    return _to_flight(samples, scenario, sim)


def _enable_per_step(scenario: Scenario, speed_hold_enable: bool | np.ndarray | None
                     ) -> tuple[int, np.ndarray]:
    """(steps of the flight, speed-hold flag per step; missing steps hold speed)."""
    n_steps = int(round(scenario.flight.duration_s / scenario.flight.sample_time_s))
    if speed_hold_enable is None or isinstance(speed_hold_enable, bool):
        return n_steps, np.full(n_steps, speed_hold_enable is not False)
    given = np.asarray(speed_hold_enable).ravel()[:n_steps].astype(bool)
    enable = np.ones(n_steps, dtype=bool)
    enable[:len(given)] = given
    return n_steps, enable


def _info(sim: AircraftSim, samples: int, engine: str) -> dict[str, Any]:
    return {"backend": sim.backend, "engine": engine, "trim": sim.trim,
            "internal_rate_hz": 1.0 / sim.dt, "samples": samples}


def _to_flight(samples: list[dict[str, Any]], scenario: Scenario, sim: AircraftSim) -> Flight:
    def column(key: str) -> np.ndarray:
        return np.array([s[key] for s in samples], dtype=bool if key in BOOL_KEYS else float)

    telemetry = {k: column(k) for k in TELEMETRY_KEYS}
    truth = {k: column(k) for k in TRUTH_KEYS}
    return Flight(telemetry=telemetry, truth=truth, scenario=scenario,
                  loss_of_control_time=sim.loss_of_control_time,
                  loss_of_control_reason=sim.loss_of_control_reason,
                  info=_info(sim, len(samples), "steps"))
