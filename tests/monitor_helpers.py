"""Helpers of the monitor tests: a tlog with a pitot fault, its messages, a UDP sender on
127.0.0.1 and a monitor run in a thread, all bounded in time."""

from __future__ import annotations

import copy
import os
import socket
import threading
import time
from pathlib import Path

os.environ["MAVLINK20"] = "1"  # as the monitor's link does (see airspeed_fdi.monitor.link)

from pymavlink import mavutil  # noqa: E402

from airspeed_fdi.logs.writers import write_tlog  # noqa: E402
from airspeed_fdi.signals import TELEMETRY_NAMES  # noqa: E402
from airspeed_fdi.synthetic import synthetic_flight  # noqa: E402

THREAD_TIMEOUT_S = 60.0  #: no monitor thread outlives this


def flight(duration: float = 240.0, fault: str = "step", onset: float = 200.0,
           magnitude: float = 5.0, seed: int = 5, alpha: bool = False,
           rpm: bool = True) -> dict:
    """Synthetic telemetry at 20 m/s (10 Hz) with a pitot step from ``onset`` [s]."""
    tr = synthetic_flight(duration=duration, seed=seed, airspeed=20.0, fault=fault,
                          onset=onset, magnitude=magnitude)
    skip = set() if alpha else {"alpha"}
    if not rpm:
        skip.add("n_prop")
    return {k: tr[k] for k in TELEMETRY_NAMES if k not in skip}


def make_tlog(path: Path, **kw) -> Path:
    return write_tlog(path, flight(**kw))


def tlog_messages(path: Path) -> list:
    """The decoded messages of a tlog, in order."""
    conn = mavutil.mavlink_connection(str(path))
    out = []
    while (m := conn.recv_msg()) is not None:
        out.append(m)
    conn.close()
    return out


def _rx_queue_bytes(port: int) -> int | None:
    """Bytes waiting in the receive queue of the UDP socket bound to 127.0.0.1:port, read from
    /proc/net/udp (Linux); None when it cannot be read."""
    try:
        lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    except OSError:
        return None
    for line in lines:
        fields = line.split()
        local, queues = fields[1], fields[4]
        if int(local.split(":")[1], 16) == port:
            return int(queues.split(":")[1], 16)
    return None


def send(port: int, buffers, every: int = 20, max_queued: int = 32768,
         timeout_s: float = 60.0) -> int:
    """Send each buffer as one datagram to 127.0.0.1:port, as fast as the receiver drains
    them: every ``every`` datagrams the sender waits while more than ``max_queued`` bytes
    wait unread in the receiver's socket (Linux /proc/net/udp), so no datagram is dropped
    however busy the machine is (UDP has no flow control of its own).  Without /proc it
    paces at 4 ms per 40 datagrams.  Returns how many were sent."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    deadline = time.monotonic() + timeout_s
    n = 0
    try:
        for buf in buffers:
            sock.sendto(bytes(buf), ("127.0.0.1", port))
            n += 1
            if n % every:
                continue
            queued = _rx_queue_bytes(port)
            if queued is None:
                time.sleep(0.002)
                continue
            while queued is not None and queued > max_queued and time.monotonic() < deadline:
                time.sleep(0.001)
                queued = _rx_queue_bytes(port)
    finally:
        sock.close()
    return n


def packer(signing_key: bytes | None = None, sysid: int = 1):
    """A MAVLink 2 packer (optionally signing) re-encoding decoded messages."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    if signing_key is not None:
        mav.signing.secret_key = signing_key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 1
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)

    def pack(msg) -> bytes:
        return bytes(copy.copy(msg).pack(mav))  # a copy: pack() rewrites msg's buffer

    return pack


class MonitorThread:
    """A :class:`Monitor` on ``udpin:127.0.0.1:0`` running in a thread until it has had no
    message for ``max_idle`` s (or THREAD_TIMEOUT_S)."""

    def __init__(self, max_idle: float = 1.0, **kw) -> None:
        from airspeed_fdi.monitor import Link, Monitor

        link_kw = {k: kw.pop(k) for k in ("key", "sysid") if k in kw}
        self.link = Link("udpin:127.0.0.1:0", **link_kw)
        self.port = self.link.local_address[1]
        self.monitor = Monitor(self.link, **kw)
        self.summary = None
        self._thread = threading.Thread(target=self._run, args=(max_idle,), daemon=True)
        self._thread.start()

    def _run(self, max_idle: float) -> None:
        self.summary = self.monitor.run(duration=THREAD_TIMEOUT_S, max_idle=max_idle)

    def join(self) -> dict:
        self._thread.join(THREAD_TIMEOUT_S + 10)
        assert not self._thread.is_alive(), "monitor thread did not stop"
        return self.summary
