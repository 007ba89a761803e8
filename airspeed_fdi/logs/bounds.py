"""Size and time bounds of the log readers: a hostile file gives an error, never a hang.

Every reader checks the file size against :attr:`ReadLimits.max_bytes` before reading it
and works under a deadline of :attr:`ReadLimits.time_limit_s` seconds.  The project's own
parsers (tlog framing walk, CSV) are linear in the file size, so the size bound bounds
their time; the third-party ones are bounded where they loop:

* pyulog re-reads the file only by seeking backwards (its one-byte resynchronisation after
  a corrupt message header).  A message cut by the end of the file inside the definitions
  section makes that seek go back further than it read, so pyulog 1.x loops forever on a
  valid header followed by random bytes.  :class:`BoundedStream` is the file pyulog reads:
  it counts the bytes every backward seek gives back and stops the parse (with
  :class:`BudgetExceeded`, which pyulog does not catch) once they exceed
  :attr:`ReadLimits.reread_factor` times the file size, or when the deadline passes.
  Reading forward only always ends at the end of the file, so this bounds the parse.
* pymavlink's DataFlash indexer advances by at least one byte per step; its progress
  callback carries the deadline (:meth:`Deadline.progress`).
"""

from __future__ import annotations

import io
import os
import time
from dataclasses import dataclass
from pathlib import Path

from airspeed_fdi.logs.table import LogError

MIB = 1 << 20


@dataclass(frozen=True)
class ReadLimits:
    """How much a reader may take: file size [bytes], wall time [s], re-read factor [1]."""

    max_bytes: int = 4096 * MIB  #: larger files are refused before reading
    time_limit_s: float = 300.0  #: wall-clock time one read may take [s]
    reread_factor: float = 64.0  #: bytes a parser may re-read, as a multiple of the size

    def __post_init__(self) -> None:
        if not (self.max_bytes > 0 and self.time_limit_s > 0 and self.reread_factor >= 0):
            raise ValueError(f"read limits must be positive, got {self}")


DEFAULT_LIMITS = ReadLimits()


class BudgetExceeded(Exception):
    """A parser went past its time or re-read budget (deliberately not a ValueError, so
    that third-party parsers that catch ValueError on corrupt data let it through)."""


def check_size(path: str | Path, limits: ReadLimits = DEFAULT_LIMITS) -> int:
    """The size of the file at ``path`` [bytes]; LogError if unreadable or too large."""
    path = Path(path)
    try:
        size = os.stat(path).st_size
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if size > limits.max_bytes:
        raise LogError(f"{path}: {size} bytes is larger than the reader's limit of "
                       f"{limits.max_bytes} bytes (ReadLimits.max_bytes)")
    return size


class Deadline:
    """The wall-clock end of one read; :meth:`check` raises BudgetExceeded after it."""

    def __init__(self, limits: ReadLimits = DEFAULT_LIMITS) -> None:
        self.limit_s = limits.time_limit_s
        self.end = time.monotonic() + limits.time_limit_s

    def check(self) -> None:
        if time.monotonic() > self.end:
            raise BudgetExceeded(f"gave up after the time limit of {self.limit_s:g} s "
                                 "(ReadLimits.time_limit_s)")

    def progress(self, _percent: int) -> None:
        """Progress callback for parsers that report one (pymavlink's indexer)."""
        self.check()


class BoundedStream(io.BytesIO):
    """An in-memory file whose backward seeks are budgeted and whose seeks check a deadline.

    ``reread`` counts the bytes given back by backward seeks; past ``budget`` bytes (or
    past the deadline) the next seek raises :class:`BudgetExceeded` naming the offset.
    """

    def __init__(self, data: bytes, limits: ReadLimits = DEFAULT_LIMITS) -> None:
        super().__init__(data)
        self.size = len(data)
        self.budget = int(limits.reread_factor * len(data)) + MIB
        self.reread = 0
        self.deadline = Deadline(limits)

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        before = self.tell()
        self.deadline.check()
        pos = super().seek(offset, whence)
        if pos < before:
            self.reread += before - pos
            if self.reread > self.budget:
                raise BudgetExceeded(
                    f"made no progress near byte {before} (it re-read "
                    f"{self.reread} bytes of a {self.size}-byte file)")
        return pos
