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

KINDS = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("parameter", "input", "output")


@dataclass(frozen=True)
class FmuVariable:
    """One FMI 2.0 scalar variable.

    An Integer with ``items`` is a coded choice: its value is the index of one of ``items``
    (min 0, max len - 1, the codes listed in the description).  FMI 2.0 Enumerations would
    say the same more richly, but libcosim ignores Enumeration variables and fmpy's SSP
    master cannot set Strings, so a coded Integer is what all three masters can set.
    ``unit`` is "1" for dimensionless reals and "" for non-reals.
    """

    name: str
    kind: str
    causality: str
    start: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    items: tuple[str, ...] = ()
    #: a parameter the host may change between steps (FMI ``tunable``; else ``fixed``)
    tunable: bool = False
    #: an input or output that changes only at the sample instants (FMI ``discrete``): the
    #: telemetry and everything computed from it.  fmpy's ``simulate_fmu`` steps to every
    #: change of a discrete input, i.e. once per telemetry sample.
    sampled: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"{self.name}: kind {self.kind!r} is not one of {KINDS}")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.kind == "Real" and not self.unit:
            raise ValueError(f"{self.name}: a Real needs a unit ('1' if dimensionless)")
        if self.items and self.kind != "Integer":
            raise ValueError(f"{self.name}: only an Integer can code a choice of items")
        if self.tunable and self.causality != "parameter":
            raise ValueError(f"{self.name}: only a parameter can be tunable")

    @property
    def variability(self) -> str:
        """FMI variability: parameters fixed or tunable; sampled signals and non-reals
        discrete; other reals continuous."""
        if self.causality == "parameter":
            return "tunable" if self.tunable else "fixed"
        return "continuous" if self.kind == "Real" and not self.sampled else "discrete"

    @property
    def initial(self) -> str | None:
        """FMI initial: exact for parameters and outputs (inputs may not carry one)."""
        return None if self.causality == "input" else "exact"


    def item_value(self, item: str) -> int:
        """The code of choice ``item``; ValueError naming the choices."""
        if item not in self.items:
            raise ValueError(f"{self.name}: {item!r} is not one of {', '.join(self.items)}")
        return self.items.index(item)

    def item_name(self, code: int) -> str:
        """The choice coded ``code``; ValueError naming the codes."""
        if isinstance(code, bool) or int(code) != code or not 0 <= int(code) < len(self.items):
            raise ValueError(f"{self.name}: {code!r} is not one of "
                             + ", ".join(f"{i}={item}" for i, item in enumerate(self.items)))
        return self.items[int(code)]

    def with_start(self, start: Any) -> FmuVariable:
        """The same variable with another start value."""
        return dataclasses.replace(self, start=start)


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
    """An input or output variable for a :class:`~airspeed_fdi.signals.Signal` (sampled
    data: FMI variability ``discrete``)."""
    lo, hi = SIGNAL_BOUNDS.get(signal.name, (None, None))
    unit = (signal.unit or "1") if signal.kind == "Real" else ""
    return FmuVariable(signal.name, signal.kind, causality,
                       _ZERO[signal.kind] if start is None else start,
                       signal.description, unit, lo, hi, sampled=True)


# --------------------------------------------------------------------------- diagnoser
#: DiagnoserConfig fields a host may change between steps (FMI ``tunable``): the decision
#: thresholds, useful to sweep in a system test.  Every other field shapes an estimator's
#: state from the first sample on and is ``fixed`` (set before exitInitializationMode).
TUNABLE_PARAMETERS = ("gamma1", "gamma2", "gamma3", "hold_fraction", "gamma_clog",
                      "threshold_r1_step_huber", "threshold_r1_ramp_huber",
                      "threshold_r1_step_kf", "threshold_r2_step_huber",
                      "threshold_r2_ramp_huber", "threshold_r2_step_kf",
                      "threshold_r3_step_huber", "threshold_r3_ramp_huber",
                      "threshold_clog_variance_drop", "threshold_r2_jump",
                      "threshold_r3_gps_jump", "threshold_r2_theta_drift")


def config_parameters(config: DiagnoserConfig | None = None) -> tuple[FmuVariable, ...]:
    """One parameter per field of :class:`DiagnoserConfig`, start = the config's value.

    str fields become String parameters, int fields Integer, float fields Real (unit from the
    field metadata, "1" when dimensionless).  A strict lower bound (``> 0``) is written as the
    inclusive FMI ``min``; the strict check happens when the FMU initialises.  The fields in
    :data:`TUNABLE_PARAMETERS` are tunable, the others fixed.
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
                               meta.get("min"), meta.get("max"),
                               tunable=f.name in TUNABLE_PARAMETERS))
    return tuple(out)


def diagnoser_io(config: DiagnoserConfig | None = None) -> tuple[FmuVariable, ...]:
    """The diagnoser's inputs and outputs, with the outputs' values before the first step
    (the estimators' initial values of ``config``, default the library's)."""
    defaults = DiagnoserConfig() if config is None else config
    g0 = 0.0 if defaults.detection == "v2" else 1.0  # v2: normalised statistics start at 0
    output_start = {"pitot_scale": defaults.pitot_scale0, "theta_uu": defaults.theta_uu0,
                    "wind_speed": defaults.wind_speed0, "wind_dir": defaults.wind_dir0,
                    "g1": g0, "g2": g0, "g3": g0, "turbulence_factor": 1.0}
    inputs = tuple(signal_variable(s, "input", True if s.name == "gps_valid" else None)
                   for s in DIAGNOSER_INPUTS)
    outputs = tuple(signal_variable(s, "output", output_start.get(s.name))
                    for s in DIAGNOSER_OUTPUTS)
    return inputs + outputs


def diagnoser_variables(config: DiagnoserConfig | None = None) -> tuple[FmuVariable, ...]:
    """All variables of ``AirspeedDiagnoser.fmu``: parameters (start values from ``config``,
    default the library's :class:`DiagnoserConfig`), inputs, outputs."""
    return config_parameters(config) + diagnoser_io(config)


def passthrough_variables() -> tuple[FmuVariable, ...]:
    """``Passthrough.fmu`` (benchmark): the diagnoser's inputs and outputs, no parameters."""
    return diagnoser_io()


def by_name(variables: tuple[FmuVariable, ...]) -> dict[str, FmuVariable]:
    return {v.name: v for v in variables}


# --------------------------------------------------------------------------- airframe
#: truth outputs of the simulator (not telemetry: what the diagnoser should find)
AIRFRAME_TRUTH: tuple[Signal, ...] = (
    Signal("v_air_true", "m/s", "Real", "true airspeed"),
    Signal("wind_speed_true", "m/s", "Real", "true mean-plus-turbulent wind speed"),
    Signal("wind_dir_true", "rad", "Real", "true wind direction (towards which it blows)"),
    Signal("fault_active", "", "Boolean", "the scenario's fault is acting on this sample"),
    Signal("loss_of_control", "", "Boolean", "the aircraft has left its flight envelope "
           "(stall, overspeed, departure, ground); the outputs then hold the last sample"),
)
#: scenario tables whose scalar fields become AirframeSim parameters (``table.field``)
AIRFRAME_TABLES = ("flight", "wind", "autopilot", "fault")


def _scenario_field_variable(table: str, f: dataclasses.Field, default: Any) -> FmuVariable | None:
    """The parameter for one scenario field, or None when FMI cannot carry it (arrays,
    optional values)."""
    meta = f.metadata
    name = f"{table}.{f.name}"
    description = meta.get("description", "")
    kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    kind = kind.replace(" ", "")
    if kind == "str":
        if not meta.get("choices"):
            return None
        items = tuple(meta["choices"])
        codes = ", ".join(f"{i}={item}" for i, item in enumerate(items))
        return FmuVariable(name, "Integer", "parameter", items.index(default),
                           f"{description}: {codes}", min=0, max=len(items) - 1, items=items)
    if kind == "bool":
        return FmuVariable(name, "Boolean", "parameter", bool(default), description)
    if kind == "int":
        return FmuVariable(name, "Integer", "parameter", int(default), description,
                           min=meta.get("min"), max=meta.get("max"))
    if kind != "float":
        return None  # tuples (explicit gusts) and optional floats stay in the scenario file
    unit = meta.get("unit") or "1"
    if "|" in unit:  # the unit depends on another field (fault magnitude by fault type)
        description = f"{description} [{unit}, by fault type]"
        unit = "1"
    return FmuVariable(name, "Real", "parameter", float(default), description, unit,
                       meta.get("min"), meta.get("max"))


def airframe_parameters() -> tuple[FmuVariable, ...]:
    """``aircraft`` (a model bundled in the FMU) and every scalar field of the scenario
    tables [flight] [wind] [autopilot] [fault], named ``table.field`` as scenario overrides."""
    from airspeed_fdi.plant.scenario import AutopilotSpec, FaultSpec, FlightSpec, WindSpec

    tables = {"flight": FlightSpec, "wind": WindSpec, "autopilot": AutopilotSpec,
              "fault": FaultSpec}
    out = [FmuVariable("aircraft", "String", "parameter", "banshee",
                       "aircraft model: a models/<name>.toml bundled in the FMU")]
    for table in AIRFRAME_TABLES:
        cls = tables[table]
        defaults = cls()
        for f in dataclasses.fields(cls):
            v = _scenario_field_variable(table, f, getattr(defaults, f.name))
            if v is not None:
                out.append(v)
    return tuple(out)


def airframe_io() -> tuple[FmuVariable, ...]:
    """AirframeSim's input (speed-hold switch) and outputs (telemetry, then the truth)."""
    from airspeed_fdi.signals import TELEMETRY_EXTRA

    hold = FmuVariable("speed_hold_enable", "Boolean", "input", True,
                       "autopilot holds the commanded airspeed on v_pitot; false = fail-safe "
                       "(fixed throttle and pitch, no airspeed feedback)")
    extra = tuple(s for s in TELEMETRY_EXTRA if s.name != "time")
    outputs = tuple(signal_variable(s, "output", True if s.name == "gps_valid" else None)
                    for s in DIAGNOSER_INPUTS + extra + AIRFRAME_TRUTH)
    return (hold,) + outputs


def airframe_variables() -> tuple[FmuVariable, ...]:
    """All variables of ``AirframeSim.fmu``: parameters, input, outputs."""
    return airframe_parameters() + airframe_io()
