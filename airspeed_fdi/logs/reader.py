"""``read_log``: any supported log -> one :class:`LogTelemetry` table.

The format comes from the file's first bytes (ULog magic, DataFlash FMT record, tlog
timestamp + MAVLink start byte, else text = CSV); the extension is only a tie-breaker and
a mismatch is reported.  After resampling, a log without propeller speed gets the
throttle map of :mod:`airspeed_fdi.logs.nprop_fallback` (flagged in the report).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.logs.bounds import DEFAULT_LIMITS, ReadLimits
from airspeed_fdi.logs.table import (
    DEFAULT_RATE_HZ,
    LogError,
    LogTelemetry,
    RawLog,
    build_table,
)

FORMATS = ("ulog", "dataflash", "tlog", "csv")
EXTENSIONS = {".ulg": "ulog", ".ulog": "ulog", ".bin": "dataflash", ".log": "dataflash",
              ".tlog": "tlog", ".csv": "csv", ".txt": "csv"}


def detect_format(path: str | Path) -> tuple[str, str | None]:
    """``(format, warning)`` of the file at ``path``, from its content first.

    LogError when the file is empty, unreadable or matches no format.
    """
    from airspeed_fdi.logs.dataflash import DF_MAGIC
    from airspeed_fdi.logs.tlog import looks_like_tlog
    from airspeed_fdi.logs.ulog import ULOG_MAGIC

    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(512)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if not head:
        raise LogError(f"{path}: empty file")
    by_ext = EXTENSIONS.get(path.suffix.lower())
    if head.startswith(ULOG_MAGIC):
        found = "ulog"
    elif head.startswith(DF_MAGIC):
        found = "dataflash"
    elif looks_like_tlog(head):
        found = "tlog"
    elif _is_text(head):
        found = "csv"
    elif by_ext is not None:
        return by_ext, None  # damaged header: let the format's reader say what is wrong
    else:
        raise LogError(f"{path}: unknown log format (not ULog, DataFlash, tlog or CSV text; "
                       f"first bytes {head[:8].hex(' ')})")
    warning = None
    if by_ext is not None and by_ext != found:
        warning = (f"{path}: the extension {path.suffix!r} says {by_ext} but the content is "
                   f"{found}; read as {found}")
    return found, warning


def _is_text(head: bytes) -> bool:
    """True if ``head`` is (the start of) UTF-8 text: at least 95 % printable characters.

    A multi-byte character cut at the end of ``head`` does not count against it; a byte
    that is not UTF-8 does (it decodes to U+FFFD).
    """
    text = head.decode("utf-8", errors="replace")
    tail = len(text) - len(text.rstrip("\ufffd"))
    if 0 < tail <= 3 and len(head) >= 4:  # perhaps a character cut by the read size
        text = text.rstrip("\ufffd")
    printable = sum((ch.isprintable() and ch != "\ufffd") or ch in "\r\n\t" for ch in text)
    return bool(text) and printable >= 0.95 * len(text)


def read_raw(path: str | Path, format: str | None = None,
             columns: Mapping[str, Any] | None = None, tlog_engine: str = "fast",
             limits: ReadLimits | None = None) -> RawLog:
    """The reader's streams before resampling (format auto-detected unless given).

    Any failure of a reader on the file's content is a :class:`LogError` naming the file,
    within the size and time bounds of ``limits`` (see :mod:`airspeed_fdi.logs.bounds`).
    """
    limits = limits or DEFAULT_LIMITS
    warning = None
    if format is None:
        format, warning = detect_format(path)
    elif format not in FORMATS:
        raise ValueError(f"format: {format!r} is not one of {', '.join(FORMATS)}")
    if tlog_engine not in ("fast", "pymavlink"):
        raise ValueError(f"tlog_engine: {tlog_engine!r} is not 'fast' or 'pymavlink'")
    try:
        if format == "ulog":
            from airspeed_fdi.logs.ulog import read_ulog
            raw = read_ulog(path, limits)
        elif format == "dataflash":
            from airspeed_fdi.logs.dataflash import read_dataflash
            raw = read_dataflash(path, limits)
        elif format == "tlog":
            from airspeed_fdi.logs.tlog import read_tlog
            raw = read_tlog(path, engine=tlog_engine, limits=limits)
        else:
            from airspeed_fdi.logs.csvlog import read_csv
            raw = read_csv(path, columns, limits)
    except LogError:
        raise
    except Exception as exc:  # anything else a parser raises on hostile content
        raise LogError(f"{path}: cannot read as {format}: {type(exc).__name__}: "
                       f"{exc}") from exc
    if warning:
        raw.warnings.insert(0, warning)
    return raw


def read_log(path: str | Path, *, format: str | None = None, rate_hz: float = DEFAULT_RATE_HZ,
             columns: Mapping[str, Any] | None = None,
             hold_limits: Mapping[str, float] | None = None,
             nprop_fallback: bool = True, config: Any = None,
             fit_window: tuple[float, float] | None = None,
             tlog_engine: str = "fast", limits: ReadLimits | None = None) -> LogTelemetry:
    """Read a flight log into a uniform telemetry table (names of ``TELEMETRY_NAMES``).

    Args:
        path: a PX4 ULog, ArduPilot DataFlash ``.bin``, MAVLink ``.tlog`` or CSV file.
        format: ``"ulog"``, ``"dataflash"``, ``"tlog"`` or ``"csv"``; detected if None.
        rate_hz: rate of the table [Hz] (causal zero-order hold).
        columns: CSV column mapping (see :mod:`airspeed_fdi.logs.csvlog`).
        hold_limits: per-signal hold limits [s] overriding ``table.HOLD_LIMIT_S``.
        nprop_fallback: derive n_prop from throttle when the log has no propeller speed.
        config: the :class:`DiagnoserConfig` whose airframe the fallback uses (default one
            if None).
        fit_window: (start, stop) [s] of the fault-free stretch for the fallback fit
            (default: the first third of the log, at most 600 s).
        tlog_engine: ``"fast"`` or ``"pymavlink"``.
        limits: file size, time and re-read bounds of the read (default
            :data:`airspeed_fdi.logs.bounds.DEFAULT_LIMITS`).

    Raises :class:`LogError` (a ValueError naming the file and the place in it) when the
    file cannot be used; ``exc.partial`` then holds whatever could be read.
    """
    raw = read_raw(path, format=format, columns=columns, tlog_engine=tlog_engine,
                   limits=limits)
    table = build_table(raw, path, rate_hz=rate_hz, hold_limits=dict(hold_limits or {}))
    if nprop_fallback and table.report.signals["n_prop"].source is None:
        apply_nprop_fallback(table, config, fit_window)
    return table


def apply_nprop_fallback(table: LogTelemetry, config: Any = None,
                         fit_window: tuple[float, float] | None = None) -> None:
    """Fill ``n_prop`` from the throttle map (in place), or warn why it cannot be."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.logs.nprop_fallback import default_window, fit_throttle_map

    tel, report = table.telemetry, table.report
    info = report.signals["n_prop"]
    if not np.isfinite(tel["throttle"]).any():
        report.warnings.append("no propeller speed and no throttle in the log: n_prop is "
                               "missing, so R2 (thrust observer) cannot run")
        return
    window = fit_window or default_window(tel["time"])
    try:
        fmap = fit_throttle_map(tel, config or DiagnoserConfig(), window)
    except ValueError as exc:
        report.warnings.append(str(exc))
        return
    tel["n_prop"] = fmap(tel["throttle"])
    report.nprop_fallback = fmap.describe()
    thr = report.signals["throttle"]
    info.source = f"throttle map ({thr.source})"
    info.n_samples, info.rate_hz, info.hold_limit_s = thr.n_samples, thr.rate_hz, \
        thr.hold_limit_s
    info.note = "fallback: no propeller speed in the log"
    report.warnings.append(f"no propeller speed in the log: n_prop derived from throttle, "
                           f"{fmap.describe()['model']}, fitted on {window[0]:.0f}-"
                           f"{window[1]:.0f} s taken as fault free")
