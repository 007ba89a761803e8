"""From a scenario TOML to the parameters of the two FMUs.

The AirframeSim FMU's parameters are the scenario's scalar fields under their override keys
(``fault.onset_s``, ``wind.turbulence`` ...) plus ``aircraft``; the scenario is loaded and
validated by the plant first, so its errors name the file and the field.  What the FMU
cannot carry (explicit gust lists, a fail-safe throttle, changes to the aircraft model) is
refused with a message naming the key rather than silently dropped.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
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
    diagnoser: dict[str, Any]  #: AirspeedDiagnoser parameter values by name (non-defaults)
    config: DiagnoserConfig = field(default_factory=DiagnoserConfig)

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
    """The AirspeedDiagnoser parameters that differ from the FMU's start values."""
    default = DiagnoserConfig().to_dict()
    return {k: v for k, v in config.to_dict().items() if default[k] != v}


def load_setup(path: str | Path, overrides: Mapping[str, Any] | None = None,
               config: DiagnoserConfig | None = None) -> CosimSetup:
    """Load ``path``, apply scenario ``overrides`` (``{"fault.magnitude": 8.0}``), map both
    FMUs' parameters.  Raises ValueError naming the file and field of any problem."""
    scenario = load_scenario(path)
    if overrides:
        scenario = scenario.with_overrides(dict(overrides))
    config = config if config is not None else DiagnoserConfig()
    return CosimSetup(scenario, airframe_values(scenario), diagnoser_values(config), config)
