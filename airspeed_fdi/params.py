"""Frozen parameter tables: one field helper, one value check and one validating builder.

The diagnoser's configuration, every table of the aircraft model (``models/banshee.toml``)
and of a scenario are frozen dataclasses whose fields carry ``unit``, ``description`` and
bounds in their metadata (the FMU parameters are generated from it).  :func:`check_value`
validates one value against its field; :func:`build` turns a TOML table into such a
dataclass and raises ``ValueError`` naming the table, the field and the file for anything
wrong (unknown key, missing key, wrong type, out of bounds, not one of the choices).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import MISSING, field
from typing import Any, TypeVar

T = TypeVar("T")


def param(default: Any = MISSING, unit: str = "", description: str = "",
          lo: float | None = None, hi: float | None = None, *, strict_lo: bool = False,
          choices: tuple[str, ...] | None = None) -> Any:
    """A dataclass field with unit/description/bounds metadata (no default = required)."""
    meta = {"unit": unit, "description": description, "min": lo, "max": hi,
            "strict_min": strict_lo, "choices": choices}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return field(default_factory=lambda: value, metadata=meta)
    return field(default=default, metadata=meta)


def _kind(f: dataclasses.Field) -> str:
    """The declared type of a field as one of float/int/bool/str/tuple/optional_float."""
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    t = t.replace(" ", "")
    if t in ("float|None", "None|float", "Optional[float]"):
        return "optional_float"
    if t.startswith("tuple"):
        return "tuple"
    return t


def check_value(cls_name: str, f: dataclasses.Field, value: Any, where: str) -> Any:
    """Validate and normalise one value for field ``f``; ``where`` names table and file
    (may be empty), ``cls_name`` the dataclass (may be empty)."""
    meta, kind = f.metadata, _kind(f)
    name = " ".join(part for part in (where, f"{cls_name}.{f.name}" if cls_name else f.name)
                    if part)
    if kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ValueError(f"{name}: {value!r} is not one of {', '.join(choices)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true or false, got {value!r}")
        return value
    if kind == "tuple":
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name}: expected an array, got {value!r}")
        return tuple(value)
    if kind == "optional_float" and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if kind == "int":
        if int(value) != value:
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None and (value < lo or (meta.get("strict_min") and value == lo)):
        rel = ">" if meta.get("strict_min") else ">="
        raise ValueError(f"{name}: must be {rel} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ValueError(f"{name}: must be <= {hi}, got {value!r}")
    return value


def build(cls: type[T], table: Any, where: str) -> T:
    """Build dataclass ``cls`` from a TOML table.

    ``where`` names the table and file in messages, e.g. ``"models/banshee.toml [airframe]"``.
    """
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)} "
                         f"(known: {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        if name in table:
            values[name] = check_value("", f, table[name], where)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise ValueError(f"{where}: missing required key {name!r}")
    return cls(**values)


def to_table(obj: Any) -> dict[str, Any]:
    """A dataclass as a TOML-ready dict (None values dropped, tuples as lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        if dataclasses.is_dataclass(value):
            value = to_table(value)
        elif isinstance(value, tuple):
            value = [to_table(v) if dataclasses.is_dataclass(v) else v for v in value]
        out[f.name] = value
    return out


def describe(cls: type) -> list[tuple[str, str, str]]:
    """(name, unit, description) of every field, for README tables and FMU parameters."""
    return [(f.name, f.metadata.get("unit", ""), f.metadata.get("description", ""))
            for f in dataclasses.fields(cls)]
