"""PX4 ULog (``.ulg``) reader, on ``pyulog``.

Signal <- first topic/field found (instance 0; timestamps in us since boot):

| signal | topics (in order of preference) |
|---|---|
| v_pitot | ``airspeed.true_airspeed_m_s`` (the sensor), ``airspeed_validated.true_airspeed_m_s`` |
| v_gps, psi_gps | ``vehicle_gps_position`` / ``sensor_gps``: ``vel_m_s``, ``cog_rad`` |
| gps_valid | the same topic: ``fix_type >= 3`` |
| theta | ``vehicle_attitude.q[0..3]`` -> pitch = asin(2 (w y - z x)) |
| n_prop | ``rpm.rpm_estimate`` / ``rpm.indicated_frequency_rpm``, ``esc_status.esc[0].esc_rpm`` |
| throttle | ``actuator_motors.control[0]``, ``actuator_controls_0.control[3]``, |
| | ``vehicle_thrust_setpoint.xyz[0]``, ``actuator_outputs.output[2]`` (PWM) |
| h_p | ``vehicle_air_data.baro_alt_meter`` (or ISA altitude of ``baro_pressure_pa``) |
| alpha | ``airflow_aoa.aoa_rad`` |

The raw ``airspeed`` topic is preferred: ``airspeed_validated`` may already be a synthetic
(GPS - wind) value when PX4 has itself rejected the sensor, which would hide the fault.
pyulog stops at a cut-off message and resynchronises after corrupt bytes; this reader
walks the message framing itself to say where (byte offset) the file is cut or corrupt.
"""

from __future__ import annotations

import contextlib
import io
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np

from airspeed_fdi.logs.bounds import (
    DEFAULT_LIMITS,
    BoundedStream,
    BudgetExceeded,
    ReadLimits,
    check_size,
)
from airspeed_fdi.logs.table import LogError, RawLog, Stream
from airspeed_fdi.logs.units import pitch_from_quaternion, pressure_altitude

ULOG_MAGIC = b"ULog\x01\x12\x35"
_KNOWN_TYPES = frozenset(b"FDIMPQARSOLCB")

Getter = Callable[[dict[str, np.ndarray]], np.ndarray | None]


def _field(name: str, scale: float = 1.0) -> Getter:
    def get(d: dict[str, np.ndarray]) -> np.ndarray | None:
        return d[name].astype(float) * scale if name in d else None
    get.__doc__ = name
    return get


def _gps_speed(d: dict[str, np.ndarray]) -> np.ndarray | None:
    if "vel_m_s" in d:
        return d["vel_m_s"].astype(float)
    if "vel_n_m_s" in d and "vel_e_m_s" in d:
        return np.hypot(d["vel_n_m_s"].astype(float), d["vel_e_m_s"].astype(float))
    return None


def _gps_course(d: dict[str, np.ndarray]) -> np.ndarray | None:
    if "cog_rad" in d:
        return d["cog_rad"].astype(float)
    if "vel_n_m_s" in d and "vel_e_m_s" in d:
        return np.arctan2(d["vel_e_m_s"].astype(float), d["vel_n_m_s"].astype(float))
    return None


def _fix_ok(d: dict[str, np.ndarray]) -> np.ndarray | None:
    return (d["fix_type"] >= 3).astype(float) if "fix_type" in d else None


def _pitch(d: dict[str, np.ndarray]) -> np.ndarray | None:
    if not all(f"q[{i}]" in d for i in range(4)):
        return None
    return pitch_from_quaternion(*(d[f"q[{i}]"].astype(float) for i in range(4)))


def _pwm(name: str) -> Getter:
    def get(d: dict[str, np.ndarray]) -> np.ndarray | None:
        return (d[name].astype(float) - 1000.0) / 1000.0 if name in d else None
    return get


def _baro_alt(d: dict[str, np.ndarray]) -> np.ndarray | None:
    if "baro_alt_meter" in d:
        return d["baro_alt_meter"].astype(float)
    if "baro_pressure_pa" in d:
        return pressure_altitude(d["baro_pressure_pa"])
    return None


#: signal -> [(topic, field description, getter, note)] in order of preference
SOURCES: dict[str, list[tuple[str, str, Getter, str]]] = {
    "v_pitot": [
        ("airspeed", "true_airspeed_m_s", _field("true_airspeed_m_s"), ""),
        ("airspeed", "indicated_airspeed_m_s", _field("indicated_airspeed_m_s"),
         "indicated airspeed (no TAS logged)"),
        ("airspeed_validated", "true_airspeed_m_s", _field("true_airspeed_m_s"),
         "validated TAS: may be synthetic when PX4 rejected the sensor"),
    ],
    "v_gps": [(t, "vel_m_s", _gps_speed, "") for t in ("vehicle_gps_position", "sensor_gps")],
    "psi_gps": [(t, "cog_rad", _gps_course, "") for t in ("vehicle_gps_position",
                                                          "sensor_gps")],
    "gps_valid": [(t, "fix_type>=3", _fix_ok, "") for t in ("vehicle_gps_position",
                                                            "sensor_gps")],
    "theta": [("vehicle_attitude", "q -> pitch", _pitch, "")],
    "n_prop": [
        ("rpm", "rpm_estimate", _field("rpm_estimate", 1 / 60), ""),
        ("rpm", "indicated_frequency_rpm", _field("indicated_frequency_rpm", 1 / 60), ""),
        ("esc_status", "esc[0].esc_rpm", _field("esc[0].esc_rpm", 1 / 60), ""),
    ],
    "throttle": [
        ("actuator_motors", "control[0]", _field("control[0]"), ""),
        ("actuator_controls_0", "control[3]", _field("control[3]"), ""),
        ("vehicle_thrust_setpoint", "xyz[0]", _field("xyz[0]"), ""),
        ("actuator_outputs", "output[2]", _pwm("output[2]"), "PWM 1000-2000 us"),
    ],
    "h_p": [("vehicle_air_data", "baro_alt_meter", _baro_alt, "")],
    "alpha": [("airflow_aoa", "aoa_rad", _field("aoa_rad"), "")],
}
TOPICS = sorted({src[0] for sources in SOURCES.values() for src in sources})


def scan_framing(data: bytes) -> tuple[int, str | None]:
    """Walk the ULog message framing; returns (bytes of whole messages, problem or None).

    The problem names the byte offset where the file is cut mid-message or where a header
    holds an unknown message type (corruption).
    """
    n = len(data)
    pos = 16
    unpack = struct.Struct("<HB").unpack_from
    while pos + 3 <= n:
        size, mtype = unpack(data, pos)
        if mtype not in _KNOWN_TYPES or size == 0:
            return pos, (f"corrupt data at byte {pos} (message type 0x{mtype:02x}, size "
                         f"{size}); pyulog skipped to the next sync point")
        if pos + 3 + size > n:
            return pos, (f"file ends inside a message at byte {pos} (needs {size + 3} bytes, "
                         f"{n - pos} left): truncated")
        pos += 3 + size
    if pos != n:
        return pos, f"file ends inside a message header at byte {pos}: truncated"
    return pos, None


def _first_problem(problem: str | None) -> str:
    """The framing problem as the start of an error message ("" if none)."""
    return f"{problem.split(';')[0]}; " if problem else ""


def read_ulog(path: str | Path, limits: ReadLimits = DEFAULT_LIMITS) -> RawLog:
    """Read a PX4 ULog into streams (SI units); LogError if it is not a readable ULog.

    pyulog reads through a :class:`BoundedStream`, so a hostile file ends in a LogError
    within ``limits`` instead of a hang (see :mod:`airspeed_fdi.logs.bounds`).
    """
    from pyulog import ULog

    path = Path(path)
    check_size(path, limits)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if len(data) < 16 or data[:7] != ULOG_MAGIC:
        raise LogError(f"{path}: not a ULog file (bad or missing header at byte 0)")
    raw = RawLog(format="ulog")
    _, problem = scan_framing(data)
    if problem:
        raw.warnings.append(f"{path}: {problem}")
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter):
            ulog = ULog(BoundedStream(data, limits), message_name_filter_list=TOPICS)
    except BudgetExceeded as exc:
        raise LogError(f"{path}: cannot parse ULog: {_first_problem(problem)}pyulog "
                       f"{exc}") from None
    except Exception as exc:  # pyulog raises many kinds of errors on hostile bytes
        raise LogError(f"{path}: cannot parse ULog: {_first_problem(problem)}"
                       f"{type(exc).__name__}: {exc}") from None
    text = " ".join(chatter.getvalue().split())
    if ulog.file_corruption and not problem:
        raw.warnings.append(f"{path}: pyulog reports corrupt data ({text or 'no detail'})")
    datasets = {}
    for d in ulog.data_list:
        raw.topics[f"{d.name}[{d.multi_id}]"] = len(d.data["timestamp"])
        if d.multi_id == 0 or d.name not in datasets:
            datasets[d.name] = d.data
    for signal, sources in SOURCES.items():
        for topic, what, getter, note in sources:
            d = datasets.get(topic)
            if d is None or "timestamp" not in d:
                continue
            x = getter(d)
            if x is None:
                continue
            t = d["timestamp"].astype(float) * 1e-6
            raw.streams[signal] = Stream(t, x, f"{topic}.{what}", note)
            break
    return raw
