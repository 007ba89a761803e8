"""Per-task result files: one small ``.npz`` per finished task, written atomically.

A result is a flat mapping of names to numpy arrays (scalars as 0-d arrays, the task itself as
its JSON text under ``"task"``).  Writing goes to a temporary file in the same directory and
is moved into place with :func:`os.replace`, so a killed process leaves either the whole file
or none.  A file that cannot be read back is moved aside to ``corrupt/`` and its task re-run.
"""

from __future__ import annotations

import os
import tempfile
import time
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

TASK_DIR = "tasks"
CORRUPT_DIR = "corrupt"
ERROR_DIR = "errors"


class CorruptResult(Exception):
    """A result file exists but cannot be read back."""


def result_path(outdir: Path, task_id: str) -> Path:
    return Path(outdir) / TASK_DIR / f"{task_id}.npz"


def write_result(outdir: Path, task_id: str, result: Mapping[str, Any]) -> Path:
    """Write one task's result atomically; returns its path."""
    path = result_path(outdir, task_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(v) for k, v in result.items()}
    fd, tmp = tempfile.mkstemp(prefix=f".{task_id}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_result(path: Path) -> dict[str, Any]:
    """Read a result file back; raises :class:`CorruptResult` naming the file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CorruptResult(f"{path}: unreadable result file ({exc})") from exc
    if "task" not in out:
        raise CorruptResult(f"{path}: result file has no 'task' record")
    return out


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
