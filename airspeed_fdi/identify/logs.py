"""Fault-free flights from log files for ``fit`` and ``calibrate --logs``.

A log is named as ``LOG`` (whole log, or the ``--start``/``--stop`` window) or
``LOG@START:STOP`` (its own window, seconds from the start of the table; either end may be
left out).  Every format ``airspeed-fdi replay`` reads is read the same way
(:func:`airspeed_fdi.logs.read_log`); a signal the diagnosis needs that the log does not have
is named in one line with the file and what was expected.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.identify.telemetry import REQUIRED, _expect

_WINDOW = re.compile(r"^(?P<start>[-+0-9.eE]*):(?P<stop>[-+0-9.eE]*)$")


@dataclass(frozen=True)
class LogSegment:
    """One fault-free stretch of a log: path and window [s] (None = open end)."""

    path: Path
    start: float | None = None
    stop: float | None = None

    @property
    def label(self) -> str:
        if self.start is None and self.stop is None:
            return str(self.path)
        a = "" if self.start is None else f"{self.start:g}"
        b = "" if self.stop is None else f"{self.stop:g}"
        return f"{self.path}@{a}:{b}"


def parse_segment(text: str, start: float | None = None,
                  stop: float | None = None) -> LogSegment:
    """``LOG`` or ``LOG@START:STOP``; ``start``/``stop`` apply when the log names none."""
    head, sep, tail = text.rpartition("@")
    m = _WINDOW.match(tail) if sep else None
    if m is None:
        return LogSegment(Path(text), start, stop)
    try:
        a = float(m["start"]) if m["start"] else None
        b = float(m["stop"]) if m["stop"] else None
    except ValueError:
        raise ValueError(f"{text}: expected LOG@START:STOP in seconds") from None
    if a is not None and b is not None and not b > a:
        raise ValueError(f"{text}: STOP must be after START")
    return LogSegment(Path(head), a, b)


def read_segment(seg: LogSegment, config: Any, *, format: str | None = None,
                 rate_hz: float = 10.0, columns: Any = None,
                 keep_fallback: bool = True) -> tuple[dict[str, np.ndarray], list[str]]:
    """The segment's telemetry and the reader's warnings.

    ``keep_fallback=False`` drops an n_prop the reader derived from throttle (``fit`` refits
    the throttle map with the thrust map it finds).  LogError/ValueError name file and signal.
    """
    from airspeed_fdi.logs import read_log
    from airspeed_fdi.logs.reader import apply_nprop_fallback
    from airspeed_fdi.logs.table import LogError

    log = read_log(seg.path, format=format, rate_hz=rate_hz, columns=columns,
                   nprop_fallback=False).window(seg.start, seg.stop)
    if len(log) < 20:
        raise LogError(f"{seg.label}: the window leaves {len(log)} samples")
    report = log.report
    t = log.telemetry["time"]
    if report.signals["n_prop"].source is None:
        # the throttle -> n_prop fallback, fitted on the whole (fault-free) segment
        apply_nprop_fallback(log, config, (float(t[0]), float(t[-1]) + log.dt))
    for sig in REQUIRED[1:]:
        info = report.signals.get(sig)
        if info is None or info.source is None:
            raise LogError(f"{seg.label}: signal {sig!r} not found in the log (expected "
                           f"{_expect(sig)})")
    nprop, thr = report.signals.get("n_prop"), report.signals.get("throttle")
    if (nprop is None or nprop.source is None) and (thr is None or thr.source is None):
        raise LogError(f"{seg.label}: neither propeller speed ('n_prop', {_expect('n_prop')}) "
                       "nor throttle is in the log: the thrust observer (R2) cannot run")
    tel = {k: np.asarray(v) for k, v in log.telemetry.items()}
    if report.nprop_fallback is not None and not keep_fallback:
        tel.pop("n_prop")
    tel["time"] = tel["time"] - tel["time"][0]
    return tel, [f"{seg.label}: {w}" for w in report.warnings]
