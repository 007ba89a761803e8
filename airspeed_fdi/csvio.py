"""The project's one CSV writer for traces and tables, with full float64 precision.

Format (fmpy's dialect, what ``airspeed-fdi check``, the co-simulation master, the aircraft
simulator and the log tables write): optional ``# `` comment lines, one header row of column
names (``time`` first when there is one), then one row per sample, comma separated, rows ended
by ``\\r\\n`` (Python's ``csv`` default, as the committed reference traces are).

**Precision**: every float is written as Python's ``repr`` of the float64, the shortest
decimal string that reads back as the *same* float64 (at most 17 significant digits), so
``read_csv(write_csv(x))`` gives ``x`` bit for bit.  NaN is written ``nan``, infinities
``inf`` / ``-inf`` (``float()`` and numpy read both).  Booleans are written 0/1, integers as
integers.  Files written with fewer digits before (9 or 10 significant digits) read as they are.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

_WORDS = {"true": 1.0, "false": 0.0}


def _cells(values: Any, name: str) -> list[Any]:
    """One column as the cells ``csv.writer`` writes (repr for floats: round trip)."""
    col = np.asarray(values)
    if col.ndim != 1:
        raise ValueError(f"CSV column {name!r} must be 1-D, it has shape {col.shape}")
    if col.dtype == np.bool_:
        return col.astype(np.int64).tolist()
    if np.issubdtype(col.dtype, np.integer):
        return col.tolist()
    if np.issubdtype(col.dtype, np.floating):
        return [repr(v) for v in col.astype(np.float64).tolist()]
    raise ValueError(f"CSV column {name!r}: cannot write values of type {col.dtype}")


def cell(value: Any) -> int | str:
    """One value as :func:`write_csv` writes it: Booleans 0/1, integers as they are, floats
    as their round-trip ``repr`` (for writers that get their values one row at a time)."""
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, int | np.integer):
        return int(value)
    return repr(float(value))


class CsvRowWriter:
    """A file of :func:`write_csv`'s format written row by row (values arriving live).

    ``# `` comment lines and the header at once, then :meth:`write_row` per sample; use as a
    context manager (or call :meth:`close`).
    """

    def __init__(self, path: str | Path, names: Sequence[str],
                 comment: str | None = None) -> None:
        self.path = Path(path)
        self.names = list(names)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", newline="")
        if comment:
            for line in comment.splitlines():
                self._file.write(f"# {line}\n")
        self._writer = csv.writer(self._file)
        self._writer.writerow(self.names)

    def write_row(self, values: Sequence[Any]) -> None:
        """One row, values in the order of ``names``."""
        if len(values) != len(self.names):
            raise ValueError(f"{self.path}: a row of {len(values)} values for "
                             f"{len(self.names)} columns")
        self._writer.writerow([cell(v) for v in values])

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> CsvRowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_csv(path: str | Path, columns: Mapping[str, Any],
              comment: str | None = None) -> Path:
    """Write equal-length columns to ``path`` (see the module docstring for the format).

    Args:
        path: the file to write (its folder is created).
        columns: name -> 1-D array (float, integer or Boolean); ``time`` goes first.
        comment: text written before the header, each line prefixed ``# ``.

    Returns:
        ``path``.

    Raises:
        ValueError: columns of different lengths, or a column that is not 1-D numbers.
    """
    path = Path(path)
    names = list(columns)
    if "time" in names:
        names.remove("time")
        names.insert(0, "time")
    cells = [_cells(columns[n], n) for n in names]
    lengths = {n: len(c) for n, c in zip(names, cells, strict=True)}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{path}: CSV columns have different lengths: "
                         + ", ".join(f"{n} {k}" for n, k in lengths.items()))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        if comment:
            for line in comment.splitlines():
                fh.write(f"# {line}\n")
        writer = csv.writer(fh)
        writer.writerow(names)
        writer.writerows(zip(*cells, strict=True))
    return path


def _number(text: str) -> float:
    word = text.strip().lower()
    return _WORDS[word] if word in _WORDS else float(text)


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a file of :func:`write_csv`'s format back as float64 columns.

    Leading ``#`` lines are skipped; ``true``/``false`` read as 1/0.  Raises ValueError naming
    the file (and line) when it has no data rows, a row of the wrong length or a non-number.
    """
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            lines = [line for line in fh if not line.startswith("#")]
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from exc
    rows = list(csv.reader(lines))
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header row and at least one data row")
    header = [h.strip() for h in rows[0]]
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"{path}: data row {i + 1} has {len(row)} fields, the header "
                             f"has {len(header)}")
        try:
            data[i] = [_number(x) for x in row]
        except ValueError:
            raise ValueError(f"{path}: data row {i + 1}: a field is not a number: "
                             f"{row}") from None
    return {name: data[:, j] for j, name in enumerate(header)}
