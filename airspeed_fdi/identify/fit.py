"""``fit_config``: a DiagnoserConfig for your aircraft from its fault-free flights.

What the data can tell is fitted, what they cannot is taken from a prior or the base
configuration and said so (a :class:`FitWarning` and a line in the :class:`FitReport`):

1. data-sheet values (``known``: any DiagnoserConfig field, plus ``prop_pitch`` [m] for the
   pitch scaling (2) of the prior propeller) are used as given;
2. the thrust map k_T(J) of (3)-(4) and the drag parameter(s) Theta of (29)/(28) from the
   force balance (18) (:mod:`airspeed_fdi.identify.force_balance`); flights without
   propeller speed get n_prop from the throttle map of
   :mod:`airspeed_fdi.logs.nprop_fallback`, fitted with the resulting thrust map (a flight
   with throttle only cannot identify k_T: the map absorbs it);
3. the bounds the observer's stability check (64) and the input check use (n_max, u_max,
   theta_uu_max) from the ranges flown, and the observer gain raised to (64) if below it;
4. with the diagnoser run over the flights with the alarm off: the pitot noise variance
   ekf_r = the variance of the EKF innovation R1 (17) (the paper's R = 0.25 m^2/s^2 is what
   R1 shows in moderate turbulence), and the AR prewhitening coefficients of every residual
   (the ``r<i>_ar<j>`` fields, Fig. 8) by least squares (:func:`airspeed_fdi.whitening.fit_ar`);
5. for a diagnoser v2 base (``detection = "v2"``), on the same pass: the H0 scales
   ``r<i>_sigma``, the gust reference ``v2_gust_p_ref`` and the clog ratio ``clog_ratio``
   (:func:`airspeed_fdi.identify.v2noise.fit_v2_noise`).

Thresholds are not touched: :func:`airspeed_fdi.identify.calibrate_config` sets them.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.identify.force_balance import (
    PRIOR_REL_STD,
    PRIOR_REL_STD_PITCH,
    THETA_PRIOR_STD,
    BalanceFit,
    fit_force_balance,
    prior_propeller,
    zero_thrust_j,
)
from airspeed_fdi.identify.passes import ar_fields, field_bounds, run_free, settled
from airspeed_fdi.identify.telemetry import Flight, fill_nprop, prepare

DATASHEET_EXTRA = {"prop_pitch": "propeller geometric pitch [m] (pitch scaling (2))"}
BOUND_MARGIN = 1.25  #: n_max, u_max = this times the largest value flown
EKF_R_FLOOR = 0.01  #: m^2/s^2, ekf_r is not set below this (0.1 m/s)
TRIM = 0.005  #: share trimmed off each tail before taking a variance
REFIT_RATIO = 2.0  #: re-run the pass when ekf_r changes by more than this factor
MIN_SETTLED = 100  #: settled samples needed for the noise fits


class FitWarning(UserWarning):
    """A parameter the data could not identify, and the assumption used instead."""


@dataclass
class FitReport:
    """What :func:`fit_config` fitted, how well, and what it assumed."""

    config: DiagnoserConfig
    flights: list[dict[str, Any]]  #: name, duration [s], samples, n_prop source
    known: dict[str, float]
    balance: BalanceFit | None
    ekf_r: float | None  #: fitted pitot noise variance [m^2/s^2] (None: known or not fitted)
    ar: dict[str, list[float]]  #: residual -> AR coefficients
    #: std of r1.. on the settled samples [m/s], and ``<r>_whitened_lag1``: the lag-1
    #: autocorrelation left after prewhitening (near 0: the AR model whitens)
    residual_std: dict[str, float]
    nprop_maps: dict[str, dict[str, Any]]  #: flight -> throttle map (flights without rpm)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: v2 base: field -> {"value", "samples", "hours", "from"} of the v2 noise fit
    v2_noise: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        b = self.balance
        return {"flights": self.flights, "known": self.known,
                "balance": None if b is None else {
                    "values": b.values, "std": b.std, "prior": b.prior,
                    "identified": b.identified, "determined": b.determined,
                    "force_rms_n": b.force_rms_n, "r2": b.r2,
                    "n_samples": b.n_samples, "j_range": b.j_range,
                    "inflation": b.inflation},
                "ekf_r": self.ekf_r, "ar": self.ar, "residual_std": self.residual_std,
                "nprop_maps": self.nprop_maps, "v2_noise": self.v2_noise,
                "warnings": self.warnings, "notes": self.notes,
                "config": self.config.to_dict()}

    def text(self) -> str:
        """A plain-text summary (what the CLI prints)."""
        c = self.config
        hours = sum(f["duration_s"] for f in self.flights) / 3600.0
        lines = [f"fit on {len(self.flights)} flight(s), {hours:.2f} h"]
        b = self.balance
        if b is not None:
            lines.append(f"force balance (18): {b.n_samples} samples, J {b.j_range[0]:.2f}.."
                         f"{b.j_range[1]:.2f}, residual {b.force_rms_n:.3g} N rms, "
                         f"R^2 {b.r2:.3f}")
            for k, v in b.values.items():
                src = "known" if k in self.known else (
                    f"+- {b.std[k]:.2g}" + ("" if b.identified[k] else " (prior: not "
                                             "identified)"))
                lines.append(f"  {k} = {v:.5g} {src}")
            lines.append(f"  zero-thrust J = {zero_thrust_j(c.k_t0, c.k_t1):.3g}")
        if self.ekf_r is not None:
            lines.append(f"pitot noise ekf_r = {self.ekf_r:.4g} m^2/s^2 "
                         f"({math.sqrt(self.ekf_r):.3g} m/s)")
        for r, a in self.ar.items():
            lines.append(f"prewhitening {r}: AR = {', '.join(f'{x:.3f}' for x in a)}, "
                         f"std {self.residual_std.get(r, float('nan')):.3g} m/s, lag-1 "
                         f"correlation after whitening "
                         f"{self.residual_std.get(f'{r}_whitened_lag1', float('nan')):.2f}")
        if self.v2_noise:
            lines.append("diagnoser v2 noise (fit_v2_noise):")
            for k, b in self.v2_noise.items():
                unit = "" if k == "clog_ratio" else " m/s"
                lines.append(f"  {k} = {b['value']:.4g}{unit} ({b['from']}; {b['samples']} "
                             f"samples, {b['hours']:.2f} h)")
        for name, m in self.nprop_maps.items():
            lines.append(f"n_prop of {name} from throttle: {m['model']}")
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _split_known(known: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    names = {f.name for f in dataclasses.fields(DiagnoserConfig)}
    cfg, extra = {}, {}
    for k, v in known.items():
        if k in names:
            cfg[k] = v
        elif k in DATASHEET_EXTRA:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"known {k}: expected a positive number of m, got {v!r}")
            extra[k] = float(v)
        else:
            raise ValueError(f"known: {k!r} is not a DiagnoserConfig field nor one of "
                             f"{', '.join(DATASHEET_EXTRA)}")
    return cfg, extra


def _trimmed_var(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    lo, hi = np.quantile(x, [TRIM, 1.0 - TRIM])
    return float(np.var(x[(x >= lo) & (x <= hi)]))


def _stable_ar(a: np.ndarray) -> bool:
    """A(q) = 1 - a_1 q^-1 - ... has its roots inside the unit circle."""
    roots = np.roots(np.concatenate(([1.0], -a)))
    return bool(np.all(np.abs(roots) < 1.0))


def fit_config_report(telemetries: Sequence[Mapping[str, Any]],
                      base: DiagnoserConfig | None = None, *,
                      names: Sequence[str] | None = None, dt: float | None = None,
                      **known: Any) -> tuple[DiagnoserConfig, FitReport]:
    """:func:`fit_config` and its :class:`FitReport` (``names`` label the flights in
    messages; ``dt`` [s] is the sample time, default the median time step)."""
    from airspeed_fdi.thrust_observer import stability_bound
    from airspeed_fdi.whitening import fit_ar

    base = base if base is not None else DiagnoserConfig()
    known_cfg, extra = _split_known(known)
    cfg = base.replace(**known_cfg)
    warn: list[str] = []
    notes: list[str] = []
    for k in ("mass", "wing_area", "prop_diameter"):
        if k not in known_cfg:
            warn.append(f"{k} not given: kept {getattr(cfg, k):g} of the base configuration; "
                        f"k_T and Theta are fitted relative to it (only their ratios to the "
                        f"mass enter the observer (32)), but the propeller prior may not fit")
    flights = prepare(telemetries, cfg, names, dt)
    with_rpm = [f for f in flights if f.nprop_map is None]
    two = cfg.observer_model == "two"
    k0, k1, assumption = prior_propeller(base.k_t0, base.k_t1, cfg.prop_diameter,
                                         extra.get("prop_pitch"))
    rel = PRIOR_REL_STD_PITCH if "prop_pitch" in extra else PRIOR_REL_STD
    prior = {"k_t0": (k0, rel * abs(k0)), "k_t1": (k1, rel * abs(k1)),
             "theta_uu0": (base.theta_uu0, THETA_PRIOR_STD),
             "theta_uualpha0": (base.theta_uualpha0, THETA_PRIOR_STD)}
    thrust_keys = ("k_t0", "k_t1", "theta_uu0") + (("theta_uualpha0",) if two else ())
    fixed = {k: float(known_cfg[k]) for k in thrust_keys if k in known_cfg}
    balance = None
    if not with_rpm:
        vals = {"k_t0": k0, "k_t1": k1}
        vals = {k: fixed.get(k, v) for k, v in vals.items()}
        cfg = cfg.replace(**vals)
        warn.append("no flight logs the propeller speed: k_t0, k_t1 and theta_uu0 cannot be "
                    f"identified from throttle (the throttle map absorbs them); assumed "
                    f"{assumption}, theta_uu0 = {cfg.theta_uu0:g}")
    else:
        try:
            balance = fit_force_balance(
                [f.telemetry for f in with_rpm], [f.dt for f in with_rpm], mass=cfg.mass,
                wing_area=cfg.wing_area, prop_diameter=cfg.prop_diameter, prior=prior,
                known=fixed, two_parameter=two)
        except ValueError as exc:
            cfg = cfg.replace(**{k: fixed.get(k, prior[k][0]) for k in ("k_t0", "k_t1")})
            warn.append(f"{exc}: assumed {assumption}, theta_uu0 = {cfg.theta_uu0:g}")
        if balance is not None:
            v = balance.values
            j_mid = 0.5 * sum(balance.j_range)
            if v["k_t0"] + v["k_t1"] * j_mid <= 0.0 or v["k_t1"] >= 0.0:
                warn.append(f"the force-balance fit gave a non-physical propeller (k_T0 = "
                            f"{v['k_t0']:.3g}, k_T1 = {v['k_t1']:.3g}: no thrust at the J "
                            f"flown or thrust rising with J); assumed {assumption} and "
                            "fitted Theta only")
                fixed.update({k: prior[k][0] for k in ("k_t0", "k_t1") if k not in fixed})
                balance = fit_force_balance(
                    [f.telemetry for f in with_rpm], [f.dt for f in with_rpm],
                    mass=cfg.mass, wing_area=cfg.wing_area, prop_diameter=cfg.prop_diameter,
                    prior=prior, known=fixed, two_parameter=two)
            for k, ok in balance.identified.items():
                if not ok:
                    what = assumption if k in ("k_t0", "k_t1") else \
                        f"the base configuration's {k} = {prior[k][0]:g}"
                    warn.append(f"{k}: not identified by these flights (J spread "
                                f"{balance.j_range[0]:.2f}..{balance.j_range[1]:.2f}; posterior "
                                f"std {balance.std[k]:.2g} vs prior {prior[k][1]:.2g}): it "
                                f"stays near the prior, {what}; fly a range of speeds and "
                                f"climbs or pass it with --known {k}=...")
                elif not balance.determined[k]:
                    warn.append(f"{k} = {balance.values[k]:.4g}: poorly determined by these "
                                f"flights (+- {balance.std[k]:.2g}; cruise at J "
                                f"{balance.j_range[0]:.2f}..{balance.j_range[1]:.2f} fixes "
                                "the net force and its slopes, not the split between "
                                "thrust and drag); the fitted value is used"
                                + (" and the observer adapts it in flight (33)"
                                   if k.startswith("theta") else "")
                                + "; longer flights over a range of speeds narrow it")
            cfg = cfg.replace(**{k: balance.values[k] for k in thrust_keys})
    # flights without rpm: n_prop from throttle with the fitted thrust map
    maps = {}
    for f in flights:
        if f.nprop_map is not None:
            f.telemetry.pop("n_prop", None)
            f.nprop_map = fill_nprop(f.telemetry, cfg, f.name)
            maps[f.name] = f.nprop_map.describe()
    # bounds of (64) and of the input check, from the ranges flown
    n_seen = np.concatenate([f.telemetry["n_prop"][np.isfinite(f.telemetry["n_prop"])]
                             for f in flights])
    u_seen = np.concatenate([f.telemetry["v_pitot"][np.isfinite(f.telemetry["v_pitot"])]
                             for f in flights])
    bounds: dict[str, float] = {}
    if "n_max" not in known_cfg and n_seen.size:
        bounds["n_max"] = float(BOUND_MARGIN * np.max(n_seen))
    if "u_max" not in known_cfg:
        bounds["u_max"] = float(BOUND_MARGIN * np.max(u_seen))
    if "theta_uu_max" not in known_cfg:
        bounds["theta_uu_max"] = max(cfg.theta_uu_max, 2.0 * abs(cfg.theta_uu0))
    cfg = cfg.replace(**bounds)
    if "observer_gain" not in known_cfg and hasattr(cfg, "observer_gain"):
        rho0 = 1.225
        t_nu = cfg.k_t1 * rho0 * cfg.prop_diameter**3
        bound = stability_bound(t_nu, cfg.n_max, cfg.mass, rho0, cfg.wing_area, cfg.u_max,
                                cfg.theta_uu_max)
        if cfg.observer_gain < bound:
            notes.append(f"observer_gain raised from {cfg.observer_gain:g} to the stability "
                         f"bound (64) x 1.2 = {1.2 * bound:.3g} 1/s")
            cfg = cfg.replace(observer_gain=float(1.2 * bound))
    cfg, ekf_r, ar, rstd, passes = _fit_noise(cfg, flights, known_cfg, warn, notes, fit_ar)
    v2_noise: dict[str, dict[str, Any]] = {}
    if cfg.detection == "v2" and passes is not None:
        cfg, v2_noise = _fit_v2(cfg, flights, *passes, known_cfg, warn)
    for w in warn:
        warnings.warn(FitWarning(w), stacklevel=3)
    report = FitReport(cfg, [{"name": f.name, "duration_s": f.duration_s,
                              "samples": int(f.telemetry["time"].size),
                              "n_prop": "throttle map" if f.nprop_map else "logged"}
                             for f in flights],
                       {k: known[k] for k in known}, balance, ekf_r, ar, rstd, maps, warn,
                       notes, v2_noise)
    return cfg, report


def _fit_v2(cfg: DiagnoserConfig, flights: list[Flight], outs: list[dict[str, np.ndarray]],
            masks: list[np.ndarray], known_cfg: dict[str, Any], warn: list[str]
            ) -> tuple[DiagnoserConfig, dict[str, dict[str, Any]]]:
    """The v2 noise parameters on the settled samples of the noise pass (with a GPS fix:
    the clog ratio compares the pitot with the GPS ground speed)."""
    from airspeed_fdi.identify.v2noise import contiguous_runs, fit_v2_noise

    segments = []
    for f, o, m in zip(flights, outs, masks, strict=True):
        tel = f.telemetry
        ok = m & np.isfinite(tel["v_pitot"]) & np.isfinite(tel["v_gps"])
        if "gps_valid" in tel:
            ok &= np.asarray(tel["gps_valid"], float) > 0.5
        for r in ("r1", "r2", "r3"):
            ok &= np.isfinite(np.asarray(o[r], float))
        for run in contiguous_runs(ok):
            segments.append({**{r: np.asarray(o[r], float)[run] for r in ("r1", "r2", "r3")},
                             "v_pitot": tel["v_pitot"][run], "v_gps": tel["v_gps"][run]})
    ar = {r: [getattr(cfg, f"{r}_ar1"), getattr(cfg, f"{r}_ar2")] for r in ("r1", "r2", "r3")}
    try:
        fit = fit_v2_noise(segments, flights[0].dt, cfg.clog_block_s, ar)
    except ValueError as exc:
        warn.append(f"{exc}: the v2 noise parameters (r<i>_sigma, v2_gust_p_ref, "
                    "clog_ratio) kept from the base configuration")
        return cfg, {}
    report = {k: {"value": v, **fit.basis[k]} for k, v in fit.values.items()
              if k not in known_cfg}
    return cfg.replace(**{k: b["value"] for k, b in report.items()}), report


def _fit_noise(cfg: DiagnoserConfig, flights: list[Flight], known_cfg: dict[str, Any],
               warn: list[str], notes: list[str], fit_ar: Any
               ) -> tuple[DiagnoserConfig, float | None, dict[str, list[float]],
                          dict[str, float], tuple[list, list] | None]:
    """ekf_r and the prewhitening coefficients from diagnoser passes (alarm off); also the
    last pass's (outputs, settled masks), None when too few samples settled."""
    shortest = min(f.duration_s for f in flights)
    settle = cfg.settle_time
    if shortest < cfg.settle_time + 60.0:
        settle = min(cfg.settle_time, 0.3 * shortest)
        notes.append(f"flights of {shortest:.0f} s: noise fitted on the samples after "
                     f"{settle:.0f} s (settle_time {cfg.settle_time:g} s is longer)")
    ekf_r = None
    for _ in range(2):
        outs = run_free(cfg, flights)
        masks = [settled(cfg, f, o, settle) for f, o in zip(flights, outs, strict=True)]
        if sum(int(m.sum()) for m in masks) < MIN_SETTLED:
            warn.append(f"fewer than {MIN_SETTLED} settled fault-free samples: ekf_r and the "
                        "prewhitening coefficients kept from the base configuration")
            return cfg, None, {}, {}, None
        if "ekf_r" in known_cfg or not hasattr(cfg, "ekf_r") or "r1" not in outs[0]:
            break  # known, or a design without the EKF's R1
        r1 = np.concatenate([o["r1"][m] for o, m in zip(outs, masks, strict=True)])
        new = max(_trimmed_var(r1), EKF_R_FLOOR)
        ratio = new / cfg.ekf_r
        cfg = cfg.replace(ekf_r=new)
        ekf_r = new
        if 1.0 / REFIT_RATIO <= ratio <= REFIT_RATIO:
            break
    ar: dict[str, list[float]] = {}
    rstd: dict[str, float] = {}
    changes: dict[str, float] = {}
    for r, fields in ar_fields(cfg).items():
        if all(k in known_cfg for k in fields) or r not in outs[0]:
            continue
        x = np.concatenate([o[r][m] for o, m in zip(outs, masks, strict=True)])
        x = x[np.isfinite(x)]
        if x.size < max(MIN_SETTLED, 10 * len(fields)):
            warn.append(f"{r}: too few finite settled samples ({x.size}) for its prewhitening; "
                        f"kept {', '.join(fields)} of the base configuration")
            continue
        rstd[r] = float(np.std(x))
        a = fit_ar(x, len(fields))
        clipped = np.array([np.clip(v, *field_bounds(cfg, k)) for v, k in zip(a, fields,
                                                                              strict=True)])
        if not np.allclose(clipped, a) or not _stable_ar(clipped):
            warn.append(f"{r}: the AR fit ({', '.join(f'{v:.3g}' for v in a)}) is outside the "
                        "fields' bounds or unstable; shrunk towards no prewhitening")
            while not _stable_ar(clipped):
                clipped = 0.9 * clipped
        ar[r] = [round(float(v), 4) for v in clipped]
        e = x[len(fields):] - sum(a_i * x[len(fields) - i - 1:x.size - i - 1]
                                  for i, a_i in enumerate(ar[r]))
        e = e - e.mean()
        rstd[f"{r}_whitened_lag1"] = float(np.dot(e[1:], e[:-1]) / np.dot(e, e))
        changes.update({k: v for k, v in zip(fields, ar[r], strict=True)
                        if k not in known_cfg})
    return cfg.replace(**changes), ekf_r, ar, rstd, (outs, masks)


def fit_config(telemetries: Sequence[Mapping[str, Any]], base: DiagnoserConfig | None = None,
               **known: Any) -> DiagnoserConfig:
    """A DiagnoserConfig for the aircraft that flew ``telemetries`` (module docstring).

    Args:
        telemetries: fault-free flights, each a telemetry dict with the names of
            :mod:`airspeed_fdi.signals` (as :meth:`airspeed_fdi.Diagnoser.run` takes it):
            time [s], v_pitot, v_gps [m/s], psi_gps, theta [rad], h_p [m], n_prop [1/s]
            or throttle [0..1]; alpha [rad] and gps_valid optional.
        base: the configuration whose other fields are kept (default: the library's).
        **known: data-sheet values, e.g. ``mass=2.9, wing_area=0.55, prop_diameter=0.28``:
            any DiagnoserConfig field, plus ``prop_pitch`` [m]; an unknown key raises
            ValueError naming it.

    Non-identifiable parameters raise :class:`FitWarning` naming them and the assumption
    used; :func:`fit_config_report` returns the :class:`FitReport` too.  ValueError (a
    :class:`~airspeed_fdi.identify.telemetry.TelemetryError`) names the flight and signal
    when a flight cannot be used.
    """
    return fit_config_report(telemetries, base, **known)[0]
