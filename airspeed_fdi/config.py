"""Configuration of the diagnoser: one frozen dataclass, defaults and units in one place.

Every field carries ``metadata`` with its ``unit``, a ``description`` and, where physical,
``min``/``max``; the FMU adapter turns each field into an FMI parameter from that metadata, so
the names here are the FMU's parameter names too.  Defaults reproduce the paper's scheme
(Hansen & Blanke): gamma_1 = 3000, gamma_2 = 100, hold at gamma_i / 2, one-parameter observer.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from airspeed_fdi.channels import (
    ChannelConfig,
    DetectorConfig,
    detectors_from_json,
    detectors_to_json,
    flat_from_tables,
    legacy_channels,
)
from airspeed_fdi.decision import ALARM_RULES
from airspeed_fdi.params import check_value, param
from airspeed_fdi.propeller import BANSHEE_DIAMETER_M, BANSHEE_K_T0, BANSHEE_K_T1

ISOLATIONS = ("table", "direction")
OBSERVER_MODELS = ("one", "two")
NULL_SCALES = ("h1", "refit")
#: "paper": the Cauchy GLRTs of the paper (42); "v2": matched Huber GLRs, floating
#: thresholds, the clog channel and ray isolation (docs/v2-design.md section 4)
DETECTIONS = ("paper", "v2")


@dataclass(frozen=True)
class DiagnoserConfig:
    """All parameters of :class:`airspeed_fdi.Diagnoser` (SI units, angles in rad)."""

    # --- airframe and propeller (thrust observer, Section VI)
    mass: float = param(70.0, "kg", "aircraft mass m", 0.0, strict_lo=True)
    wing_area: float = param(2.0, "m2", "reference (wing) area S", 0.0, strict_lo=True)
    prop_diameter: float = param(BANSHEE_DIAMETER_M, "m", "propeller diameter d_p", 0.0,
                              strict_lo=True)
    k_t0: float = param(BANSHEE_K_T0, "1", "thrust coefficient k_T0 of (4)")
    k_t1: float = param(BANSHEE_K_T1, "1", "thrust coefficient slope k_T1 of (4)")
    # --- thrust observer (28)-(37)
    observer_model: str = param("one", "", "'one' = (29)/(36), 'two' = (28)/(34) uses alpha",
                        choices=OBSERVER_MODELS)
    observer_gain: float = param(0.5, "1/s", "observer gain L of (32)", 0.0, strict_lo=True)
    theta_uu0: float = param(-0.035, "1", "initial Theta_uu (from earlier fault-free flights)")
    theta_uualpha0: float = param(0.0, "1/rad", "initial Theta_uualpha (two-parameter model)")
    adaptation_gain: float = param(
        1e-5, "1", "scale gamma_a on the adaptation law (33) (the unit factors of the Lyapunov "
        "matrix (54)); 1 adapts far too fast on 0.5 m/s pitot noise, 1e-3 absorbs ramps", 0.0)
    n_max: float = param(150.0, "1/s", "largest shaft speed: bound (64) and input check", 0.0,
                      strict_lo=True)
    u_max: float = param(80.0, "m/s", "largest airspeed, for the bound (64)", 0.0, strict_lo=True)
    theta_uu_max: float = param(0.1, "1", "largest |Theta_uu|, for the bound (64)", 0.0)
    theta_uualpha_max: float = param(0.5, "1/rad", "largest |Theta_uualpha|, for (64)", 0.0)
    alpha_max: float = param(0.3, "rad", "largest angle of attack, for the bound (64)", 0.0)
    observer_gate: float = param(
        3.0, "m/s", "observer runs open loop for a sample whose |R2| exceeds this, so a step "
        "is not absorbed before the GLRT sees it; 0 = off (the paper)", 0.0)
    # --- wind EKF (5)-(17)
    ekf_gate: float = param(
        5.0, "1", "EKF skips the measurement update when |R1| > gate sqrt(S) (innovation "
        "gate); 0 = off (the paper)", 0.0)
    gate_timeout: float = param(5.0, "s", "after this long gated without a detection, the "
                             "gates open again (re-acquisition)", 0.0)
    # Measured (docs/tuning.md): 1e-2 lets the EKF follow Dryden gusts and lifts step detection
    # (6.5 m/s: P_D 0.54 -> 0.93, 10 m/s in 2.1 s) but absorbs the slow clog into the wind so
    # R1 misses it under the paper's alarm rule; kept at 1e-4 (clog detected with any two).
    ekf_q_wind_speed: float = param(1e-4, "m2/s2", "random-walk variance of v_w per sample", 0.0)
    ekf_q_wind_dir: float = param(1e-5, "rad2", "random-walk variance of psi_w per sample", 0.0)
    ekf_q_scale: float = param(1e-9, "1", "random-walk variance of a per sample", 0.0)
    ekf_r: float = param(0.25, "m2/s2", "pitot measurement noise variance R", 0.0, strict_lo=True)
    wind_speed0: float = param(0.0, "m/s", "initial wind speed estimate", 0.0)
    wind_dir0: float = param(0.0, "rad", "initial wind direction (towards which it blows)")
    pitot_scale0: float = param(1.0, "1", "initial pitot scale a of (6)", 0.0, strict_lo=True)
    ekf_p0_wind_speed: float = param(25.0, "m2/s2", "initial variance of v_w", 0.0)
    ekf_p0_wind_dir: float = param(3.0, "rad2", "initial variance of psi_w", 0.0)
    ekf_p0_scale: float = param(1e-5, "1", "initial variance of a", 0.0)
    # --- change detection (39)-(44)
    settle_time: float = param(150.0, "s", "estimators settle this long before detection starts "
                            "(Section VIII-E: diagnosis starts a while after take-off)", 0.0)
    glrt_window: int = param(25, "", "GLRT window length N in samples", 3)
    null_scale: str = param("h1", "", "'h1' = paper's (42), 'refit' = textbook null scale",
                        choices=NULL_SCALES)
    # (Fig. 8) prewhitening AR(2) of each residual before its GLRT; zeros = none.  Defaults
    # fitted (least squares) on simulated fault-free Banshee flights in moderate turbulence
    # (models/scenarios/fault_free.toml); `airspeed-fdi calibrate` re-fits them.
    r1_ar1: float = param(0.52, "1", "prewhitening coefficient a_1 of R1", -2.0, 2.0)
    r1_ar2: float = param(0.36, "1", "prewhitening coefficient a_2 of R1", -1.0, 1.0)
    r2_ar1: float = param(0.48, "1", "prewhitening coefficient a_1 of R2", -2.0, 2.0)
    r2_ar2: float = param(0.33, "1", "prewhitening coefficient a_2 of R2", -1.0, 1.0)
    r3_ar1: float = param(0.77, "1", "prewhitening coefficient a_1 of R3", -2.0, 2.0)
    r3_ar2: float = param(0.22, "1", "prewhitening coefficient a_2 of R3", -1.0, 1.0)
    # The paper's real-flight thresholds.  On the simulated Banshee (moderate turbulence) the
    # fault-free statistics reach 1e12-1e20 per hour: calibrate (models/presets/
    # paper_banshee.toml, docs/tuning.md) before use.
    gamma1: float = param(3000.0, "1", "alarm threshold on g1 (R1)", 1.0)
    gamma2: float = param(100.0, "1", "alarm threshold on g2 (R2)", 1.0)
    gamma3: float = param(100.0, "1", "alarm threshold on g3 (R3)", 1.0)
    hold_fraction: float = param(0.5, "1", "hold estimators at this fraction of gamma_i", 0.0,
                              1.0, strict_lo=True)
    alarm_rule: str = param("paper", "", "'paper' = g1 and g2; 'two_of_three' = any two",
                        choices=ALARM_RULES)
    isolation: str = param("direction", "", "'table' = Table II signatures of the fired "
                        "residuals (paper); 'direction' = signed offsets of R1..R3",
                        choices=ISOLATIONS)
    isolation_time: float = param(10.0, "s", "fault code re-evaluated this long after the alarm "
                               "onset, then frozen (0 = at the onset, the paper)", 0.0)
    # --- return to normal (47)-(48)
    slope_window: int = param(20, "", "samples in the least-squares slope (47)", 3)
    r4_r_axis: float = param(2.0, "m/s", "ellipse axis R^t on the residual (48)", 0.0,
                          strict_lo=True)
    r4_rdot_axis: float = param(1.0, "m/s2", "ellipse axis dR^t on its slope (48)", 0.0,
                             strict_lo=True)
    reset_confirm_time: float = param(10.0, "s", "R4 <= 1 and H0 must hold this long", 0.0)
    # --- input validity
    v_max: float = param(150.0, "m/s", "largest credible airspeed / ground speed", 0.0,
                      strict_lo=True)
    # --- channels: detectors beside each channel's Cauchy GLRT (TOML tables
    # [diagnoser.channels.rN], see airspeed_fdi.channels); kept as canonical JSON so that it
    # is one FMU String parameter like the others; "" = none (the paper's scheme)
    extra_detectors: str = param(
        "", "", "detectors beside the channels' GLRTs (streaming path), JSON "
        "[[channel, {kind, threshold, option: value, ...}], ...]; '' = none")

    # --- diagnoser v2 (docs/v2-design.md section 4; airspeed_fdi.v2_channels)
    detection: str = param(
        "paper", "", "'paper' = the Cauchy GLRTs (42) of the paper; 'v2' = matched Huber step/"
        "ramp GLRs, floating thresholds, clog channel, ray isolation", choices=DETECTIONS)
    v2_sample_time: float = param(
        0.1, "s", "nominal telemetry sample period: turns the v2 windows and time constants "
        "into samples and gives the observer's step gain L dt", 0.0, strict_lo=True)
    v2_step_window_s: float = param(10.0, "s", "candidate onsets of the matched step GLRs "
                                    "(the goal's detection horizon)", 0.0, strict_lo=True)
    v2_ramp_window_s: float = param(30.0, "s", "candidate onsets of the matched ramp GLRs",
                                    0.0, strict_lo=True)
    v2_huber_c: float = param(1.345, "1", "Huber clip c of the matched GLRs' score (95 % "
                              "Gaussian efficiency)", 0.0, strict_lo=True)
    v2_turn_gate_rad: float = param(
        0.3, "rad", "turn gate: the long-window step/ramp GLRs of the wind-dependent channels "
        "R1 and R3 are ignored while the GPS course within their window spans more than "
        "this (a turn shows the wind estimate's error in R1 and R3)", 0.0, strict_lo=True)
    v2_gust_tau_s: float = param(5.0, "s", "time constant of the on-line gust intensity "
                                 "(floating thresholds)", 0.0, strict_lo=True)
    v2_gust_clip: float = param(3.0, "1", "gust intensity: each squared difference clipped "
                                "at clip^2 times the current power", 1.0)
    v2_gust_p_ref: float = param(
        0.297, "m/s", "reference std of the pitot's first differences (fault-free flights); "
        "turbulence_factor = max(1, power / p_ref^2)", 0.0, strict_lo=True)
    r1_sigma: float = param(0.281, "m/s", "H0 scale of the whitened R1 (1.4826 MAD, "
                            "fault-free)", 0.0, strict_lo=True)
    r2_sigma: float = param(0.259, "m/s", "H0 scale of the whitened R2 (1.4826 MAD, "
                            "fault-free)", 0.0, strict_lo=True)
    r3_sigma: float = param(0.0625, "m/s", "H0 scale of the whitened R3 (1.4826 MAD, "
                            "fault-free)", 0.0, strict_lo=True)
    clog_ratio: float = param(
        1.265, "1", "clog channel: fault-free ratio of the std of the pitot's to the GPS "
        "ground speed's block-mean differences", 0.0, strict_lo=True)
    clog_block_s: float = param(1.0, "s", "clog channel: block over which samples are "
                                "averaged before differencing", 0.0, strict_lo=True)
    clog_min_window_s: float = param(10.0, "s", "clog channel: shortest window tested", 0.0,
                                     strict_lo=True)
    clog_max_window_s: float = param(120.0, "s", "clog channel: longest window tested", 0.0,
                                     strict_lo=True)
    gamma_clog: float = param(1.0, "1", "alarm threshold on g_clog (clog channel)", 1.0)
    # per-detector thresholds [nats], on the statistic divided by the turbulence factor
    # (the channel tables [diagnoser.channels.<ch>.detectors.<detector>] give the same keys)
    threshold_r1_step_huber: float = param(40.0, "1", "R1 matched step GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_r1_ramp_huber: float = param(40.0, "1", "R1 matched ramp GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_r1_step_kf: float = param(40.0, "1", "R1 step GLR through the EKF's gain "
                                        "(innovation signature) threshold (nats)", 0.0,
                                        strict_lo=True)
    threshold_r2_step_huber: float = param(40.0, "1", "R2 matched step GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_r2_ramp_huber: float = param(40.0, "1", "R2 matched ramp GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_r2_step_kf: float = param(40.0, "1", "R2 step GLR through the observer's "
                                        "gain (innovation signature) threshold (nats)", 0.0,
                                        strict_lo=True)
    threshold_r3_step_huber: float = param(40.0, "1", "R3 matched step GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_r3_ramp_huber: float = param(40.0, "1", "R3 matched ramp GLR threshold (nats)",
                                           0.0, strict_lo=True)
    threshold_clog_variance_drop: float = param(50.0, "1", "clog channel variance-drop "
                                                "GLR threshold (nats)", 0.0, strict_lo=True)
    # --- v2 persistent-jump detector (airspeed_fdi.detectors.persistent_jump), last so that
    # the earlier fields keep their FMU value references
    v2_jump_persist_s: float = param(
        0.3, "s", "persistent jumps (R2's residual, the GPS ground speed): how long the signal "
        "must stay beyond the span before the jump (a noise spike does not stay, a step "
        "does)", 0.0, strict_lo=True)
    v2_jump_reference_s: float = param(
        0.3, "s", "persistent jumps: the span before the jump that the signal must clear", 0.0,
        strict_lo=True)
    threshold_r2_jump: float = param(40.0, "1", "R2 persistent-jump threshold (nats)", 0.0,
                                     strict_lo=True)
    threshold_r3_gps_jump: float = param(
        1000.0, "1", "R3 channel: persistent-jump threshold of the GPS ground speed (nats, "
        "scale r3_sigma)", 0.0, strict_lo=True)
    v2_gps_return_turn_rad: float = param(
        math.pi, "rad", "v2: a fault isolated as GPS returns to normal only once the GPS "
        "course has turned this far while the residuals stayed normal (a stale held wind "
        "can cancel a GPS velocity error on one course, not over half a turn); 0 = off",
        0.0)
    # --- v2 drift of the thrust observer's adaptation (airspeed_fdi.detectors.
    # adaptation_drift, docs/v2-design.md section 9), last so that the earlier fields keep
    # their FMU value references; off by default (v2_drift_horizon_s = 0)
    v2_drift_horizon_s: float = param(
        0.0, "s", "adaptation drift r2.theta_drift: time between the end of the frozen "
        "reference span of the observer's Theta_uu and now (0 = no drift detector)", 0.0)
    v2_drift_reference_s: float = param(
        60.0, "s", "adaptation drift: length of the frozen reference span of Theta_uu", 0.0,
        strict_lo=True)
    v2_drift_average_s: float = param(
        10.0, "s", "adaptation drift: newest span of Theta_uu averaged as its current value",
        0.0, strict_lo=True)
    v2_drift_sigma: float = param(
        1e-3, "1", "adaptation drift: H0 standard deviation of the difference of the two "
        "Theta_uu means (fault-free flights)", 0.0, strict_lo=True)
    threshold_r2_theta_drift: float = param(
        40.0, "1", "R2 channel: adaptation-drift threshold (nats)", 0.0, strict_lo=True)

    def __post_init__(self) -> None:
        # one check for every field from its metadata (type, finite, bounds, choices),
        # raising ValueError naming DiagnoserConfig.<field>; ints and floats are normalised
        extras = self.extra_detectors
        if not isinstance(extras, str):  # (channel, DetectorConfig) pairs from Python
            object.__setattr__(self, "extra_detectors", detectors_to_json(extras))
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name,
                               check_value("DiagnoserConfig", f, getattr(self, f.name), ""))
        # canonical form, validated (ValueError naming the entry and option)
        object.__setattr__(self, "extra_detectors", detectors_to_json(
            detectors_from_json(self.extra_detectors, "DiagnoserConfig.extra_detectors")))
        if self.detection == "v2":
            from airspeed_fdi.v2_channels import check_v2_config

            check_v2_config(self)  # window lengths in samples (ValueError naming the field)

    @property
    def extra_detector_configs(self) -> tuple[tuple[str, DetectorConfig], ...]:
        """The detectors beside the channels' GLRTs as (channel name, DetectorConfig)."""
        return detectors_from_json(self.extra_detectors, "DiagnoserConfig.extra_detectors")

    @property
    def channels(self) -> tuple[ChannelConfig, ...]:
        """The residual channels R1..R3 (residual, whitening, detectors, thresholds)."""
        return legacy_channels(self)

    # ------------------------------------------------------------------ presets
    @classmethod
    def paper(cls) -> DiagnoserConfig:
        """The paper's scheme (Hansen & Blanke, Section VIII): gamma_1 = 3000, gamma_2 = 100,
        hold at gamma_i / 2, the one-parameter thrust observer, the 'paper' alarm rule (g1
        and g2).  Also ``models/presets/paper.toml``.  Equal to the library default
        ``DiagnoserConfig()`` (the defaults are the paper's published numbers; v2's
        thresholds are a calibration per aircraft, so no v2 default would hold for every
        aircraft).  The calibrated Banshee configuration the diagnoser FMUs ship with is
        diagnoser v2, ``models/diagnoser_banshee.toml``."""
        return cls()

    # ------------------------------------------------------------------ TOML
    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "config") -> DiagnoserConfig:
        """Build from a mapping; unknown keys raise ValueError naming the key and source."""
        values = dict(values)
        names = {f.name for f in dataclasses.fields(cls)}
        tables = values.pop("channels", None)
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"{source}: unknown DiagnoserConfig key(s): {', '.join(unknown)}")
        if tables is not None:
            flat, extras = flat_from_tables(tables, source)
            both = sorted(set(flat) & set(values))
            for key in both:
                if flat[key] != values[key]:
                    raise ValueError(f"{source}: {key} = {values[key]!r} and the channel "
                                     f"tables' {flat[key]!r} disagree")
            values.update(flat)
            if extras:
                if values.get("extra_detectors"):
                    raise ValueError(f"{source}: give the extra detectors either as "
                                     f"extra_detectors or in the channel tables, not both")
                values["extra_detectors"] = extras
        return cls(**values)

    @classmethod
    def from_toml(cls, path: str | Path, table: str | None = "diagnoser") -> DiagnoserConfig:
        """Load from a TOML file: keys under ``[diagnoser]`` if present, else top level."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{path}: cannot read diagnoser configuration: {exc}") from exc
        if table and table in data:
            data = data[table]
        return cls.from_dict(data, source=str(path))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_toml(self, path: str | Path | None = None) -> str:
        """The configuration as a ``[diagnoser]`` TOML table (written to ``path`` if given)."""
        import tomli_w

        text = tomli_w.dumps({"diagnoser": self.to_dict()})
        if path is not None:
            Path(path).write_text(text)
        return text

    def replace(self, **changes: Any) -> DiagnoserConfig:
        return dataclasses.replace(self, **changes)
