"""MAVLink telemetry log (``.tlog``) reader, on ``pymavlink`` (what a ground station records).

Each message follows a big-endian uint64 wall-clock timestamp [us].  Two engines give the
same streams: ``"fast"`` (default) walks the framing itself, checks each wanted message's
CRC (with pymavlink's CRC-16/MCRF4XX and the dialect's ``crc_extra``) and decodes all
messages of a type at once with numpy from the pymavlink message definition (wire order,
MAVLink 2 zero-truncation undone); ``"pymavlink"`` decodes message by message with
``mavutil.mavlogfile`` (about ten times slower: ~35 us per message, 9 s for a 1 h tlog).
Bytes that fail the framing or CRC are counted and reported with their byte offset.  Time
is the recorder's timestamp; one more than a day away from the previous good one is taken
as corrupt; a value that does not increase is dropped by the table builder.

| signal | message.field (in order of preference) |
|---|---|
| v_pitot | ``VFR_HUD.airspeed`` |
| v_gps, psi_gps | ``GPS_RAW_INT.vel`` [cm/s], ``.cog`` [cdeg]; else ``GLOBAL_POSITION_INT`` |
| gps_valid | ``GPS_RAW_INT.fix_type >= 3`` |
| theta | ``ATTITUDE.pitch`` [rad] |
| n_prop | ``RPM.rpm1``, ``ESC_TELEMETRY_1_TO_4.rpm[0]`` [rpm] |
| throttle | ``VFR_HUD.throttle`` [%], ``SERVO_OUTPUT_RAW.servo3_raw`` [PWM] |
| h_p | ISA altitude of ``SCALED_PRESSURE.press_abs`` [hPa], else ``VFR_HUD.alt`` (AMSL) |
| alpha | ``AOA_SSA.AOA`` [deg] |

The table is :data:`SIGNAL_SOURCES`; the live monitor (:mod:`airspeed_fdi.monitor.live`)
maps messages to signals with the same entries, one message at a time.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import struct
from collections import defaultdict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.logs.bounds import (
    DEFAULT_LIMITS,
    BudgetExceeded,
    Deadline,
    ReadLimits,
    check_size,
)
from airspeed_fdi.logs.table import LogError, RawLog, Stream
from airspeed_fdi.logs.units import pressure_altitude

DEG = math.pi / 180.0
UINT16_MAX = 65535

#: message -> fields kept
FIELDS: dict[str, tuple[str, ...]] = {
    "VFR_HUD": ("airspeed", "throttle", "alt"),
    "GPS_RAW_INT": ("vel", "cog", "fix_type"),
    "GLOBAL_POSITION_INT": ("vx", "vy"),
    "ATTITUDE": ("pitch",),
    "RPM": ("rpm1",),
    "ESC_TELEMETRY_1_TO_4": ("rpm",),
    "SERVO_OUTPUT_RAW": ("servo3_raw",),
    "SCALED_PRESSURE": ("press_abs",),
    "AOA_SSA": ("AOA",),
    "SYS_STATUS": ("onboard_control_sensors_present",),
}
#: MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE: the autopilot has an airspeed sensor
SENSOR_DIFFERENTIAL_PRESSURE = 0x20


def _cm_s(vel):
    return np.where(vel == UINT16_MAX, np.nan, vel * 0.01)


def _cdeg(cog):
    return np.where(cog == UINT16_MAX, np.nan, cog * 0.01 * DEG)


@dataclass(frozen=True)
class SignalSource:
    """One telemetry signal from one MAVLink message: ``convert`` maps the values of
    ``fields`` (numpy arrays of a whole log, or one message's numbers) to the signal in SI
    units.  The offline reader (:func:`read_tlog`) and the live monitor use the same table."""

    message: str
    fields: tuple[str, ...]
    convert: Callable[..., Any]
    source: str  #: what the table's report names as the origin
    note: str = ""

    def value(self, columns: Mapping[str, Any]) -> Any:
        """The signal from ``columns`` (field name -> array or number)."""
        return self.convert(*(columns[f] for f in self.fields))

    def value_of(self, msg: Any) -> float:
        """The signal from one decoded pymavlink message."""
        return float(self.convert(*(field_value(msg, f) for f in self.fields)))


#: signal -> where it comes from, in order of preference (the table in the module docstring)
SIGNAL_SOURCES: dict[str, tuple[SignalSource, ...]] = {
    "v_pitot": (SignalSource("VFR_HUD", ("airspeed",), lambda v: v, "VFR_HUD.airspeed"),),
    "v_gps": (
        SignalSource("GPS_RAW_INT", ("vel",), _cm_s, "GPS_RAW_INT.vel"),
        SignalSource("GLOBAL_POSITION_INT", ("vx", "vy"),
                     lambda vx, vy: np.hypot(vx, vy) * 0.01, "GLOBAL_POSITION_INT.vx,vy",
                     "fused velocity, not raw GPS")),
    "psi_gps": (
        SignalSource("GPS_RAW_INT", ("cog",), _cdeg, "GPS_RAW_INT.cog"),
        SignalSource("GLOBAL_POSITION_INT", ("vx", "vy"), lambda vx, vy: np.arctan2(vy, vx),
                     "GLOBAL_POSITION_INT.vx,vy")),
    "gps_valid": (SignalSource("GPS_RAW_INT", ("fix_type",),
                               lambda fix: (np.asarray(fix) >= 3).astype(float),
                               "GPS_RAW_INT.fix_type>=3"),),
    "theta": (SignalSource("ATTITUDE", ("pitch",), lambda p: p, "ATTITUDE.pitch"),),
    "n_prop": (
        SignalSource("RPM", ("rpm1",), lambda r: r / 60.0, "RPM.rpm1"),
        SignalSource("ESC_TELEMETRY_1_TO_4", ("rpm",), lambda r: r / 60.0,
                     "ESC_TELEMETRY_1_TO_4.rpm[0]")),
    "throttle": (
        SignalSource("VFR_HUD", ("throttle",), lambda d: d * 0.01, "VFR_HUD.throttle"),
        SignalSource("SERVO_OUTPUT_RAW", ("servo3_raw",), lambda pwm: (pwm - 1000.0) * 1e-3,
                     "SERVO_OUTPUT_RAW.servo3_raw", "PWM 1000-2000 us")),
    "h_p": (
        SignalSource("SCALED_PRESSURE", ("press_abs",),
                     lambda hpa: pressure_altitude(hpa * 100.0), "SCALED_PRESSURE.press_abs",
                     "ISA pressure altitude"),
        SignalSource("VFR_HUD", ("alt",), lambda h: h, "VFR_HUD.alt",
                     "altitude AMSL, not pressure")),
    "alpha": (SignalSource("AOA_SSA", ("AOA",), lambda a: a * DEG, "AOA_SSA.AOA"),),
}


def field_value(msg: Any, name: str) -> Any:
    """A field of a decoded pymavlink message; an array field gives its first element."""
    value = getattr(msg, name)
    return value[0] if isinstance(value, list) else value


def looks_like_tlog(head: bytes) -> bool:
    """True if ``head`` starts with a timestamp then a MAVLink 1/2 start byte."""
    return len(head) >= 9 and head[8] in (0xFE, 0xFD)


MAX_CLOCK_JUMP_US = 86_400_000_000  #: timestamps further than a day from the last are bad


def _dialect():
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


def _crc_function():
    from pymavlink.generator import mavcrc

    fast = getattr(mavcrc, "mcrf4xx", None)
    if fast is not None:
        return lambda buf: fast(buf, 0xFFFF)
    return lambda buf: mavcrc.x25crc(buf).crc


_NP = {"b": "i1", "B": "u1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4", "q": "<i8",
       "Q": "<u8", "f": "<f4", "d": "<f8", "c": "S1"}


def _record_dtype(cls) -> np.dtype:
    """numpy record type of a pymavlink message class's payload (wire order)."""
    codes = re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format.lstrip("<"))
    fields: list[tuple] = []
    for name, (count, code) in zip(cls.ordered_fieldnames, codes, strict=True):
        if code == "s":
            fields.append((name, f"S{count or 1}"))
        elif count:
            fields.append((name, _NP[code], (int(count),)))
        else:
            fields.append((name, _NP[code]))
    return np.dtype(fields)


ScanResult = tuple[dict[int, tuple[list[int], list[bytes]]], dict[int, int], int, int, int]


def scan_tlog(data: bytes, wanted: dict[int, tuple[str, int, int]],
              deadline: Deadline | None = None) -> ScanResult:
    """Walk a tlog's framing: for each wanted message id (-> name, crc_extra, payload
    length) the timestamps [us] and zero-padded payloads of the messages whose CRC checks.

    Returns ``(found, counts, n_bad, first_bad_byte, end_byte)``: counts of good messages
    by id, and ``end_byte`` where the last whole message ended.  Each byte is looked at a
    bounded number of times (the next start bytes are remembered), so the walk is linear
    in the file size; ``deadline`` is checked at every corrupt chunk.
    """
    crc = _crc_function()
    n = len(data)
    found: dict[int, tuple[list[int], list[bytes]]] = {k: ([], []) for k in wanted}
    counts: dict[int, int] = defaultdict(int)
    n_bad, first_bad, last_t = 0, None, None
    pos = end = 0
    # next position of each start byte after pos + 8 (None: not looked for, -1: none left)
    next_start: dict[int, int | None] = {0xFD: None, 0xFE: None}
    ts_unpack = struct.Struct(">Q").unpack_from
    while pos + 9 <= n:
        stx = data[pos + 8]
        if stx == 0xFD and pos + 18 <= n:
            plen, flags = data[pos + 9], data[pos + 10]
            msgid = data[pos + 15] | (data[pos + 16] << 8) | (data[pos + 17] << 16)
            head, total = 10, 12 + plen + (13 if flags & 1 else 0)
        elif stx == 0xFE and pos + 14 <= n:
            plen, msgid = data[pos + 9], data[pos + 13]
            head, total = 6, 8 + plen
        elif stx in (0xFD, 0xFE):
            break  # header cut off at the end of the file
        else:
            total = 0
        good = total > 0 and pos + 8 + total <= n
        if total > 0 and not good:
            break  # message cut off at the end of the file
        t_us = ts_unpack(data, pos)[0] if good else 0
        if good and last_t is not None and abs(t_us - last_t) > MAX_CLOCK_JUMP_US:
            good = False
        if good and msgid in wanted:
            name, extra, length = wanted[msgid]
            start = pos + 9
            body_end = pos + 8 + head + plen
            stored = data[body_end] | (data[body_end + 1] << 8)
            if crc(data[start:body_end] + bytes([extra])) != stored:
                good = False
            else:
                payload = data[pos + 8 + head:body_end]
                ts, bodies = found[msgid]
                ts.append(t_us)
                bodies.append(payload.ljust(length, b"\0")[:length])
        if not good:
            n_bad += 1
            first_bad = pos if first_bad is None else first_bad
            if deadline is not None:
                deadline.check()
            for byte, at in next_start.items():
                if at is None or 0 <= at < pos + 9:
                    next_start[byte] = data.find(bytes([byte]), pos + 9)
            nxt = [p for p in next_start.values() if p is not None and p >= 0]
            if not nxt:
                break
            pos = min(nxt) - 8
            continue
        counts[msgid] += 1
        last_t = t_us
        pos += 8 + total
        end = pos
    return found, dict(counts), n_bad, first_bad if first_bad is not None else -1, end


def _collect_fast(path: Path, raw: RawLog, deadline: Deadline
                  ) -> dict[str, dict[str, np.ndarray]]:
    mav = _dialect()
    wanted, classes = {}, {}
    for name in FIELDS:
        msgid = getattr(mav, f"MAVLINK_MSG_ID_{name}")
        cls = mav.mavlink_map[msgid]
        wanted[msgid] = (name, cls.crc_extra, cls.unpacker.size)
        classes[msgid] = cls
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    found, counts, n_bad, first_bad, end = scan_tlog(data, wanted, deadline)
    for msgid, count in counts.items():
        cls = mav.mavlink_map.get(msgid)
        raw.topics[cls.msgname if cls is not None else f"MSG_ID_{msgid}"] = count
    _warn_damage(raw, path, n_bad, first_bad, end, len(data))
    cols: dict[str, dict[str, np.ndarray]] = {}
    for msgid, (ts, bodies) in found.items():
        if not ts:
            continue
        cls = classes[msgid]
        rec = np.frombuffer(b"".join(bodies), dtype=_record_dtype(cls))
        name = wanted[msgid][0]
        d = {"t": np.asarray(ts, dtype=float) * 1e-6}
        for f in FIELDS[name]:
            x = rec[f]
            d[f] = (x[:, 0] if x.ndim > 1 else x).astype(float)
        cols[name] = d
    return cols


def _warn_damage(raw: RawLog, path: Path, n_bad: int, first_bad: int | None, end: int,
                 size: int) -> None:
    if n_bad:
        raw.warnings.append(f"{path}: {n_bad} corrupt chunk(s) (bad CRC or framing) skipped, "
                            f"first at byte {first_bad}")
    if end < size:
        raw.warnings.append(f"{path}: file ends inside a message at byte {end} "
                            f"(truncated): the last {size - end} byte(s) were not read")


def _collect(path: Path, raw: RawLog, deadline: Deadline
             ) -> dict[str, dict[str, list[float]]]:
    from pymavlink import mavutil

    cols: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    counts: dict[str, int] = defaultdict(int)
    n_bad, first_bad = 0, None
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            conn = mavutil.mavlogfile(str(path), robust_parsing=True)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    wanted = set(FIELDS)
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            while True:
                deadline.check()
                pos = conn.f.tell()
                try:
                    m = conn.recv_msg()
                except Exception as exc:  # pymavlink raises various errors on garbage
                    n_bad += 1
                    first_bad = pos if first_bad is None else first_bad
                    raw.warnings.append(f"{path}: pymavlink stopped at byte {pos}: {exc}")
                    break
                if m is None:
                    break
                mtype = m.get_type()
                counts[mtype] += 1
                if mtype == "BAD_DATA":
                    n_bad += 1
                    first_bad = pos if first_bad is None else first_bad
                    continue
                if mtype not in wanted:
                    continue
                c = cols[mtype]
                c["t"].append(m._timestamp)
                for name in FIELDS[mtype]:
                    c[name].append(field_value(m, name))
            end = conn.f.tell()
    finally:
        conn.close()
    raw.topics.update(counts)
    _warn_damage(raw, path, n_bad, first_bad, end, path.stat().st_size)
    return cols


def read_tlog(path: str | Path, engine: str = "fast",
              limits: ReadLimits = DEFAULT_LIMITS) -> RawLog:
    """Read a MAVLink telemetry log into streams (SI units); ``engine`` "fast" or
    "pymavlink" (see the module docstring); LogError past ``limits``."""
    path = Path(path)
    raw = RawLog(format="tlog")
    if engine not in ("fast", "pymavlink"):
        raise ValueError(f"engine: {engine!r} is not 'fast' or 'pymavlink'")
    check_size(path, limits)
    deadline = Deadline(limits)
    try:
        if engine == "fast":
            cols = _collect_fast(path, raw, deadline)
        else:
            cols = {k: {f: np.asarray(v, dtype=float) for f, v in c.items()}
                    for k, c in _collect(path, raw, deadline).items()}
    except BudgetExceeded as exc:
        raise LogError(f"{path}: cannot read tlog: {exc}") from None
    s = raw.streams
    for signal, sources in SIGNAL_SOURCES.items():
        src = next((src for src in sources if src.message in cols), None)
        if src is not None:
            d = cols[src.message]
            s[signal] = Stream(d["t"], src.value(d), src.source, src.note)
    status = cols.get("SYS_STATUS")
    if "VFR_HUD" in cols and status is not None and not np.any(
            status["onboard_control_sensors_present"].astype(np.int64)
            & SENSOR_DIFFERENTIAL_PRESSURE):
        raw.warnings.append(f"{path}: SYS_STATUS reports no airspeed sensor: VFR_HUD.airspeed "
                            "is then the autopilot's estimate, not a pitot reading")
    if not raw.topics or set(raw.topics) <= {"BAD_DATA"}:
        raise LogError(f"{path}: no MAVLink message could be decoded (not a tlog?)")
    return raw
