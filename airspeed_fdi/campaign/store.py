"""Campaign results on disk: one columnar ``.npz`` per batch of flights, written atomically.

A flight's result is a flat mapping of names to small numpy arrays (scalars as 0-d arrays,
the task itself as its JSON text under ``"task"``; see :mod:`airspeed_fdi.campaign.runner`).
A batch of results is stored *columnar*: for every name, the values of all flights of the
batch concatenated into one array, with per-flight offsets and shapes, so a batch of 50
flights is a few dozen arrays, not 50 x 60 objects.  Text (the task JSON) is stored as UTF-8
bytes the same way.  Files are ``np.savez_compressed`` (the task JSONs of a batch repeat
the same scheme configurations and compress ~20x), ``allow_pickle=False`` on reading.

Layout of a batch file (``OUT/batches/<id>.npz``), for each result name ``k``:

* ``v:k`` the concatenated flattened values (``t:k`` for text, as uint8 UTF-8 bytes),
* ``i:k`` the index, ``int64 (n, 2 + ndim)``: row ``i`` is the end offset of flight ``i``'s
  values in ``v:k`` (they start where flight ``i - 1``'s end), then 1 and the shape of its
  value, or -1s for a flight without ``k``.

plus ``ids`` (the task ids, ``U`` strings) and ``format`` (:data:`FORMAT`).

Writing goes to a temporary file in the same directory, is fsynced and moved into place with
:func:`os.replace`, so a killed process leaves either the whole batch or none.  A file that
cannot be read back is moved aside to ``corrupt/`` and its flights are re-run.  Result files
of one task each (``OUT/tasks/<id>.npz``, what campaigns wrote before batches) are still read.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

BATCH_DIR = "batches"
TASK_DIR = "tasks"  #: one file per task: the store before batches (read only)
CORRUPT_DIR = "corrupt"
ERROR_DIR = "errors"
FORMAT = 2  #: version of the batch layout

Result = dict[str, Any]


class CorruptResult(Exception):
    """A result file exists but cannot be read back."""


# ------------------------------------------------------------------ columnar packing
def _text(v: Any) -> str | None:
    """``v`` as text if it is a string (or a 0-d numpy string), else None."""
    if isinstance(v, str):
        return v
    if isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind == "U":
        return str(v)
    return None


def pack(ids: Sequence[str], results: Sequence[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Columnar arrays of ``results`` (one mapping per flight, ``ids[i]`` its task id)."""
    if len(ids) != len(results):
        raise ValueError(f"pack: {len(ids)} ids for {len(results)} results")
    n = len(results)
    names: dict[str, None] = {}
    for r in results:
        names.update(dict.fromkeys(r))
    out: dict[str, np.ndarray] = {"ids": np.array(list(ids), dtype=str),
                                  "format": np.array(FORMAT)}
    for k in names:
        values: list[np.ndarray | None] = []
        kinds = set()
        for r in results:
            if k not in r:
                values.append(None)
                continue
            text = _text(r[k])
            kinds.add(text is not None)
            values.append(np.asarray(r[k]) if text is None
                          else np.frombuffer(text.encode(), dtype=np.uint8))
        if len(kinds) > 1:
            raise ValueError(f"pack: result {k!r} is text in some flights, numbers in others")
        present = [v for v in values if v is not None]
        ndim = present[0].ndim
        if any(v.ndim != ndim for v in present):
            raise ValueError(f"pack: result {k!r} has different dimensions in different "
                             "flights")
        # index row i: end offset of flight i's values, 1 if present (else -1), its shape
        index = np.full((n, ndim + 2), -1, dtype=np.int64)
        end = 0
        for i, v in enumerate(values):
            end += 0 if v is None else v.size
            index[i, 0] = end
            if v is not None:
                index[i, 1:] = (1, *v.shape)
        out[f"{'t' if kinds == {True} else 'v'}:{k}"] = np.concatenate(
            [v.ravel() for v in present])
        out[f"i:{k}"] = index
    return out


def unpack(arrays: Mapping[str, np.ndarray]) -> list[tuple[str, Result]]:
    """``(task id, result)`` per flight of a packed batch; numeric values are views."""
    ids = [str(x) for x in np.asarray(arrays["ids"]).tolist()]
    rows: list[Result] = [{} for _ in ids]
    for key in arrays:
        if key[:2] not in ("v:", "t:"):
            continue
        name, text = key[2:], key[0] == "t"
        flat, index = arrays[key], arrays[f"i:{name}"].tolist()
        start = 0
        for i, (end, present, *shape) in enumerate(index):
            if present == 1:
                v = flat[start:end]
                rows[i][name] = v.tobytes().decode() if text else v.reshape(shape)
            start = end
    return list(zip(ids, rows, strict=True))


# ------------------------------------------------------------------ files
def batch_id(ids: Iterable[str]) -> str:
    """A batch file's name: a hash of its task ids (the same flights, the same name)."""
    return "b-" + hashlib.sha256("\n".join(ids).encode()).hexdigest()[:16]


def batch_path(outdir: Path, bid: str) -> Path:
    return Path(outdir) / BATCH_DIR / f"{bid}.npz"


def _atomic_savez(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_batch(outdir: Path, packed: Mapping[str, np.ndarray]) -> Path:
    """Write one packed batch (see :func:`pack`) atomically; returns its path."""
    ids = [str(x) for x in np.asarray(packed["ids"]).tolist()]
    return _atomic_savez(batch_path(outdir, batch_id(ids)), packed)


def read_batch(path: Path) -> list[tuple[str, Result]]:
    """Read a batch file back; raises :class:`CorruptResult` naming the file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        if int(arrays["format"]) != FORMAT:
            raise ValueError(f"batch format {int(arrays['format'])}, this version reads "
                             f"{FORMAT}")
        rows = unpack(arrays)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError,
            UnicodeDecodeError) as exc:
        raise CorruptResult(f"{path}: unreadable result file ({exc})") from exc
    for task_id, r in rows:
        if "task" not in r:
            raise CorruptResult(f"{path}: flight {task_id} has no 'task' record")
    return rows


def result_path(outdir: Path, task_id: str) -> Path:
    """Where the store before batches kept one task's result."""
    return Path(outdir) / TASK_DIR / f"{task_id}.npz"


def read_result(path: Path) -> Result:
    """Read a one-task result file (the store before batches); raises CorruptResult."""
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CorruptResult(f"{path}: unreadable result file ({exc})") from exc
    if "task" not in out:
        raise CorruptResult(f"{path}: result file has no 'task' record")
    out["task"] = str(out["task"])
    return out


def load_results(outdir: Path, log: Callable[[str], None] | None = None
                 ) -> tuple[dict[str, Result], list[str]]:
    """Every stored result of ``outdir``: (task id -> result, messages on corrupt files).

    Batch files are read in name order; a flight stored twice (a batch re-run after its
    first copy was written) keeps its first copy.  Corrupt files are moved to ``corrupt/``.
    """
    outdir = Path(outdir)
    results: dict[str, Result] = {}
    messages: list[str] = []
    files = sorted((outdir / BATCH_DIR).glob("*.npz")) + sorted(
        (outdir / TASK_DIR).glob("*.npz"))
    for path in files:
        try:
            rows = (read_batch(path) if path.parent.name == BATCH_DIR
                    else [(path.stem, read_result(path))])
        except CorruptResult as exc:
            dest = quarantine(outdir, path)
            messages.append(f"{exc}; moved to {dest}, its flights will be re-run")
            if log is not None:
                log(f"warning: {messages[-1]}")
            continue
        for task_id, r in rows:
            results.setdefault(task_id, r)
    return results, messages


def quarantine(outdir: Path, path: Path) -> Path:
    """Move a corrupt result file to ``corrupt/`` (kept for inspection); returns new path."""
    dest_dir = Path(outdir) / CORRUPT_DIR
    dest_dir.mkdir(parents=True, exist_ok=True)
    dest = dest_dir / f"{path.stem}.{int(time.time() * 1000)}.npz"
    os.replace(path, dest)
    return dest


def write_error(outdir: Path, task_id: str, text: str) -> Path:
    path = Path(outdir) / ERROR_DIR / f"{task_id}.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def clear_error(outdir: Path, task_id: str) -> None:
    (Path(outdir) / ERROR_DIR / f"{task_id}.txt").unlink(missing_ok=True)
