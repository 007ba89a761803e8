"""Campaign definitions: the settings of ``calibrate`` and ``evaluate`` as data.

A campaign file (``models/campaigns/*.toml``) has a ``[calibrate]`` and/or an ``[evaluate]``
table whose keys are the fields below; command-line options override the file.  Unknown keys
are errors naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from airspeed_fdi.campaign.tasks import BACKENDS, TURBULENCE_LEVELS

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
    fault_turbulence: str = "moderate"  #: turbulence of the fault flights (Table III)
    step_sizes: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0, 6.5, 8.0, 10.0)
    ramp_sizes: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 7.5, 10.0)
    ramp_slopes: tuple[float, ...] = (0.5, 0.35)
    seeds_per_size: int = 20
    onset_s: float = 180.0  #: fault onset in fault flights [s]
    detect_window_s: float = 90.0  #: time allowed after the fault is complete [s]
    other_faults: tuple[str, ...] = ("clog", "icing", "gps_bias", "thrust_loss",
                                     "engine_failure")
    flights_per_fault: int = 10
    other_fault_duration_s: float = 900.0
    settle_s: float = 60.0
    roc_step: float = 4.0  #: the step size whose ROC curve is drawn [m/s]
    backend: str = "plant"
    seed0: int = EVALUATION_SEED0
    #: further scenario overrides for every flight, dotted keys (``{"wind.direction": 1.0}``)
    scenario: dict[str, Any] = field(default_factory=dict)


def _coerce(cls: type, values: dict[str, Any], source: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {', '.join(unknown)} (known: "
                         f"{', '.join(fields)})")
    out = {}
    for name, value in values.items():
        if name == "scenario":
            if not isinstance(value, dict):
                raise ValueError(f"{source}: 'scenario' must be a table of overrides")
            out[name] = dict(value)
            continue
        default = fields[name].default
        if isinstance(default, tuple):
            if isinstance(value, str):
                value = [v for v in value.split(",") if v.strip()]
            kind = type(default[0]) if default else str
            value = tuple(kind(v.strip()) if kind is str else kind(v) for v in value)
        elif isinstance(default, bool):
            value = bool(value)
        elif isinstance(default, (int, float)) and not isinstance(default, bool):
            value = type(default)(value)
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
    if isinstance(spec, CalibrateSpec):
        if spec.condition not in ("worst", "mean"):
            raise ValueError(f"{source}: condition {spec.condition!r} is not worst or mean")
        if spec.design not in ("blocks", "samples"):
            raise ValueError(f"{source}: design {spec.design!r} is not blocks or samples")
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
    values.update({k: v for k, v in overrides.items() if v is not None})
    return _coerce(cls, values, source)


def spec_dict(spec: Any) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(spec).items()}


