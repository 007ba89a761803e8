"""The identification checked on the simulator: a known airframe, fitted vs true parameters.

Fault-free flights of an aircraft model (``models/<name>.toml``, e.g. the Kestrel trainer)
are fitted (:func:`fit_config`) and calibrated (:func:`calibrate_config`) from a base design
(the paper's scheme or diagnoser v2: each gets what it needs); the same is done
with the model's *true* parameters given as known (so only the noise model is fitted).  Both
configurations then diagnose held-out flights (other seeds), fault free and with pitot steps
added to the logged airspeed ((45), the paper's Section VIII-C method): false alarms,
detection probability and delays are compared.  Used by tests/test_identify_sim.py (short
flights) and benchmarks/identify_kestrel.py (longer).

True parameters of the diagnoser's models for a plant model: mass, S, d_p as in the model;
(k_T0, k_T1) of (4) the tangent of the plant's k_T(J) at the trimmed cruise J
(:func:`airspeed_fdi.plant.propulsion.bilinear_fit`); Theta_uu the force balance (18) at
trim, (m g sin(alpha) - F_T) / (1/2 rho S V^2) (level flight: theta = alpha).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.config import DiagnoserConfig


def true_parameters(scenario: Any) -> dict[str, float]:
    """The diagnoser's physical parameters of the scenario's aircraft (module docstring)."""
    from airspeed_fdi.plant import isa
    from airspeed_fdi.plant.flight import pack_params
    from airspeed_fdi.plant.propulsion import bilinear_fit
    from airspeed_fdi.plant.trim import trim_level

    model, ap = scenario.aircraft, scenario.autopilot
    trim = trim_level(pack_params(model), ap.airspeed_cmd, ap.altitude_cmd,
                      model.airframe.fuel_mass)
    k_t0, k_t1 = bilinear_fit(model.propulsion, trim.advance_ratio)
    rho = isa.density(ap.altitude_cmd)
    qs = 0.5 * rho * model.airframe.wing_area * trim.airspeed**2
    theta_uu = (trim.mass * isa.G0 * np.sin(trim.alpha) - trim.thrust) / qs
    return {"mass": float(trim.mass), "wing_area": float(model.airframe.wing_area),
            "prop_diameter": float(model.propulsion.diameter), "k_t0": float(k_t0),
            "k_t1": float(k_t1), "theta_uu0": float(theta_uu),
            "cruise_j": float(trim.advance_ratio)}


def fly(scenario_path: str | Path, seeds: Sequence[int],
        duration_s: float) -> list[dict[str, np.ndarray]]:
    """Telemetry of fault-free flights of the scenario, one per seed."""
    from airspeed_fdi.plant.flight import simulate_flight
    from airspeed_fdi.plant.scenario import load_scenario

    sc = load_scenario(scenario_path)
    return [simulate_flight(sc.with_overrides({"seed": int(s), "duration_s": duration_s}))
            .telemetry for s in seeds]


def detection(config: DiagnoserConfig, flights: Sequence[dict[str, np.ndarray]],
              steps_m_s: Sequence[float], onsets_s: Sequence[float],
              horizon_s: float = 30.0) -> dict[str, Any]:
    """False alarms on the held-out flights and detection of pitot steps added to them.

    Each (flight, step, onset) is a run of the flight with the step from the onset (if the
    flight lasts until ``horizon_s`` after it: a simulated flight can end early in a loss of
    control); a step is detected when an alarm is raised within ``horizon_s`` after it.
    Returns false alarms, fault-free hours, per-step runs, P_D and delays [s], and the share
    isolated as pitot.
    """
    from airspeed_fdi.diagnoser import Diagnoser
    from airspeed_fdi.logs.replay import summarize

    fa, hours = 0, 0.0
    for tel in flights:
        out = Diagnoser(config).run(tel, dt=0.1)
        t = tel["time"]
        s = summarize(t, out, config)
        fa += len(s["alarms"])
        hours += float(np.sum(t >= config.settle_time)) * 0.1 / 3600.0
    per_step: dict[float, dict[str, Any]] = {}
    for a in steps_m_s:
        delays, pitot, runs = [], 0, 0
        for tel in flights:
            t = tel["time"]
            for onset in onsets_s:
                if t[-1] < onset + horizon_s:  # the flight ended (lost) before: no run
                    continue
                faulty = dict(tel)
                faulty["v_pitot"] = tel["v_pitot"] + np.where(t >= onset, a, 0.0)  # (45)
                keep = t < onset + horizon_s
                out = Diagnoser(config).run({k: v[keep] for k, v in faulty.items()}, dt=0.1)
                alarm = np.asarray(out["alarm"], bool)
                tk = t[keep]
                new = np.flatnonzero(alarm & (tk >= onset) & ~np.roll(alarm, 1))
                runs += 1
                if new.size:
                    delays.append(float(tk[new[0]] - onset))
                    pitot += int(out["fault_code"][new[0]] == 1)
        per_step[float(a)] = {"p_d": len(delays) / max(runs, 1), "runs": runs,
                              "median_delay_s": float(np.median(delays)) if delays else None,
                              "delays_s": delays, "pitot_share": pitot / max(len(delays), 1)}
    return {"false_alarms": fa, "hours": hours, "steps": per_step}


def equilibrium_airspeed(config: DiagnoserConfig, n: float, theta: float, rho: float) -> float:
    """Airspeed [m/s] at which (18) balances for shaft speed ``n`` [1/s] and pitch ``theta``
    [rad] with the config's thrust (3) and drag (29): the well-determined combination."""
    d = config.prop_diameter
    a = 0.5 * config.wing_area * config.theta_uu0  # u^2
    b = config.k_t1 * d**3 * n  # u
    c = config.k_t0 * d**4 * n * n - config.mass * 9.80665 * np.sin(theta) / rho
    roots = np.roots([a, b, c])
    real = roots[np.isreal(roots) & (roots.real > 0)].real
    return float(real.min()) if real.size else float("nan")


def force_slopes(config: DiagnoserConfig, n: float, u: float, rho: float) -> tuple[float,
                                                                                  float]:
    """(dF/du [N s/m], dF/dn [N s]) of the modelled force of (18), thrust (3) + drag (29),
    at shaft speed ``n`` [1/s] and airspeed ``u`` [m/s].

    F is a quadratic form in (n, u): near one cruise ray (J fixed) data determine F there and
    these two slopes, not its curvature in J, i.e. not the split between k_T0, k_T1 and
    Theta_uu (Euler: F = (n dF/dn + u dF/du) / 2).
    """
    d = config.prop_diameter
    dfdu = rho * (config.k_t1 * d**3 * n + config.wing_area * u * config.theta_uu0)
    dfdn = rho * (2.0 * config.k_t0 * d**4 * n + config.k_t1 * d**3 * u)
    return float(dfdu), float(dfdn)


def thresholds(config: DiagnoserConfig) -> dict[str, float]:
    """The thresholds a calibration set, by name: ``gamma1..3`` (detection "paper"), or
    each v2 detector's threshold [nats] keyed ``"<channel>.<detector>"`` and
    ``hold_fraction`` (detection "v2")."""
    from airspeed_fdi.v2_channels import threshold_field, v2_detector_names

    if config.detection == "v2":
        out = {n: float(getattr(config, threshold_field(*n.split("."))))
               for n in v2_detector_names(config)}
        return {**out, "hold_fraction": float(config.hold_fraction)}
    return {g: float(getattr(config, g)) for g in ("gamma1", "gamma2", "gamma3")}


def compare(scenario_path: str | Path, train_seeds: Sequence[int],
            test_seeds: Sequence[int], duration_s: float, rate_per_hour: float,
            steps_m_s: Sequence[float], onsets_s: Sequence[float], settle_time: float,
            base: DiagnoserConfig | None = None,
            others: dict[str, dict[str, float]] | None = None,
            flights: tuple[list[dict[str, np.ndarray]], list[dict[str, np.ndarray]]]
            | None = None) -> dict[str, Any]:
    """Fit + calibrate on ``train_seeds``, evaluate on ``test_seeds``: fitted vs true.

    ``base``: the design whose other fields are kept (the paper's scheme or diagnoser v2:
    fit and calibration set what that design needs); ``others``: more cases, name -> known
    values (e.g. another aircraft's parameters); ``flights``: the (training, held-out)
    telemetries already flown with those seeds and duration (else flown here).
    """
    import warnings

    from airspeed_fdi.identify import calibrate_config_report, fit_config_report
    from airspeed_fdi.plant.scenario import load_scenario

    truth = true_parameters(load_scenario(scenario_path))
    if flights is None:
        flights = (fly(scenario_path, train_seeds, duration_s),
                   fly(scenario_path, test_seeds, duration_s))
    train, test = flights
    sheet = {k: truth[k] for k in ("mass", "wing_area", "prop_diameter")}
    out: dict[str, Any] = {"truth": truth}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cases = {"fitted": dict(sheet), "true": {**sheet, **{k: truth[k] for k in
                                                           ("k_t0", "k_t1", "theta_uu0")}},
                 **(others or {})}
        for name, known in cases.items():
            cfg, fit = fit_config_report(train, base, settle_time=settle_time, **known)
            cfg, cal = calibrate_config_report(cfg, train, rate_per_hour)
            out[name] = {"config": cfg, "fit": fit, "calibration": cal,
                         "detection": detection(cfg, test, steps_m_s, onsets_s)}
    return out
