"""Write a telemetry table as a minimal, valid PX4 ULog, ArduPilot DataFlash or MAVLink tlog.

For the readers' tests and the benchmark: each writer logs every signal on the topic the
matching reader looks at, at its own rate (``rates``, Hz; default 10), in the units and
encodings of the real format (centi-degrees, cm/s, PWM, rpm, Pa), so a round trip through
writer and reader exercises the conversions.  ULog bytes follow the ULog file format
specification (header, flag bits, formats, subscriptions, data); DataFlash records are FMT
definitions then data records, as ``pymavlink.DFReader`` parses them; tlogs are pymavlink-
packed MAVLink 2 messages, each after a big-endian uint64 timestamp in microseconds.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from airspeed_fdi.atmosphere import isa_pressure

BOOT_US = 5_000_000  #: log-clock time of the table's time 0 in the ULog/DataFlash [us]
EPOCH_US = 1_700_000_000_000_000  #: tlog wall-clock time of the table's time 0 [us]


def _subsample(time: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of the rows logged at ``rate_hz`` (the first row, then every 1/rate s)."""
    step = max(1, int(round(1.0 / (rate_hz * float(np.median(np.diff(time)))))))
    return np.arange(0, len(time), step)


def _rows(tel: Mapping[str, np.ndarray], rates: Mapping[str, float] | None,
          topic: str) -> np.ndarray:
    rate = (rates or {}).get(topic, 10.0)
    return _subsample(np.asarray(tel["time"], dtype=float), rate)


def _pitch_quaternion(theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of yaw psi then pitch theta (zero roll)."""
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    return np.stack([cy * cp, -sy * sp, cy * sp, sy * cp], axis=1)


# ---------------------------------------------------------------------------- ULog
_ULOG_TYPES = {"uint64_t": "Q", "float": "f", "uint8_t": "B", "int32_t": "i", "double": "d"}


def _ulog_msg(mtype: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(mtype)) + payload


def write_ulog(path: str | Path, tel: Mapping[str, np.ndarray],
               rates: Mapping[str, float] | None = None) -> Path:
    """A PX4 ULog with airspeed, vehicle_gps_position, vehicle_attitude, rpm,
    actuator_controls_0, vehicle_air_data, airflow_aoa from ``tel`` (a topic whose signal
    is not in ``tel`` is left out)."""
    time = np.asarray(tel["time"], dtype=float)
    ts = (BOOT_US + np.round(time * 1e6)).astype(np.int64)
    topics: dict[str, list[tuple[str, str]]] = {
        "airspeed": [("uint64_t", "timestamp"), ("float", "indicated_airspeed_m_s"),
                     ("float", "true_airspeed_m_s")],
        "vehicle_gps_position": [("uint64_t", "timestamp"), ("float", "vel_m_s"),
                                 ("float", "cog_rad"), ("uint8_t", "fix_type"),
                                 ("uint8_t[3]", "_padding0")],
        "vehicle_attitude": [("uint64_t", "timestamp"), ("float[4]", "q")],
        "rpm": [("uint64_t", "timestamp"), ("float", "indicated_frequency_rpm"),
                ("float", "estimated_accurancy_rpm")],
        "actuator_controls_0": [("uint64_t", "timestamp"), ("float[8]", "control")],
        "vehicle_air_data": [("uint64_t", "timestamp"), ("float", "baro_alt_meter"),
                             ("float", "baro_pressure_pa")],
        "airflow_aoa": [("uint64_t", "timestamp"), ("float", "aoa_rad")],
    }
    needs = {"airspeed": "v_pitot", "rpm": "n_prop", "airflow_aoa": "alpha",
             "vehicle_gps_position": "v_gps", "actuator_controls_0": "throttle",
             "vehicle_air_data": "h_p", "vehicle_attitude": "theta"}
    topics = {k: v for k, v in topics.items() if needs[k] in tel}
    q = _pitch_quaternion(np.asarray(tel["theta"], float), np.asarray(tel["psi_gps"], float))

    def payload(topic: str, k: int) -> tuple:
        if topic == "airspeed":
            return (ts[k], tel["v_pitot"][k] * 0.98, tel["v_pitot"][k])
        if topic == "vehicle_gps_position":
            return (ts[k], tel["v_gps"][k], tel["psi_gps"][k],
                    3 if tel["gps_valid"][k] else 0)
        if topic == "vehicle_attitude":
            return (ts[k], *q[k])
        if topic == "rpm":
            return (ts[k], tel["n_prop"][k] * 60.0, 1.0)
        if topic == "actuator_controls_0":
            return (ts[k], 0.0, 0.0, 0.0, tel["throttle"][k], 0.0, 0.0, 0.0, 0.0)
        if topic == "vehicle_air_data":
            return (ts[k], tel["h_p"][k], isa_pressure(float(tel["h_p"][k])))
        return (ts[k], tel["alpha"][k])

    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", int(ts[0])))
    out += _ulog_msg("B", bytes(16) + bytes(24))
    structs = {}
    for name, fields in topics.items():
        text = name + ":" + "".join(f"{t} {f};" for t, f in fields)
        out += _ulog_msg("F", text.encode())
        fmt = "<"
        for t, f in fields:
            if f.startswith("_padding"):  # trailing padding: in the format, not the data
                continue
            base, _, n = t.partition("[")
            fmt += (n.rstrip("]") if n else "") + _ULOG_TYPES[base]
        structs[name] = struct.Struct(fmt)
    key = b"char[6] sys_name"
    out += _ulog_msg("I", bytes([len(key)]) + key + b"PX4sim")
    records: list[tuple[int, int, bytes]] = []
    for msg_id, name in enumerate(topics):
        out += _ulog_msg("A", struct.pack("<BH", 0, msg_id) + name.encode())
        packer = structs[name]
        for k in _rows(tel, rates, name):
            body = struct.pack("<H", msg_id) + packer.pack(*payload(name, int(k)))
            records.append((int(ts[k]), msg_id, _ulog_msg("D", body)))
    records.sort(key=lambda r: (r[0], r[1]))
    out += b"".join(r[2] for r in records)
    path = Path(path)
    path.write_bytes(bytes(out))
    return path


# ---------------------------------------------------------------------------- DataFlash
_DF_HEAD = b"\xa3\x95"
_DF_STRUCT = {"Q": "Q", "B": "B", "I": "I", "H": "H", "f": "f", "c": "h", "C": "H",
              "e": "i", "L": "i", "h": "h", "i": "i", "n": "4s", "N": "16s", "Z": "64s"}


def _df_fmt(mtype: int, name: str, fmt: str, columns: str) -> bytes:
    length = 3 + struct.calcsize("<" + "".join(_DF_STRUCT[c] for c in fmt))
    return _DF_HEAD + bytes([0x80]) + struct.pack(
        "<BB4s16s64s", mtype, length, name.encode(), fmt.encode(), columns.encode())


def write_dataflash(path: str | Path, tel: Mapping[str, np.ndarray],
                    rates: Mapping[str, float] | None = None) -> Path:
    """An ArduPilot DataFlash ``.bin`` with ARSP, GPS, ATT, RPM, CTUN, RCOU, BARO (and AOA)."""
    time = np.asarray(tel["time"], dtype=float)
    us = (BOOT_US + np.round(time * 1e6)).astype(np.int64)
    # name -> (type id, format, columns); the scaled formats are ArduPilot's (c = cdeg etc.)
    msgs = {
        "ARSP": (150, "QffcffB", "TimeUS,Airspeed,DiffPress,Temp,RawPress,Offset,U"),
        "GPS": (151, "QBIHBcLLeffB", "TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,"
                                     "GCrs,U"),
        "ATT": (152, "QccccCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw"),
        "RPM": (153, "Qff", "TimeUS,rpm1,rpm2"),
        "CTUN": (154, "Qccccf", "TimeUS,NavRoll,Roll,NavPitch,Pitch,ThO"),
        "RCOU": (155, "QHHHH", "TimeUS,C1,C2,C3,C4"),
        "BARO": (156, "QffcfI", "TimeUS,Alt,Press,Temp,CRt,SMS"),
        "AOA": (157, "Qff", "TimeUS,AOA,SSA"),
    }
    needs = {"ARSP": "v_pitot", "GPS": "v_gps", "ATT": "theta", "RPM": "n_prop",
             "CTUN": "throttle", "RCOU": "throttle", "BARO": "h_p", "AOA": "alpha"}
    msgs = {k: v for k, v in msgs.items() if needs[k] in tel}
    deg = 180.0 / math.pi

    def values(name: str, k: int) -> tuple:
        if name == "ARSP":
            v = float(tel["v_pitot"][k])
            return (us[k], v, 0.5 * 1.225 * v * v, 2000, 0.5 * 1.225 * v * v, 0.0, 1)
        if name == "GPS":
            return (us[k], 3 if tel["gps_valid"][k] else 1, 0, 2300, 12, 90, 520000000,
                    45000000, 5000, float(tel["v_gps"][k]),
                    float(np.mod(tel["psi_gps"][k] * deg, 360.0)), 1)
        if name == "ATT":
            pitch = int(round(float(tel["theta"][k]) * deg * 100))
            return (us[k], 0, 0, pitch, pitch, 0, 0)
        if name == "RPM":
            return (us[k], float(tel["n_prop"][k]) * 60.0, 0.0)
        if name == "CTUN":
            return (us[k], 0, 0, 0, 0, float(tel["throttle"][k]) * 100.0)
        if name == "RCOU":
            return (us[k], 1500, 1500, int(round(1000 + 1000 * float(tel["throttle"][k]))),
                    1500)
        if name == "BARO":
            h = float(tel["h_p"][k])
            return (us[k], h, isa_pressure(h), 2000, 0.0, int(us[k] // 1000))
        return (us[k], float(tel["alpha"][k]) * deg, 0.0)

    out = bytearray(_df_fmt(0x80, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    packers = {}
    for name, (mtype, fmt, columns) in msgs.items():
        out += _df_fmt(mtype, name, fmt, columns)
        packers[name] = struct.Struct("<" + "".join(_DF_STRUCT[c] for c in fmt))
    records = []
    for name, (mtype, _, _) in msgs.items():
        head = _DF_HEAD + bytes([mtype])
        for k in _rows(tel, rates, name):
            records.append((int(us[k]), mtype, head + packers[name].pack(*values(name, int(k)))))
    records.sort(key=lambda r: (r[0], r[1]))
    out += b"".join(r[2] for r in records)
    path = Path(path)
    path.write_bytes(bytes(out))
    return path


# ---------------------------------------------------------------------------- tlog
def write_tlog(path: str | Path, tel: Mapping[str, np.ndarray],
               rates: Mapping[str, float] | None = None, mavlink_version: int = 2) -> Path:
    """A MAVLink 2 (or 1) telemetry log with HEARTBEAT, VFR_HUD, GPS_RAW_INT, ATTITUDE, RPM,
    SERVO_OUTPUT_RAW, SCALED_PRESSURE and AOA_SSA."""
    if mavlink_version == 2:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink
    elif mavlink_version == 1:
        from pymavlink.dialects.v10 import ardupilotmega as mavlink
    else:
        raise ValueError(f"mavlink_version: 1 or 2, got {mavlink_version!r}")

    time = np.asarray(tel["time"], dtype=float)
    us = (EPOCH_US + np.round(time * 1e6)).astype(np.int64)
    boot_ms = (np.round(time * 1e3) + 5000).astype(np.int64)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    deg = 180.0 / math.pi
    names = ["HEARTBEAT", "VFR_HUD", "GPS_RAW_INT", "ATTITUDE", "RPM", "SERVO_OUTPUT_RAW",
             "SCALED_PRESSURE", "AOA_SSA"]
    needs = {"VFR_HUD": "v_pitot", "GPS_RAW_INT": "v_gps", "ATTITUDE": "theta",
             "RPM": "n_prop", "SERVO_OUTPUT_RAW": "throttle", "SCALED_PRESSURE": "h_p",
             "AOA_SSA": "alpha"}
    names = [k for k in names if needs.get(k, "time") in tel
             and hasattr(mavlink, f"MAVLINK_MSG_ID_{k}")]  # MAVLink 1 has no AOA_SSA

    def message(name: str, k: int):
        f = {s: float(np.asarray(tel[s])[k]) for s in tel if s != "gps_valid"}
        if name == "HEARTBEAT":
            return mav.heartbeat_encode(1, 3, 0, 0, 4)
        if name == "VFR_HUD":
            return mav.vfr_hud_encode(f["v_pitot"], f["v_gps"], 0,
                                      int(round(100 * f["throttle"])), f["h_p"], 0.0)
        if name == "GPS_RAW_INT":
            cog = int(round(np.mod(f["psi_gps"] * deg, 360.0) * 100)) % 36000
            return mav.gps_raw_int_encode(int(us[k]), 3 if tel["gps_valid"][k] else 1,
                                          520000000, 45000000, 50000, 90, 100,
                                          int(round(f["v_gps"] * 100)), cog, 12)
        if name == "ATTITUDE":
            return mav.attitude_encode(int(boot_ms[k]), 0.0, f["theta"], f["psi_gps"],
                                       0.0, 0.0, 0.0)
        if name == "RPM":
            return mav.rpm_encode(f["n_prop"] * 60.0, 0.0)
        if name == "SERVO_OUTPUT_RAW":
            pwm = int(round(1000 + 1000 * f["throttle"]))
            return mav.servo_output_raw_encode(int(boot_ms[k]) * 1000 % 2**32, 0, 1500, 1500,
                                               pwm, 1500, 0, 0, 0, 0)
        if name == "SCALED_PRESSURE":
            return mav.scaled_pressure_encode(int(boot_ms[k]),
                                              isa_pressure(f["h_p"]) / 100.0, 0.0, 2000)
        return mav.aoa_ssa_encode(int(us[k]), f["alpha"] * deg, 0.0)

    records = []
    for order, name in enumerate(names):
        rate = 1.0 if name == "HEARTBEAT" else None
        rows = _subsample(time, rate) if rate else _rows(tel, rates, name)
        for k in rows:
            buf = message(name, int(k)).pack(mav)
            records.append((int(us[k]), order, struct.pack(">Q", int(us[k])) + buf))
    records.sort(key=lambda r: (r[0], r[1]))
    path = Path(path)
    path.write_bytes(b"".join(r[2] for r in records))
    return path
