"""From a scenario TOML to the parameters of the two FMUs.

The AirframeSim FMU's parameters are the scenario's scalar fields under their override keys
(``fault.onset_s``, ``wind.turbulence`` ...) plus ``aircraft``; the scenario is loaded and
validated by the plant first, so its errors name the file and the field.  What the FMU
cannot carry (explicit gust lists, a fail-safe throttle, changes to the aircraft model) is
refused with a message naming the key rather than silently dropped.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.fmi.variables import airframe_parameters
from airspeed_fdi.plant.scenario import Scenario, load_aircraft, load_scenario


@dataclass(frozen=True)
class CosimSetup:
    """Everything one co-simulation run needs."""

    scenario: Scenario
    airframe: dict[str, Any]  #: AirframeSim parameter values by name
    #: AirspeedDiagnoser parameter values by name: every field of the configuration asked
    #: for ({} = the FMU's own start values)
    diagnoser: dict[str, Any]
    config: DiagnoserConfig | None = None  #: the configuration asked for (None: the FMU's)

    @property
    def stop_time(self) -> float:
        return self.scenario.flight.duration_s

    @property
    def step_size(self) -> float:
        return self.scenario.flight.sample_time_s


def airframe_values(scenario: Scenario) -> dict[str, Any]:
    """AirframeSim parameter values for ``scenario`` (choices as their integer codes).

    Raises ValueError naming a scenario value the FMU cannot carry.
    """
    src = scenario.source
    if scenario.wind.gusts:
        raise ValueError(f"{src} [wind] gusts: explicit gust lists cannot be passed to "
                         f"AirframeSim.fmu (use gust_rate_per_hour, or the library)")
    if scenario.autopilot.failsafe_throttle is not None:
        raise ValueError(f"{src} [autopilot] failsafe_throttle: not an AirframeSim.fmu "
                         f"parameter (the fail-safe uses the trim throttle)")
    bundled = load_aircraft(scenario.aircraft.name)
    if scenario.aircraft.to_dict() != bundled.to_dict():
        raise ValueError(f"{src}: the scenario changes the aircraft model "
                         f"{scenario.aircraft.name!r}; AirframeSim.fmu carries the model "
                         f"files as built (edit models/{scenario.aircraft.name}.toml and "
                         f"rebuild the FMU)")
    values: dict[str, Any] = {}
    for v in airframe_parameters():
        if v.name == "aircraft":
            values[v.name] = scenario.aircraft.name
            continue
        table, name = v.name.split(".")
        value = getattr(getattr(scenario, table), name)
        values[v.name] = v.item_value(value) if v.items else value
    return values


def diagnoser_values(config: DiagnoserConfig) -> dict[str, Any]:
    """Every AirspeedDiagnoser parameter of ``config``: the FMU's start values are the
    configuration it was built with (``build_fmu.py --config``), not the library's
    defaults, so nothing may be left to them."""
    return config.to_dict()


def fmu_start_config(fmu: str | Path) -> DiagnoserConfig:
    """The diagnoser configuration an FMU starts with: its parameters' start values.
    Raises ValueError naming the FMU if it has no such parameter set."""
    from fmpy import read_model_description

    if not Path(fmu).is_file():
        raise ValueError(f"{fmu}: no such FMU (build it with build_fmu.py)")
    fields = DiagnoserConfig().to_dict()
    starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables
              if v.causality == "parameter" and v.name in fields}
    missing = sorted(set(fields) - set(starts))
    if missing:
        raise ValueError(f"{fmu}: not a diagnoser FMU of this version (no parameter "
                         f"{', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''})")
    values: dict[str, Any] = {}
    for name, default in fields.items():
        text = starts[name]
        if isinstance(default, str):
            values[name] = text
        elif isinstance(default, bool):
            values[name] = text in ("true", "1")
        elif isinstance(default, int):
            values[name] = int(text)
        else:
            values[name] = float(text)
    return DiagnoserConfig.from_dict(values, source=str(fmu))


def load_setup(path: str | Path, overrides: Mapping[str, Any] | None = None,
               config: DiagnoserConfig | None = None) -> CosimSetup:
    """Load ``path``, apply scenario ``overrides`` (``{"fault.magnitude": 8.0}``), map both
    FMUs' parameters (``config`` None: the diagnoser FMU's own start values).  Raises
    ValueError naming the file and field of any problem."""
    scenario = load_scenario(path)
    if overrides:
        scenario = scenario.with_overrides(dict(overrides))
    diagnoser = diagnoser_values(config) if config is not None else {}
    return CosimSetup(scenario, airframe_values(scenario), diagnoser, config)
