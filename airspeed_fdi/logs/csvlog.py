"""CSV logs with a column mapping (names, units, scale) to the telemetry signals.

Columns named like the telemetry (``time, v_pitot, ...``, SI units, the project's own CSV
as written by :meth:`LogTelemetry.to_csv`) are taken as they are; a mapping entry overrides
the signal it names and leaves the others so (one ``--column`` changes one signal).  A
mapping entry is ``signal -> "column"``, ``"column:unit"`` or a table
``{column = "...", unit = "knots", scale = 1.0, offset = 0.0}``; units are those of
:data:`airspeed_fdi.logs.units.UNITS` (deg/rad, rpm/rev/s, knots, km/h, %, ms, ...).
Lines starting with ``#`` are comments.  A cell that is not a number becomes NaN and is
reported with its line; a short row (e.g. a truncated last line) is dropped and reported.
"""

from __future__ import annotations

import csv
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.logs.bounds import DEFAULT_LIMITS, ReadLimits, check_size
from airspeed_fdi.logs.resample import increasing_mask
from airspeed_fdi.logs.table import LogError, RawLog, Stream
from airspeed_fdi.logs.units import DEFAULT_UNIT, unit_scale
from airspeed_fdi.signals import TELEMETRY_NAMES

_TRUE = {"1", "true", "yes", "y", "t", "on"}
_FALSE = {"0", "false", "no", "n", "f", "off", ""}


@dataclass(frozen=True)
class Column:
    """Where one signal is in the CSV and how to convert it: si = value * scale + offset."""

    column: str
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    #: the user named the unit (or a scale), so it is not second-guessed
    declared: bool = field(default=False, compare=False)


def parse_mapping(mapping: Mapping[str, Any], source: str = "column mapping"
                  ) -> dict[str, Column]:
    """Turn a user mapping into :class:`Column` s; ValueError naming the bad entry."""
    out: dict[str, Column] = {}
    for signal, spec in mapping.items():
        if signal not in TELEMETRY_NAMES:
            raise ValueError(f"{source}: {signal!r} is not a telemetry signal "
                             f"(one of {', '.join(TELEMETRY_NAMES)})")
        scale, offset = 1.0, 0.0
        if isinstance(spec, str):
            column, _, unit = spec.partition(":")
        elif isinstance(spec, Mapping):
            unknown = set(spec) - {"column", "unit", "scale", "offset"}
            if "column" not in spec or unknown:
                raise ValueError(f"{source}: {signal} needs 'column' and may have 'unit', "
                                 f"'scale', 'offset' (got {', '.join(map(str, spec))})")
            column, unit = str(spec["column"]), str(spec.get("unit", ""))
            try:
                scale = float(spec.get("scale", 1.0))
                offset = float(spec.get("offset", 0.0))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{source}: {signal}: scale/offset must be numbers") from exc
        else:
            raise ValueError(f"{source}: {signal}: expected 'column[:unit]' or a table, "
                             f"got {spec!r}")
        declared = bool(unit.strip()) or scale != 1.0 or offset != 0.0
        unit = unit.strip() or DEFAULT_UNIT[signal]
        try:
            u_scale, u_offset = unit_scale(signal, unit)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from exc
        out[signal] = Column(column.strip(), scale * u_scale, offset * u_scale + u_offset,
                             unit, declared)
    return out


def load_mapping(path: str | Path) -> dict[str, Column]:
    """A mapping from a TOML file: entries under ``[columns]`` (or at top level)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read column mapping: {exc}") from exc
    return parse_mapping(data.get("columns", data), source=str(path))


def _rows(path: Path, limits: ReadLimits = DEFAULT_LIMITS
          ) -> tuple[list[str], list[list[str]], list[int], int]:
    """Header, data rows, their 1-based line numbers and the header's line number."""
    check_size(path, limits)
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    numbered = [(i, line) for i, line in enumerate(text.splitlines(), 1)
                if line.strip() and not line.lstrip().startswith("#")]
    if not numbered:
        raise LogError(f"{path}: empty CSV (no header line)")
    reader = csv.reader(line for _, line in numbered)
    try:
        parsed = list(reader)
    except csv.Error as exc:
        raise LogError(f"{path}:{numbered[reader.line_num - 1][0]}: not CSV text: "
                       f"{exc}") from None
    header = [h.strip() for h in parsed[0]]
    if not all(h.isprintable() and "\ufffd" not in h for h in header):
        raise LogError(f"{path}:{numbered[0][0]}: not a CSV log (the header line holds "
                       "bytes that are not text)")
    return header, parsed[1:], [i for i, _ in numbered[1:]], numbered[0][0]


def _to_float(cells: list[str], boolean: bool) -> tuple[np.ndarray, list[int]]:
    """Column of text cells as floats; returns (values, indices of the cells that are not
    numbers, empty ones included; NaN in the values)."""
    if boolean:
        low = [c.strip().lower() for c in cells]
        out = np.array([1.0 if c in _TRUE else 0.0 if c in _FALSE else np.nan for c in low])
        bad = []
        for k, c in enumerate(low):
            if c in _TRUE or c in _FALSE:
                continue
            try:  # numeric truth values such as 2.0
                out[k] = float(float(c) != 0.0)
            except ValueError:
                bad.append(k)
        return out, bad
    try:
        return np.array(cells, dtype=float), []
    except ValueError:
        out = np.full(len(cells), np.nan)
        bad = []
        for k, c in enumerate(cells):
            try:
                out[k] = float(c)
            except ValueError:
                bad.append(k)
        return out, bad


def cells_time(rows: list[list[str]], index: dict[str, int],
               mapping: Mapping[str, Column], k: int) -> str:
    """The time cell of row ``k`` as written in the file."""
    return repr(rows[k][index[mapping["time"].column]].strip())


def read_csv(path: str | Path, columns: Mapping[str, Any] | None = None,
             limits: ReadLimits = DEFAULT_LIMITS) -> RawLog:
    """Read a CSV log into streams (SI units); see the module docstring for the mapping.

    The parse is linear in the file size, which ``limits.max_bytes`` bounds."""
    path = Path(path)
    header, rows, numbers, header_line = _rows(path, limits)
    # columns named like the telemetry are taken as they are; the mapping overrides signals
    mapping = {name: Column(name) for name in TELEMETRY_NAMES if name in header}
    if columns and isinstance(next(iter(columns.values())), Column):
        mapping.update(columns)  # already parsed
    elif columns:
        mapping.update(parse_mapping(columns))
    raw = RawLog(format="csv", topics={"rows": len(rows)})
    missing = [f"{sig} -> {col.column!r}" for sig, col in mapping.items()
               if col.column not in header]
    if missing:
        raise LogError(f"{path}:{header_line}: column(s) not in the header: "
                       f"{', '.join(missing)} (header has: {', '.join(header)})")
    if "time" not in mapping:
        raise LogError(f"{path}:{header_line}: no time column (header has: "
                       f"{', '.join(header)}); map one, e.g. time = 't_ms:ms'")
    width = len(header)
    short = [k for k, r in enumerate(rows) if len(r) < width]
    if short:
        raw.warnings.append(f"{path}:{numbers[short[0]]}: {len(short)} row(s) with fewer "
                            f"than {width} fields dropped (truncated file?)")
        keep = [k for k, r in enumerate(rows) if len(r) >= width]
        rows = [rows[k] for k in keep]
        numbers = [numbers[k] for k in keep]
    if not rows:
        raise LogError(f"{path}: no data rows after the header (line {header_line})")
    index = {name: j for j, name in enumerate(header)}
    values: dict[str, np.ndarray] = {}
    for signal, col in mapping.items():
        j = index[col.column]
        cells = [r[j].strip() for r in rows]
        x, bad = _to_float(cells, boolean=signal == "gps_valid")
        if bad:
            empty = sum(cells[k] == "" for k in bad)
            what = f", {empty} of them empty" if empty else ""
            raw.warnings.append(f"{path}:{numbers[bad[0]]}: column {col.column!r}: "
                                f"{len(bad)} cell(s) not a number (first "
                                f"{cells[bad[0]]!r}{what}) read as missing")
        values[signal] = x * col.scale + col.offset
    t = values.pop("time")
    keep = increasing_mask(t)
    if not keep.all():
        bad = np.flatnonzero(~keep)
        dup = int(np.count_nonzero(t[bad[bad > 0]] == t[bad[bad > 0] - 1]))
        raw.warnings.append(f"{path}:{numbers[bad[0]]}: {bad.size} row(s) with a time not "
                            f"after the previous one dropped ({dup} duplicated; first "
                            f"time {cells_time(rows, index, mapping, bad[0])})")
        t = t[keep]
        values = {k: v[keep] for k, v in values.items()}
    for signal, x in values.items():
        col = mapping[signal]
        ok = np.isfinite(t) & np.isfinite(x)
        unit = f" [{col.unit}]" if col.unit else ""
        raw.streams[signal] = Stream(t[ok], x[ok], f"csv:{col.column}{unit}",
                                     declared_unit=col.declared)
    return raw
