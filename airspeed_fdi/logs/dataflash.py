"""ArduPilot DataFlash (``.bin``) reader: ``pymavlink.DFReader`` finds the records, numpy
decodes them.

pymavlink parses the FMT (and FMTU/UNIT/MULT) definitions and indexes every record's byte
offset; the wanted message types are then decoded in one vectorised pass each, with the
format's own scaling (``c`` = int16 * 0.01 etc., as pymavlink applies it).  Time is
``TimeUS`` (us since boot), or ``TimeMS`` in old logs.  Instance 0 of multi-instance
messages is used.

| signal | message.field (in order of preference) |
|---|---|
| v_pitot | ``ARSP.Airspeed``, ``ARSP2.Airspeed`` |
| v_gps, psi_gps, gps_valid | ``GPS.Spd``, ``GPS.GCrs`` [deg], ``GPS.Status >= 3`` |
| theta | ``ATT.Pitch`` [deg] |
| n_prop | ``RPM.rpm1`` / ``RPM.RPM`` [rpm], ``ESC.RPM`` |
| throttle | ``CTUN.ThO`` [%], ``RCOU.C3`` [PWM 1000-2000 us] |
| h_p | ISA altitude of ``BARO.Press`` [Pa], else ``BARO.Alt`` (relative to take-off) |
| alpha | ``AOA.AOA`` [deg] |
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from airspeed_fdi.logs.bounds import DEFAULT_LIMITS, Deadline, ReadLimits, check_size
from airspeed_fdi.logs.table import LogError, RawLog, Stream
from airspeed_fdi.logs.units import pressure_altitude

DF_MAGIC = b"\xa3\x95\x80"
DEG = math.pi / 180.0
_NP = {"Q": "<u8", "q": "<i8", "B": "u1", "b": "i1", "h": "<i2", "H": "<u2", "i": "<i4",
       "I": "<u4", "f": "<f4", "d": "<f8", "e": "<f2"}

#: signal -> [(message, field, scale, offset, note)]
SOURCES: dict[str, list[tuple[str, str, float, float, str]]] = {
    "v_pitot": [("ARSP", "Airspeed", 1.0, 0.0, ""), ("ARSP2", "Airspeed", 1.0, 0.0, "")],
    "v_gps": [("GPS", "Spd", 1.0, 0.0, "")],
    "psi_gps": [("GPS", "GCrs", DEG, 0.0, "")],
    "theta": [("ATT", "Pitch", DEG, 0.0, "")],
    "n_prop": [("RPM", "rpm1", 1 / 60, 0.0, ""), ("RPM", "RPM", 1 / 60, 0.0, ""),
               ("ESC", "RPM", 1 / 60, 0.0, "")],
    "throttle": [("CTUN", "ThO", 0.01, 0.0, ""),
                 ("RCOU", "C3", 1e-3, -1.0, "PWM 1000-2000 us")],
    "alpha": [("AOA", "AOA", DEG, 0.0, "")],
}


def _dtype(fmt) -> np.dtype:
    """numpy record type of one DataFlash format (pymavlink's DFFormat)."""
    names, types = [], []
    codes = re.findall(r"(\d*)([a-zA-Z])", fmt.msg_struct.lstrip("<"))
    for col, (count, code) in zip(fmt.columns, codes, strict=False):
        names.append(col)
        types.append(f"S{count}" if code == "s" else _NP[code])
    return np.dtype({"names": names, "formats": types})


@contextlib.contextmanager
def captured_output() -> Iterator[io.StringIO]:
    """Capture what is printed while inside, by Python *and* by C code (pymavlink's indexer
    writes to the stderr file descriptor); the text is in the yielded buffer afterwards."""
    text = io.StringIO()
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
                yield text
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            text.write(tmp.read().decode(errors="replace"))


class _CheckedFormats(dict):
    """pymavlink's table of message formats, refusing a format shorter than its 3-byte
    header (from a corrupt FMT record); the refused type ids are in ``refused``."""

    def __init__(self, formats: dict) -> None:
        super().__init__(formats)
        self.refused: list[int] = []

    def __setitem__(self, mtype: int, fmt) -> None:
        if getattr(fmt, "len", 0) < 3:
            self.refused.append(int(mtype))
            return
        super().__setitem__(mtype, fmt)


def _open(path: Path, deadline: Deadline):
    from pymavlink import DFReader

    class _Reader(DFReader.DFReader_binary):
        """DFReader without its clock search (a full pass when there is no GPS):
        this reader takes TimeUS as it is; FMT records of a length under 3 bytes are
        refused (pymavlink's pure-Python indexer would not advance past such a record)."""

        def init_clock(self) -> None:
            self.clock = None

        def init_arrays(self, progress_callback=None) -> None:
            self.formats = _CheckedFormats(self.formats)
            super().init_arrays(progress_callback=progress_callback)

        def init_arrays_fast(self, progress_callback=None) -> None:
            self.formats = _CheckedFormats(self.formats)
            super().init_arrays_fast(progress_callback=progress_callback)

    return _Reader(str(path), zero_time_base=True, progress_callback=deadline.progress)


class _Decoder:
    """Vectorised decoding of whole message types from an indexed DFReader."""

    def __init__(self, reader, warnings: list[str], path: Path) -> None:
        self.reader, self.warnings, self.path = reader, warnings, path
        self.buf = np.frombuffer(reader.data_map, dtype=np.uint8)
        self.cache: dict[str, dict[str, np.ndarray] | None] = {}

    def close(self) -> None:
        del self.buf
        self.reader.close()

    def get(self, name: str) -> dict[str, np.ndarray] | None:
        if name in self.cache:
            return self.cache[name]
        r = self.reader
        mtype = r.name_to_id.get(name)
        out = None
        if mtype is not None and mtype in r.formats and r.offsets[mtype]:
            fmt = r.formats[mtype]
            offs = np.asarray(r.offsets[mtype], dtype=np.int64)
            whole = offs + fmt.len <= r.data_len
            if not whole.all():
                self.warnings.append(f"{self.path}: last {name} record at byte "
                                     f"{int(offs[~whole][0])} is cut off (truncated file)")
                offs = offs[whole]
            dt = _dtype(fmt)
            if dt.itemsize != fmt.len - 3:
                self.warnings.append(f"{self.path}: {name} format {fmt.format!r} does not "
                                     f"match its length {fmt.len}; ignored")
            elif offs.size:
                rows = self.buf[(offs + 3)[:, None] + np.arange(fmt.len - 3)]
                rec = rows.view(dt).reshape(-1)
                out = {}
                for col, mult in zip(fmt.columns, fmt.msg_mults, strict=False):
                    if rec.dtype[col].kind == "S":
                        continue
                    with np.errstate(invalid="ignore", over="ignore"):
                        x = rec[col].astype(float)
                    out[col] = x * mult if mult is not None else x
                out = self._instance0(out)
        self.cache[name] = out
        return out

    @staticmethod
    def _instance0(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        for key in ("I", "Instance"):
            if key in d:
                keep = d[key] == np.min(d[key])
                return {k: v[keep] for k, v in d.items()}
        return d


def _time(d: dict[str, np.ndarray]) -> np.ndarray | None:
    if "TimeUS" in d:
        return d["TimeUS"] * 1e-6
    if "TimeMS" in d:
        return d["TimeMS"] * 1e-3
    return None


def read_dataflash(path: str | Path, limits: ReadLimits = DEFAULT_LIMITS) -> RawLog:
    """Read an ArduPilot DataFlash log into streams (SI units); LogError if it cannot be,
    within ``limits`` (pymavlink's indexer reports progress against the deadline)."""
    path = Path(path)
    check_size(path, limits)
    try:
        with path.open("rb") as f:
            head = f.read(3)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if head != DF_MAGIC:
        raise LogError(f"{path}: not a DataFlash log (no FMT record at byte 0)")
    raw = RawLog(format="dataflash")
    try:
        with captured_output() as chatter:
            reader = _open(path, Deadline(limits))
    except Exception as exc:  # pymavlink raises bare Exception for bad FMT records
        raise LogError(f"{path}: cannot index DataFlash records: {exc}") from exc
    _report_garbage(reader, chatter.getvalue(), raw, path)
    refused = getattr(reader.formats, "refused", [])
    if refused:
        raw.warnings.append(f"{path}: {len(refused)} FMT record(s) with a length under 3 "
                            f"bytes ignored (corrupt; message type {refused[0]} first)")
    dec = _Decoder(reader, raw.warnings, path)
    try:
        for mtype, count in enumerate(reader.counts):
            if count and mtype in reader.formats and reader.formats[mtype].name != "FMT":
                raw.topics[reader.formats[mtype].name] = int(count)
        for signal, sources in SOURCES.items():
            for msg, col, scale, offset, note in sources:
                d = dec.get(msg)
                if d is None or col not in d or _time(d) is None:
                    continue
                raw.streams[signal] = Stream(_time(d), d[col] * scale + offset,
                                             f"{msg}.{col}", note)
                break
        gps = dec.get("GPS")
        if gps is not None and "Status" in gps and _time(gps) is not None:
            raw.streams["gps_valid"] = Stream(_time(gps), (gps["Status"] >= 3).astype(float),
                                              "GPS.Status>=3")
        baro = dec.get("BARO")
        if baro is not None and _time(baro) is not None:
            if "Press" in baro:
                raw.streams["h_p"] = Stream(_time(baro), pressure_altitude(baro["Press"]),
                                            "BARO.Press", "ISA pressure altitude")
            elif "Alt" in baro:
                raw.streams["h_p"] = Stream(_time(baro), baro["Alt"], "BARO.Alt",
                                            "relative to take-off, not pressure altitude")
                raw.warnings.append(f"{path}: BARO has no Press: h_p is the altitude above "
                                    "take-off, so the air density assumes a sea-level field")
    finally:
        dec.close()
    return raw


def _report_garbage(reader, chatter: str, raw: RawLog, path: Path) -> None:
    """Warn about bytes that belong to no record (corruption) and where the first was."""
    used = sum(int(c) * reader.formats[t].len for t, c in enumerate(reader.counts)
               if c and t in reader.formats)
    spare = reader.data_len - used
    match = re.search(r"bad header 0x[0-9a-f]+(?: 0x[0-9a-f]+)? at (\d+)", chatter)
    if spare <= 0 and not match:
        return
    where = f", first at byte {match.group(1)}" if match else ""
    raw.warnings.append(f"{path}: {max(spare, 0)} byte(s) are not part of any record "
                        f"(corrupt or cut-off data{where}); they were skipped")
