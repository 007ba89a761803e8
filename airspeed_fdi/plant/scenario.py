"""Scenarios and aircraft models from TOML: loading, validation, overrides.

A scenario file (``models/scenarios/*.toml``) has a top-level ``name``, ``description`` and
``aircraft`` (a model name, ``"banshee"`` -> ``models/banshee.toml``, or an inline table) and
the tables ``[flight]``, ``[wind]``, ``[autopilot]``, ``[fault]``. Tables ``[airframe]``,
``[propulsion]``, ``[sensors]``, ``[control]``, ``[envelope]`` in a scenario override single
values of the aircraft model. Every error is a ``ValueError`` naming the file, the table and
the field.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from airspeed_fdi.params import build, check_value, param, to_table
from airspeed_fdi.plant.airframe import AirframeParams
from airspeed_fdi.plant.autopilot import AutopilotSpec, ControlGains
from airspeed_fdi.plant.backend import BACKENDS
from airspeed_fdi.plant.envelope import EnvelopeParams
from airspeed_fdi.plant.faults import FaultSpec
from airspeed_fdi.plant.propulsion import PropulsionParams
from airspeed_fdi.plant.sensors import SensorParams
from airspeed_fdi.plant.wind import GustSpec, WindSpec

#: the repository's models directory (override with AIRSPEED_FDI_MODELS)
MODELS_DIR = Path(os.environ.get("AIRSPEED_FDI_MODELS",
                                 Path(__file__).resolve().parents[2] / "models"))
SCENARIOS_DIR = MODELS_DIR / "scenarios"

MODEL_TABLES: dict[str, type] = {"airframe": AirframeParams, "propulsion": PropulsionParams,
                                 "sensors": SensorParams, "control": ControlGains,
                                 "envelope": EnvelopeParams}


@dataclass(frozen=True)
class FlightSpec:
    """Length, seed and rates of one flight."""

    duration_s: float = param(600.0, "s", "flight length", lo=0.0, strict_lo=True)
    seed: int = param(0, "", "seed of every random source of the flight", lo=0)
    sample_time_s: float = param(0.1, "s", "telemetry/sensor sample time", lo=0.001, hi=1.0)
    internal_rate_hz: float = param(50.0, "Hz", "RK4 rate (a multiple of the sample rate)",
                                    lo=1.0, hi=1000.0)
    backend: str = param("auto", "", "dynamics backend", choices=BACKENDS)


@dataclass(frozen=True)
class AircraftModel:
    """All parameters of one aircraft (one TOML file in ``models/``)."""

    name: str
    airframe: AirframeParams
    propulsion: PropulsionParams
    sensors: SensorParams
    control: ControlGains
    envelope: EnvelopeParams
    source: str = ""

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str, name: str = "") -> AircraftModel:
        data = dict(data)
        name = str(data.pop("name", name))
        data.pop("description", None)
        unknown = sorted(set(data) - set(MODEL_TABLES))
        if unknown:
            raise ValueError(f"{source}: unknown aircraft table(s) {', '.join(unknown)} "
                             f"(known: {', '.join(MODEL_TABLES)})")
        tables = {}
        for key, kind in MODEL_TABLES.items():
            if key not in data:
                raise ValueError(f"{source}: missing aircraft table [{key}]")
            tables[key] = build(kind, data[key], f"{source} [{key}]")
        return cls(name=name, source=source, **tables)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **{k: to_table(getattr(self, k)) for k in MODEL_TABLES}}


def load_aircraft(name: str, models_dir: Path | None = None) -> AircraftModel:
    """Load ``models/<name>.toml`` (or a path ending in .toml, relative to the models dir)."""
    base = Path(models_dir) if models_dir is not None else MODELS_DIR
    path = base / (name if name.endswith(".toml") else f"{name}.toml")
    return AircraftModel.from_dict(_read_toml(path), source=str(path),
                                   name=Path(name).stem)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise ValueError(f"{path}: file not found") from exc
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read TOML: {exc}") from exc


_TOP_KEYS = ("name", "description", "aircraft", "flight", "wind", "autopilot", "fault",
             *MODEL_TABLES)
_SHORTCUTS = {"seed": "flight.seed", "duration_s": "flight.duration_s"}


@dataclass(frozen=True)
class Scenario:
    """One flight to simulate: aircraft, flight settings, wind, autopilot commands, fault."""

    name: str
    aircraft: AircraftModel
    flight: FlightSpec
    wind: WindSpec
    autopilot: AutopilotSpec
    fault: FaultSpec
    description: str = ""
    source: str = "<dict>"

    # ------------------------------------------------------------------ building
    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>",
                  models_dir: Path | None = None) -> Scenario:
        """Build and validate from a (TOML-shaped) dict; errors name ``source`` and field."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: a scenario must be a table, got {data!r}")
        unknown = sorted(set(data) - set(_TOP_KEYS))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {', '.join(unknown)} "
                             f"(known: {', '.join(_TOP_KEYS)})")
        ac = data.get("aircraft", "banshee")
        if isinstance(ac, str):
            model = load_aircraft(ac, models_dir).to_dict()
            model_source = str((Path(models_dir) if models_dir else MODELS_DIR)
                               / (ac if ac.endswith(".toml") else f"{ac}.toml"))
        elif isinstance(ac, dict):
            model, model_source = copy.deepcopy(ac), source
        else:
            raise ValueError(f"{source}: aircraft must be a model name or a table, got {ac!r}")
        for key in MODEL_TABLES:  # scenario overrides of single model values
            if key in data:
                over = data[key]
                if not isinstance(over, dict):
                    raise ValueError(f"{source} [{key}]: expected a table, got {over!r}")
                fields = {f.name for f in dataclasses.fields(MODEL_TABLES[key])}
                bad = sorted(set(over) - fields)
                if bad:
                    raise ValueError(f"{source} [{key}]: unknown key(s) {', '.join(bad)} "
                                     f"(known: {', '.join(sorted(fields))})")
                model.setdefault(key, {}).update(over)
                model_source = source
        aircraft = AircraftModel.from_dict(model, source=model_source,
                                           name=ac if isinstance(ac, str) else "inline")
        flight = build(FlightSpec, data.get("flight", {}), f"{source} [flight]")
        wind_table = dict(data.get("wind", {})) if isinstance(data.get("wind", {}), dict) \
            else data.get("wind")
        if isinstance(wind_table, dict) and "gusts" in wind_table:
            gusts = wind_table["gusts"]
            if not isinstance(gusts, (list, tuple)):
                raise ValueError(f"{source} [wind] gusts: expected an array of tables")
            wind_table["gusts"] = tuple(
                g if isinstance(g, GustSpec) else
                build(GustSpec, g, f"{source} [wind] gusts[{i}]") for i, g in enumerate(gusts))
        wind = build(WindSpec, wind_table, f"{source} [wind]")
        autopilot = build(AutopilotSpec, data.get("autopilot", {}), f"{source} [autopilot]")
        fault = build(FaultSpec, data.get("fault", {}), f"{source} [fault]")
        scenario = cls(name=str(data.get("name", Path(source).stem)), aircraft=aircraft,
                       flight=flight, wind=wind, autopilot=autopilot, fault=fault,
                       description=str(data.get("description", "")), source=source)
        scenario.validate()
        return scenario

    def validate(self) -> None:
        """Cross-field checks (each single field was checked when built)."""
        src, f, fl = self.source, self.fault, self.flight
        ratio = fl.internal_rate_hz * fl.sample_time_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"{src} [flight] internal_rate_hz: {fl.internal_rate_hz} Hz is "
                             f"not a whole multiple of the sample rate 1/{fl.sample_time_s} s")
        if f.type != "none" and f.onset_s > fl.duration_s:
            raise ValueError(f"{src} [fault] onset_s: {f.onset_s} s is beyond the flight "
                             f"([flight] duration_s = {fl.duration_s} s)")
        if f.type in ("pitot_step", "pitot_ramp", "gps_bias", "gps_course", "pitot_spikes") \
                and f.magnitude == 0.0:
            raise ValueError(f"{src} [fault] magnitude: a {f.type} fault needs a non-zero "
                             "magnitude")
        if f.type == "pitot_ramp" and f.rate <= 0.0:
            raise ValueError(f"{src} [fault] rate: a pitot_ramp fault needs rate > 0 (s_r)")
        if f.type == "icing" and (f.magnitude <= 0.0 or f.rate <= 0.0):
            raise ValueError(f"{src} [fault] magnitude/rate: icing needs magnitude > 0 "
                             "(depth, m/s) and rate > 0 (m/s per s)")
        if f.type in ("thrust_loss", "prop_damage") and not 0.0 < f.magnitude <= 1.0:
            raise ValueError(f"{src} [fault] magnitude: {f.type} needs a fraction in (0, 1], "
                             f"got {f.magnitude}")
        if self.autopilot.side_length < 4.0 * self.autopilot.airspeed_cmd**2 / (
                9.81 * max(1e-3, math.tan(self.aircraft.control.bank_max))):
            raise ValueError(f"{src} [autopilot] side_length: {self.autopilot.side_length} m "
                             "is too short for the turn radius at this airspeed and bank limit")

    # ------------------------------------------------------------------ export/override
    def to_dict(self) -> dict[str, Any]:
        """A self-contained dict (aircraft inlined) that ``from_dict`` rebuilds exactly."""
        return {"name": self.name, "description": self.description,
                "aircraft": self.aircraft.to_dict(), "flight": to_table(self.flight),
                "wind": to_table(self.wind), "autopilot": to_table(self.autopilot),
                "fault": to_table(self.fault)}

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def with_overrides(self, overrides: dict[str, Any], source: str | None = None) -> Scenario:
        """A copy with dotted-key overrides, e.g. ``{"fault.magnitude": 8.0, "seed": 3}``.

        Keys: ``table.field`` for flight/wind/autopilot/fault, ``airframe.mass_empty`` etc.
        for the aircraft model, and the shortcuts ``seed`` and ``duration_s``.
        """
        data = self.to_dict()
        src = source or f"{self.source} (overrides)"
        for key, value in overrides.items():
            path = _SHORTCUTS.get(key, key).split(".")
            if len(path) != 2:
                raise ValueError(f"{src}: override key {key!r} must be 'table.field'")
            table, name = path
            if table in MODEL_TABLES:
                target = data["aircraft"].setdefault(table, {})
                kind = MODEL_TABLES[table]
            elif table in ("flight", "wind", "autopilot", "fault"):
                target = data[table]
                kind = {"flight": FlightSpec, "wind": WindSpec, "autopilot": AutopilotSpec,
                        "fault": FaultSpec}[table]
            else:
                raise ValueError(f"{src}: override key {key!r}: unknown table {table!r}")
            fields = {f.name: f for f in dataclasses.fields(kind)}
            if name not in fields:
                raise ValueError(f"{src}: override key {key!r}: unknown field {name!r} of "
                                 f"[{table}] (known: {', '.join(fields)})")
            check_value("", fields[name], value, f"{src} [{table}]")
            target[name] = value
        if "gusts" in data["wind"]:
            data["wind"]["gusts"] = [to_table(g) if dataclasses.is_dataclass(g) else g
                                     for g in data["wind"]["gusts"]]
        return Scenario.from_dict(data, source=src)

    def replace(self, **changes: Any) -> Scenario:
        """``dataclasses.replace`` on whole tables (e.g. ``fault=FaultSpec(...)``), revalidated."""
        new = dataclasses.replace(self, **changes)
        new.validate()
        return new


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario TOML file; ``ValueError`` names the field and the file.

    ``aircraft`` names a model in the models directory that holds the scenario (the parent
    of ``scenarios/``) when there is one, else :data:`MODELS_DIR`.
    """
    path = Path(path)
    data = _read_toml(path)
    models_dir = None
    parent = path.resolve().parent
    if parent.name == "scenarios" and isinstance(data.get("aircraft", "banshee"), str):
        name = data.get("aircraft", "banshee")
        cand = parent.parent / (name if name.endswith(".toml") else f"{name}.toml")
        if cand.exists():
            models_dir = parent.parent
    return Scenario.from_dict(data, source=str(path), models_dir=models_dir)


def scenario_paths(directory: Path | None = None) -> list[Path]:
    """All scenario files of ``models/scenarios`` (sorted)."""
    return sorted((directory or SCENARIOS_DIR).glob("*.toml"))
