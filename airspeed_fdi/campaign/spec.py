"""Campaign definitions: the settings of ``calibrate`` and ``evaluate`` as data.

A campaign file (``models/campaigns/*.toml``) has a ``[calibrate]`` and/or an ``[evaluate]``
table whose keys are the fields below; command-line options override the file.  Unknown keys
are errors naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign.tasks import BACKENDS, TURBULENCE_LEVELS

#: detection windows after the fault is complete [s]: the goals' (steps 10 s, ramps 60 s
#: after reaching their size); GPS bias 30 s and thrust loss 60 s after reaching its size
#: (the estimators need a few time constants: the thrust observer's 1/L = 2 s, the gust
#: time constant 5 s, the ramp GLR's 30-s window)
DEFAULT_WINDOWS = {"step": 10.0, "ramp": 60.0, "gps_bias": 30.0, "thrust_loss": 60.0}
CALIBRATION_SEED0 = 0  #: calibration flights use seeds from here ...
EVALUATION_SEED0 = 1_000_000  #: ... evaluation flights from here: never the same flights


@dataclass(frozen=True)
class CalibrateSpec:
    """Fault-free calibration flights and the threshold design asked of them."""

    turbulence: tuple[str, ...] = ("light", "moderate", "severe")
    wind_speeds: tuple[float, ...] = (3.0, 8.0)  #: mean wind [m/s]
    flights_per_condition: int = 3
    duration_s: float = 1800.0
    settle_s: float = 60.0
    false_alarm_per_hour: float = 0.003  #: requested P_FA per flight hour
    condition: str = "worst"  #: "worst" (largest b_w, the paper's choice) or "mean"
    #: "blocks": (44) on per-minute maxima of ln g (dependence-robust, default); "samples":
    #: the paper's per-sample Weibull of g with independent samples
    design: str = "blocks"
    alarm_rule: str = "two_of_three"  #: alarm rule written to the thresholds TOML
    #: "tail" design (v2 configs always): upper-tail fit of the 60-s block maxima
    tail_model: str = "auto"  #: "auto" (the better fit), "gpd" or "gumbel"
    tail_quantile: float = 0.9  #: GPD threshold u = this quantile of the block maxima
    bootstrap: int = 200  #: bootstrap resamples (of whole flights) for the 95 % intervals
    #: "tail" design: the threshold is this quantile of its bootstrap distribution (a
    #: one-sided upper confidence bound: with this confidence the threshold is not below the
    #: true level of the target rate, given the calibration flights); 0.5 would be about the
    #: point estimate; None = the point estimate of the fit itself
    threshold_confidence: float | None = None
    #: v2 (tail design): the estimators' hold level, as a fraction of the thresholds, is the
    #: quantile of the channels' fault-free 60-s block maxima (each over its thresholds)
    #: that leaves this fraction of blocks above it: 0.01 = a hold starts in at most 1 % of
    #: the fault-free minutes (never below the paper's 0.5)
    hold_blocks: float = 0.01
    ci_level: float = 0.99  #: confidence level of the per-flight Weibull fits (Fig. 10)
    backend: str = "plant"
    seed0: int = CALIBRATION_SEED0
    #: further scenario overrides for every flight, dotted keys (``{"wind.direction": 1.0}``)
    scenario: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EvaluateSpec:
    """Evaluation flights (never those of calibration) and what to measure on them."""

    turbulence: tuple[str, ...] = ("light", "moderate", "severe")
    h0_flights_per_level: int = 4
    h0_duration_s: float = 1800.0
    #: turbulence levels of the fault flights (every fault flown at each)
    fault_turbulence: tuple[str, ...] = ("moderate",)
    step_sizes: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0, 6.5, 8.0, 10.0)
    ramp_sizes: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 7.5, 10.0)
    ramp_slopes: tuple[float, ...] = (0.5, 0.35)
    seeds_per_size: int = 20
    onset_s: float = 180.0  #: fault onset in fault flights [s]
    #: each fault flight's onset is onset_s + onset_spread_s x u, u uniform in [0, 1) drawn
    #: from the flight's seed: faults start at every phase of the flight pattern (the
    #: simulated circuit turns ~20 s of every ~60 s), not always on the same leg [s]
    onset_spread_s: float = 0.0
    detect_window_s: float = 90.0  #: time allowed after the fault is complete [s]
    other_faults: tuple[str, ...] = ("clog", "icing", "gps_bias", "thrust_loss",
                                     "engine_failure")
    flights_per_fault: int = 10
    gps_bias_sizes: tuple[float, ...] = (6.0,)  #: GPS ground-speed bias [m/s]
    thrust_loss_sizes: tuple[float, ...] = (0.4,)  #: thrust loss fraction [1]
    thrust_loss_rate: float = 0.005  #: rate at which the thrust loss grows [1/s]
    #: detection windows of the ROC and the operating point: time allowed after the fault
    #: is complete [s] (step: onset; ramp: size reached; thrust loss: loss reached); clog:
    #: until loss of control (or the flight's end); kinds not listed: the flight's end
    windows: dict[str, Any] = field(default_factory=lambda: dict(DEFAULT_WINDOWS))
    #: schemes to evaluate, name -> diagnoser TOML (paths relative to the campaign file's
    #: repository or absolute); empty = the command line's --scheme/--config
    schemes: dict[str, Any] = field(default_factory=dict)
    goal_scheme: str = ""  #: scheme the issue's goal table is judged on ("" = the first)
    other_fault_duration_s: float = 900.0
    settle_s: float = 60.0
    roc_step: float = 4.0  #: the step size whose ROC curve is drawn [m/s]
    backend: str = "plant"
    seed0: int = EVALUATION_SEED0
    #: further scenario overrides for every flight, dotted keys (``{"wind.direction": 1.0}``)
    scenario: dict[str, Any] = field(default_factory=dict)


def _coerce(cls: type, values: dict[str, Any], source: str,
            from_command_line: frozenset[str] = frozenset()) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {', '.join(unknown)} (known: "
                         f"{', '.join(fields)})")
    out = {}
    for name, value in values.items():
        if fields[name].default_factory is not dataclasses.MISSING:  # a table
            if not isinstance(value, dict):
                raise ValueError(f"{source}: {name!r} must be a table")
            out[name] = {**DEFAULT_WINDOWS, **value} if name == "windows" else dict(value)
            continue
        default = fields[name].default
        try:
            if isinstance(default, tuple):
                if isinstance(value, str):
                    value = [v for v in value.split(",") if v.strip()]
                kind = type(default[0]) if default else str
                value = tuple(kind(v.strip()) if kind is str else kind(v) for v in value)
            elif isinstance(default, bool):
                value = bool(value)
            elif isinstance(default, (int, float)) and not isinstance(default, bool):
                value = type(default)(value)
        except (TypeError, ValueError) as exc:
            where = "command line" if name in from_command_line else source
            raise ValueError(f"{where}: {name}: {exc}") from exc
        out[name] = value
    spec = dataclasses.replace(cls(), **out)
    _validate(spec, source)
    return spec


def _validate(spec: Any, source: str) -> None:
    for level in spec.turbulence:
        if level not in TURBULENCE_LEVELS:
            raise ValueError(f"{source}: turbulence {level!r} is not one of "
                             f"{', '.join(TURBULENCE_LEVELS)}")
    if spec.backend not in BACKENDS:
        raise ValueError(f"{source}: backend {spec.backend!r} is not one of "
                         f"{', '.join(BACKENDS)}")
    if isinstance(spec, EvaluateSpec):
        for level in spec.fault_turbulence:
            if level not in TURBULENCE_LEVELS:
                raise ValueError(f"{source}: fault_turbulence {level!r} is not one of "
                                 f"{', '.join(TURBULENCE_LEVELS)}")
        for kind, w in spec.windows.items():
            if kind not in DEFAULT_WINDOWS and kind not in ("clog", "icing",
                                                            "engine_failure"):
                raise ValueError(f"{source}: windows.{kind}: not a fault kind with a window")
            if not (isinstance(w, (int, float)) and w > 0):
                raise ValueError(f"{source}: windows.{kind} = {w!r}: must be > 0 s")
        for name, path in spec.schemes.items():
            if not isinstance(path, str):
                raise ValueError(f"{source}: schemes.{name} must be a TOML path (text)")
        if not (spec.onset_spread_s >= 0.0 and math.isfinite(spec.onset_spread_s)):
            raise ValueError(f"{source}: onset_spread_s must be >= 0 s, got "
                             f"{spec.onset_spread_s!r}")
        if spec.goal_scheme and spec.schemes and spec.goal_scheme not in spec.schemes:
            raise ValueError(f"{source}: goal_scheme {spec.goal_scheme!r} is not one of the "
                             f"schemes ({', '.join(spec.schemes)})")
    if isinstance(spec, CalibrateSpec):
        if spec.tail_model not in ("auto", "gpd", "gumbel"):
            raise ValueError(f"{source}: tail_model {spec.tail_model!r} is not auto, gpd or "
                             "gumbel")
        if not 0.0 < spec.tail_quantile < 1.0:
            raise ValueError(f"{source}: tail_quantile must be in (0, 1)")
        if spec.threshold_confidence is not None:
            c = spec.threshold_confidence
            if isinstance(c, bool) or not (isinstance(c, (int, float)) and 0.0 < c < 1.0):
                raise ValueError(f"{source}: threshold_confidence must be in (0, 1), got "
                                 f"{c!r}")
            if spec.bootstrap < 20:
                raise ValueError(f"{source}: threshold_confidence needs bootstrap >= 20 "
                                 f"resamples, got {spec.bootstrap!r}")
        if not 0.0 < spec.hold_blocks < 1.0:
            raise ValueError(f"{source}: hold_blocks must be in (0, 1), got "
                             f"{spec.hold_blocks!r}")
        if spec.condition not in ("worst", "mean"):
            raise ValueError(f"{source}: condition {spec.condition!r} is not worst or mean")
        if spec.design not in ("blocks", "samples", "tail"):
            raise ValueError(f"{source}: design {spec.design!r} is not blocks, samples or "
                             "tail")
        if not 0.0 < spec.false_alarm_per_hour < 1.0:
            raise ValueError(f"{source}: false_alarm_per_hour must be in (0, 1)")


def load_spec(kind: str, path: str | Path | None, overrides: dict[str, Any]) -> Any:
    """The ``kind`` ("calibrate"/"evaluate") spec from a campaign file plus overrides."""
    cls = CalibrateSpec if kind == "calibrate" else EvaluateSpec
    values: dict[str, Any] = {}
    source = "command line"
    if path is not None:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{path}: cannot read campaign file: {exc}") from exc
        unknown = sorted(set(data) - {"calibrate", "evaluate", "description"})
        if unknown:
            raise ValueError(f"{path}: unknown table(s) {', '.join(unknown)} "
                             "(use [calibrate] and [evaluate])")
        values.update(data.get(kind, {}))
        source = f"{path} [{kind}]"
    given = {k: v for k, v in overrides.items() if v is not None}
    values.update(given)
    return _coerce(cls, values, source, frozenset(given))


def spec_dict(spec: Any) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(spec).items()}


