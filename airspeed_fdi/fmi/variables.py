"""Every variable of every FMU, declared once: name, type, causality, unit, bounds, start.

The slaves in ``fmu_src/`` register their FMI variables from these tables and
``build_fmu.py`` completes modelDescription.xml (units, min/max, enumerations) from the same
tables, so a variable's unit or bound is never written twice.  The diagnoser's inputs and
outputs come from :mod:`airspeed_fdi.signals`, its parameters from the fields of
:class:`airspeed_fdi.config.DiagnoserConfig` (introspected, not listed by hand).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.signals import DIAGNOSER_INPUTS, DIAGNOSER_OUTPUTS, Signal

KINDS = ("Real", "Integer", "Boolean", "String", "Enumeration")
CAUSALITIES = ("parameter", "input", "output")


@dataclass(frozen=True)
class FmuVariable:
    """One FMI 2.0 scalar variable.

    ``kind`` "Enumeration" is an FMI Integer whose values are the items of ``enum`` (a key of
    :data:`ENUMERATIONS`); ``unit`` is "1" for dimensionless reals and "" for non-reals.
    """

    name: str
    kind: str
    causality: str
    start: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    enum: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"{self.name}: kind {self.kind!r} is not one of {KINDS}")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.kind == "Real" and not self.unit:
            raise ValueError(f"{self.name}: a Real needs a unit ('1' if dimensionless)")
        if (self.kind == "Enumeration") != (self.enum is not None):
            raise ValueError(f"{self.name}: enum is required exactly for Enumeration variables")

    @property
    def variability(self) -> str:
        """FMI variability: parameters are fixed, reals continuous, the rest discrete."""
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.kind == "Real" else "discrete"

    @property
    def initial(self) -> str | None:
        """FMI initial: exact for parameters and outputs (inputs may not carry one)."""
        return None if self.causality == "input" else "exact"


#: enumeration type name -> ((item name, value, description), ...)
ENUMERATIONS: dict[str, tuple[tuple[str, int, str], ...]] = {}


def enum_items(enum: str) -> tuple[str, ...]:
    """The item names of an enumeration, in value order."""
    return tuple(name for name, _, _ in sorted(ENUMERATIONS[enum], key=lambda item: item[1]))


def enum_value(enum: str, item: str) -> int:
    """The integer value of ``item`` in ``enum``; ValueError naming the choices otherwise."""
    for name, value, _ in ENUMERATIONS[enum]:
        if name == item:
            return value
    raise ValueError(f"{enum}: {item!r} is not one of {', '.join(enum_items(enum))}")


def enum_name(enum: str, value: int) -> str:
    """The item name of ``value`` in ``enum``; ValueError naming the choices otherwise."""
    for name, item_value, _ in ENUMERATIONS[enum]:
        if item_value == value:
            return name
    raise ValueError(f"{enum}: {value!r} is not a value of "
                     f"{', '.join(f'{n}={v}' for n, v, _ in ENUMERATIONS[enum])}")


# --------------------------------------------------------------------------- signals
#: physical bounds of the telemetry (the diagnoser still flags samples outside them itself)
SIGNAL_BOUNDS: dict[str, tuple[float | None, float | None]] = {
    "v_pitot": (0.0, None),
    "v_gps": (0.0, None),
    "n_prop": (0.0, None),
    "theta": (-0.5 * math.pi, 0.5 * math.pi),
    "alpha": (-0.5 * math.pi, 0.5 * math.pi),
    "throttle": (0.0, 1.0),
    "wind_speed": (0.0, None),
    "wind_speed_true": (0.0, None),
    "v_air_true": (0.0, None),
}

#: the value a variable of each kind holds before the first step
_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


def signal_variable(signal: Signal, causality: str, start: Any = None) -> FmuVariable:
    """An input or output variable for a :class:`~airspeed_fdi.signals.Signal`."""
    lo, hi = SIGNAL_BOUNDS.get(signal.name, (None, None))
    unit = (signal.unit or "1") if signal.kind == "Real" else ""
    return FmuVariable(signal.name, signal.kind, causality,
                       _ZERO[signal.kind] if start is None else start,
                       signal.description, unit, lo, hi)


# --------------------------------------------------------------------------- diagnoser
def config_parameters(config: DiagnoserConfig | None = None) -> tuple[FmuVariable, ...]:
    """One parameter per field of :class:`DiagnoserConfig`, start = the config's value.

    str fields become String parameters, int fields Integer, float fields Real (unit from the
    field metadata, "1" when dimensionless).  A strict lower bound (``> 0``) is written as the
    inclusive FMI ``min``; the strict check happens when the FMU initialises.
    """
    config = DiagnoserConfig() if config is None else config
    out = []
    for f in dataclasses.fields(DiagnoserConfig):
        meta = f.metadata
        value = getattr(config, f.name)
        if isinstance(f.default, str):
            kind, unit = "String", ""
        elif isinstance(f.default, int):
            kind, unit = "Integer", ""
        else:
            kind, unit, value = "Real", meta.get("unit") or "1", float(value)
        description = meta.get("description", "")
        if meta.get("strict_min"):
            description += f" (> {meta['min']:g})"
        out.append(FmuVariable(f.name, kind, "parameter", value, description, unit,
                               meta.get("min"), meta.get("max")))
    return tuple(out)


def diagnoser_io() -> tuple[FmuVariable, ...]:
    """The diagnoser's inputs and outputs, with the outputs' values before the first step."""
    defaults = DiagnoserConfig()
    output_start = {"pitot_scale": defaults.pitot_scale0, "theta_uu": defaults.theta_uu0,
                    "wind_speed": defaults.wind_speed0, "wind_dir": defaults.wind_dir0,
                    "g1": 1.0, "g2": 1.0, "g3": 1.0}
    inputs = tuple(signal_variable(s, "input", True if s.name == "gps_valid" else None)
                   for s in DIAGNOSER_INPUTS)
    outputs = tuple(signal_variable(s, "output", output_start.get(s.name))
                    for s in DIAGNOSER_OUTPUTS)
    return inputs + outputs


def diagnoser_variables() -> tuple[FmuVariable, ...]:
    """All variables of ``AirspeedDiagnoser.fmu``: parameters, inputs, outputs."""
    return config_parameters() + diagnoser_io()


def passthrough_variables() -> tuple[FmuVariable, ...]:
    """``Passthrough.fmu`` (benchmark): the diagnoser's inputs and outputs, no parameters."""
    return diagnoser_io()


def by_name(variables: tuple[FmuVariable, ...]) -> dict[str, FmuVariable]:
    return {v.name: v for v in variables}
