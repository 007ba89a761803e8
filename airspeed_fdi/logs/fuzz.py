"""Hostile variants of a valid log, for the readers' fuzz test and benchmark.

Three kinds, in turn: random bytes (of random length), a valid beginning (header and
definitions) followed by random bytes, and the valid file cut at an offset.  The cuts are
spread over the whole file (stratified), so a small count still covers the header, the
definitions and the data.  Everything comes from one seeded numpy generator.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

KINDS = ("random", "header+garbage", "truncated")


@dataclass(frozen=True)
class Case:
    """One hostile file: its kind, its bytes and a short description of how it was made."""

    kind: str
    data: bytes
    how: str


def hostile_cases(good: bytes, n: int, seed: int, max_garbage: int = 8192) -> Iterator[Case]:
    """``n`` hostile variants of the valid log ``good`` (kinds in turn, seeded)."""
    rng = np.random.default_rng(seed)
    per_kind = max(1, -(-n // len(KINDS)))
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        j = i // len(KINDS)  # index within the kind
        if kind == "random":
            size = int(rng.integers(1, max_garbage))
            yield Case(kind, rng.bytes(size), f"{size} random bytes")
        elif kind == "header+garbage":
            # a valid prefix of 1 .. 4096 bytes (header, flags, formats), then garbage
            keep = int(rng.integers(1, min(len(good), 4096) + 1))
            size = int(rng.integers(1, max_garbage))
            yield Case(kind, good[:keep] + rng.bytes(size),
                       f"first {keep} valid bytes + {size} random bytes")
        else:
            lo = len(good) * j // per_kind
            hi = max(lo + 1, len(good) * (j + 1) // per_kind)
            cut = int(rng.integers(lo, hi))
            yield Case(kind, good[:cut], f"cut at byte {cut} of {len(good)}")


@dataclass(frozen=True)
class Outcome:
    """What a reader did with one case: ``"ok"``, ``"LogError"`` or another error type."""

    result: str
    message: str
    seconds: float


def read_case(path: Path, case: Case) -> Outcome:
    """Write ``case`` to ``path`` and read it with :func:`airspeed_fdi.logs.read_log`."""
    from airspeed_fdi.logs import LogError, read_log

    path.write_bytes(case.data)
    start = time.perf_counter()
    try:
        read_log(path)
        result, message = "ok", ""
    except LogError as exc:
        result, message = "LogError", str(exc)
    except Exception as exc:  # noqa: BLE001 - the fuzz test reports it as a failure
        result, message = type(exc).__name__, str(exc)
    return Outcome(result, message, time.perf_counter() - start)
