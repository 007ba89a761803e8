"""The MAVLink link: open a pymavlink connection, receive the vehicle's messages, count
what is dropped.

Connection strings are pymavlink's: ``udpin:HOST:PORT`` (listen), ``udpout:HOST:PORT``,
``udp:HOST:PORT``, ``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen), or a serial
device (``/dev/ttyUSB0``, ``COM3``) with ``baud``.  Parsing is pymavlink's robust parser:
bytes that fail framing or CRC come back as BAD_DATA and are counted, never raised.

With a signing key (MAVLink 2 signing, 32 bytes), messages that are unsigned or whose
signature or timestamp does not check are dropped by pymavlink and counted here, apart.
Only one vehicle is followed: the system id given, else the first that sends telemetry
the monitor uses; other systems' messages are counted and ignored.  The monitor sends
nothing, except on ``udpout:``, where a GCS heartbeat each second tells the far end where
to send.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from airspeed_fdi.logs.tlog import SIGNAL_SOURCES

NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
#: messages whose sender is taken as the vehicle when no system id is given
VEHICLE_MESSAGES = frozenset(s.message for specs in SIGNAL_SOURCES.values() for s in specs)
MAX_BATCH = 500  #: messages read per receive call at most (keeps the view responsive)


class LinkError(ValueError):
    """A connection string that cannot be used, or a link that cannot be opened."""


def check_connection(text: str) -> str:
    """``text`` if it is a usable connection string; LinkError naming it otherwise."""
    hint = ("expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or "
            "a serial device such as /dev/ttyUSB0 or COM3")
    if text.startswith(NETWORK_PREFIXES):
        address = text.split(":", 1)[1]
        host, sep, port = address.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
            raise LinkError(f"connection {text!r}: bad address {address!r} ({hint})")
        return text
    if re.fullmatch(r"COM\d+", text, flags=re.IGNORECASE):
        return text
    if text.startswith("/dev/") or text.startswith("/"):
        path = Path(text)
        if not path.exists():
            raise LinkError(f"connection {text!r}: no such serial device")
        if path.is_file():
            raise LinkError(f"connection {text!r}: is a file, not a serial device "
                            "(replay a recorded log with airspeed-fdi replay)")
        return text
    raise LinkError(f"connection {text!r}: {hint}")


def signing_key(text: str) -> bytes:
    """A MAVLink 2 signing key: 64 hex digits, ``@FILE`` holding them or a passphrase, or a
    passphrase (hashed with SHA-256, as MAVProxy's ``signing setup`` does)."""
    if text.startswith("@"):
        path = Path(text[1:])
        try:
            text = path.read_text().strip()
        except OSError as exc:
            raise LinkError(f"--signing-key {path}: cannot read: {exc.strerror or exc}") \
                from exc
    if not text:
        raise LinkError("--signing-key: empty key")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


@dataclass
class LinkCounts:
    """What the link received and dropped."""

    messages: int = 0  #: decoded messages of the vehicle, passed on
    malformed: int = 0  #: BAD_DATA: bad framing, CRC, length or flags
    unsigned: int = 0  #: dropped: no signature while signing is required
    bad_signature: int = 0  #: dropped: signature or signing timestamp wrong
    other_system: int = 0  #: messages of other systems, ignored
    errors: int = 0  #: socket / device errors (the link is reopened)
    before_lock: int = 0  #: messages before the vehicle was known (heartbeats, ...)


class Link:
    """One pymavlink connection; :meth:`receive` returns the vehicle's messages."""

    def __init__(self, connection: str, baud: int = 57600, key: bytes | None = None,
                 sysid: int | None = None) -> None:
        self.connection = check_connection(connection)
        self.baud = baud
        self.key = key
        self.sysid = sysid
        self.counts = LinkCounts()
        self.conn: Any = None
        self.last_error = ""
        self.last_data_wall: float | None = None  #: UNIX time anything was last received
        self._sig_base = (0, 0)
        self.open()

    def open(self) -> None:
        """Open (or reopen) the connection; LinkError naming it when that fails."""
        mavutil = _mavutil_v2()

        chatter = io.StringIO()
        try:
            with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
                conn = mavutil.mavlink_connection(self.connection, baud=self.baud,
                                                  robust_parsing=True, autoreconnect=True,
                                                  retries=0)
        except Exception as exc:  # pymavlink raises OSError, ValueError, serial errors
            raise LinkError(f"connection {self.connection!r}: cannot open: {exc}") from None
        conn.first_byte = False  # no protocol auto-switch: it would drop the signing set-up
        if self.key is not None:
            self._sign(conn)
        port = getattr(conn, "port", None)
        if port is not None and hasattr(port, "setsockopt"):
            import socket

            with contextlib.suppress(OSError):  # room for bursts (capped by rmem_max)
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.conn = conn
        # a UDP socket hands over whole datagrams: parse them one by one
        self._datagrams = type(conn).__name__ == "mavudp"
        self._empty_length = conn.mav.expected_length  # the parser's state with no data
        self._announce = self.connection.startswith("udpout:")
        self._last_heartbeat = -1e9

    def _sign(self, conn: Any) -> None:
        # pymavlink drops what fails; the callback sees every refusal (unsigned or bad)
        conn.setup_signing(self.key, sign_outgoing=False,
                           allow_unsigned_callback=lambda mav, msg_id: False)

    @property
    def local_address(self) -> tuple[str, int] | None:
        """(host, port) the socket is bound to, for ``udpin:...:0``; None otherwise."""
        port = getattr(self.conn, "port", None)
        try:
            return port.getsockname() if port is not None else None
        except (OSError, AttributeError):
            return None

    def receive(self, timeout: float) -> Iterator[tuple[float, Any]]:
        """Wait up to ``timeout`` [s] for data; yield ``(perf_counter time, message)`` for
        each of the vehicle's messages as soon as it is decoded (at most
        :data:`MAX_BATCH`)."""
        conn = self.conn
        if conn is None:
            self._reopen(timeout)
            return
        if self.key is not None and conn.mav.signing.secret_key is None:
            self._sign(conn)  # cannot happen (see open); never run unchecked if it does
            self.last_error = "signing was reset under the link: set up again"
        try:
            if self._announce:
                self._heartbeat(conn)
            if not conn.select(timeout):
                return
            if self._datagrams:
                yield from self._receive_datagrams(conn)
                return
            chatter = io.StringIO()  # pymavlink prints its TCP reconnects: keep the view
            for _ in range(MAX_BATCH):
                try:
                    with contextlib.redirect_stdout(chatter):
                        m = conn.recv_msg()
                except (OSError, EOFError):
                    raise
                except Exception:  # a parser failure on junk, counted
                    self.counts.malformed += 1
                    continue
                if m is None:
                    break
                if self._take(m):
                    yield time.perf_counter(), m
            if chatter.getvalue():
                self.last_error = chatter.getvalue().strip().splitlines()[-1]
        except (OSError, ValueError, EOFError) as exc:
            self.counts.errors += 1
            self.last_error = str(exc)
            self.close()
            self._reopen(timeout)
        finally:
            self._count_signing()

    def _heartbeat(self, conn: Any) -> None:
        """udpout: a GCS heartbeat each second, so that the far end learns where to send
        (the only thing the monitor ever sends)."""
        now = time.monotonic()
        if now - self._last_heartbeat >= 1.0:
            self._last_heartbeat = now
            mav = conn.mav
            mod = sys.modules[type(mav).__module__]
            mav.heartbeat_send(mod.MAV_TYPE_GCS, mod.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _reopen(self, timeout: float) -> None:
        time.sleep(min(timeout, 0.2))
        try:
            self.open()
        except LinkError as exc:
            self.last_error = str(exc)

    def _receive_datagrams(self, conn: Any) -> Iterator[tuple[float, Any]]:
        """UDP: parse each datagram on its own, so that a malformed datagram (a partial
        header at its end) cannot swallow the start of the next one."""
        mav = conn.mav
        n = 0
        while n < MAX_BATCH:
            data = conn.recv()
            if not data:
                return
            if mav.buf_len() > 0:  # an incomplete message left by the previous datagram
                self.counts.malformed += 1
                self._reset_parser(mav)
            try:
                msgs = mav.parse_buffer(data) or ()
            except Exception:  # any parser failure on junk is junk, counted
                self.counts.malformed += 1
                self._reset_parser(mav)
                continue
            for m in msgs:
                n += 1
                if self._take(m):
                    yield time.perf_counter(), m

    def _reset_parser(self, mav: Any) -> None:
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = self._empty_length

    def _take(self, m: Any) -> bool:
        """Count ``m``; True if it is the vehicle's and passed on."""
        c = self.counts
        self.last_data_wall = time.time()
        if m.get_type() == "BAD_DATA":
            if "signature" not in str(getattr(m, "reason", "")).lower():
                c.malformed += 1  # signature refusals are counted from pymavlink's counters
            return False
        sysid = m.get_srcSystem()
        if self.sysid is None:
            if m.get_type() not in VEHICLE_MESSAGES:
                c.before_lock += 1
                return False
            self.sysid = sysid
        if sysid != self.sysid:
            c.other_system += 1
            return False
        c.messages += 1
        return True

    def _count_signing(self) -> None:
        if self.key is None or self.conn is None:
            return
        s = self.conn.mav.signing
        bad = s.badsig_count + self._sig_base[0]
        self.counts.bad_signature = bad
        self.counts.unsigned = s.reject_count + self._sig_base[1] - bad

    def close(self) -> None:
        """Close the connection (counters are kept)."""
        if self.conn is not None:
            if self.key is not None:
                s = self.conn.mav.signing
                self._sig_base = (self._sig_base[0] + s.badsig_count,
                                  self._sig_base[1] + s.reject_count)
            with contextlib.suppress(Exception):
                self.conn.close()
            self.conn = None


def _mavutil_v2() -> Any:
    """pymavlink's mavutil on the MAVLink 2 dialect.  With the MAVLink 1 default, the first
    MAVLink 2 packet makes mavutil swap its parser for a new one, without the signing set
    up on the old one: unsigned packets would then pass."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def environment_key() -> str | None:
    """The signing key from AIRSPEED_FDI_SIGNING_KEY (kept off the command line)."""
    return os.environ.get("AIRSPEED_FDI_SIGNING_KEY") or None
