"""The monitor under a hostile or broken link, over loopback UDP: MAVLink 2 signing, a flood
of malformed datagrams, reordered packets and other systems, a lost link, a stalled stream
and a gap in the stream time.  Everything is counted or flagged; nothing crashes."""

import csv
import time

import numpy as np
import pytest
from monitor_helpers import MonitorThread, make_tlog, packer, send, tlog_messages

from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.replay import replay

KEY = bytes(range(32))


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """60 s without fault: 600 rows."""
    return tlog_messages(make_tlog(tmp_path_factory.mktemp("hostile") / "s.tlog",
                                   duration=60.0, fault="none"))


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    tlog = make_tlog(tmp_path_factory.mktemp("hostile") / "f.tlog")
    return tlog_messages(tlog), replay(read_log(tlog)).summary["alarms"]


def test_signed_stream_is_accepted_unsigned_and_badly_signed_are_dropped(short):
    mt = MonitorThread(key=KEY)
    pack, forge = packer(KEY), packer(bytes(32))
    bufs, n_unsigned, n_bad = [], 0, 0
    for i, m in enumerate(short):
        bufs.append(pack(m))
        if i % 10 == 3:
            bufs.append(m.get_msgbuf())  # the same message unsigned
            n_unsigned += 1
        if i % 10 == 7:
            bufs.append(forge(m))  # signed with another key
            n_bad += 1
        if i % 50 == 9:
            tampered = bytearray(pack(m))
            tampered[-1] ^= 0xFF  # signature byte changed
            bufs.append(tampered)
            n_bad += 1
    send(mt.port, bufs)
    s = mt.join()
    c = s["counts"]
    assert (c["unsigned"], c["bad_signature"]) == (n_unsigned, n_bad), c
    assert c["messages"] + c["before_lock"] == len(short) and c["malformed"] == 0
    assert s["rows"] == 600 and s["stale_rows"] == 0


def test_with_a_key_an_unsigned_stream_gives_nothing(short):
    mt = MonitorThread(key=KEY, max_idle=0.5)
    send(mt.port, [m.get_msgbuf() for m in short[:300]])
    s = mt.join()
    assert s["counts"]["unsigned"] == 300 and s["counts"]["messages"] == 0
    assert s["rows"] == 0 and s["link"]["state"] == "waiting"


def test_malformed_flood_is_counted_and_the_diagnosis_unchanged(faulted):
    msgs, offline_alarms = faulted
    rng = np.random.default_rng(11)
    bufs, n_junk = [], 0
    for m in msgs:
        raw = m.get_msgbuf()
        bufs.append(raw)
        kind = rng.integers(4)
        if kind == 0:  # random bytes, often with start bytes inside
            junk = rng.integers(0, 256, rng.integers(1, 120)).astype(np.uint8).tobytes()
            bufs.append(b"\xfd" + junk)
        elif kind == 1:  # the message with its CRC broken
            bad = bytearray(raw)
            bad[-2] ^= 0x5A
            bufs.append(bad)
        elif kind == 2:  # the message cut short
            bufs.append(raw[: max(1, len(raw) // 2)])
        else:
            continue
        n_junk += 1
    mt = MonitorThread(max_idle=1.5)
    send(mt.port, bufs)
    s = mt.join()
    assert s["counts"]["malformed"] >= 0.9 * n_junk
    assert s["counts"]["messages"] + s["counts"]["before_lock"] == len(msgs)
    assert s["alarms"] == offline_alarms  # same alarm time and fault code


def test_reordered_packets_and_other_systems_are_counted(short):
    msgs = list(short)
    att = [i for i, m in enumerate(msgs) if m.get_type() == "ATTITUDE"]
    for j in range(100, 140, 4):  # swap ATTITUDE j and j+1 (the later one first)
        a, b = att[j], att[j + 1]
        msgs[a], msgs[b] = msgs[b], msgs[a]
    other = packer(sysid=7)
    bufs = []
    for i, m in enumerate(msgs):
        bufs.append(m.get_msgbuf())
        if i % 20 == 0 and m.get_type() != "HEARTBEAT":
            bufs.append(other(m))  # a second vehicle on the same port
    mt = MonitorThread()
    send(mt.port, bufs)
    s = mt.join()
    c = s["counts"]
    assert c["out_of_order"] == 20  # each swap: ATTITUDE j and SCALED_PRESSURE j come late
    assert c["other_system"] == sum(1 for i, m in enumerate(msgs)
                                    if i % 20 == 0 and m.get_type() != "HEARTBEAT")
    assert s["rows"] == 600


def test_lost_link_stalled_stream_and_stream_gap_are_flagged(short, tmp_path):
    log = tmp_path / "live.csv"
    mt = MonitorThread(max_idle=2.0, stale_s=0.3, log_path=log)
    t_ms = []
    last = None
    for m in short:
        last = getattr(m, "time_boot_ms", last)
        t_ms.append(last if last is not None else 0)
    part1 = [m.get_msgbuf() for m, t in zip(short, t_ms, strict=True) if t < 25000]
    part3 = [m.get_msgbuf() for m, t in zip(short, t_ms, strict=True) if t >= 30000]
    send(mt.port, part1)
    time.sleep(1.0)  # nothing at all: lost link
    hud = next(m for m in short if m.get_type() == "VFR_HUD").get_msgbuf()
    for _ in range(30):  # only messages without time_boot_ms: the stream clock stalls
        send(mt.port, [hud])
        time.sleep(0.04)
    time.sleep(0.3)
    send(mt.port, part3)  # resumes 5 s later in stream time
    s = mt.join()
    events = [e for _, e in mt.monitor.all_events]
    lost = next(i for i, e in enumerate(events) if e.startswith("LINK LOST"))
    stalled = next(i for i, e in enumerate(events) if e.startswith("STREAM STALLED"))
    back = next(i for i, e in enumerate(events) if e.startswith("link ok again"))
    assert lost < stalled < back, "\n".join(events)
    assert s["link"]["outages"] >= 1 and s["link"]["longest_outage_s"] > 1.0, "\n".join(events)
    with log.open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == s["rows"] == 600
    t = np.array([float(r["time"]) for r in rows])
    link_ok = np.array([r["link_ok"] == "1" for r in rows])
    stale = np.array([r["stale"] == "1" for r in rows])
    # part 1 ends at table time 19.8 s, part 3 starts at 24.9 s: rows 19.8-24.8 are made
    # when part 3 arrives; those more than stale_s behind its clock are flagged, and those
    # past the hold limit of v_pitot (0.5 s) have stale inputs
    late = (t > 19.75) & (t < 24.55)
    assert not link_ok[late].any() and link_ok[~late].all()
    assert stale[(t > 20.35) & (t < 24.85)].all()
    assert not stale[t < 20.25].any() and not stale[t > 24.85].any()


def test_tcp_link_dropped_by_the_vehicle_is_reopened(short):
    import socket
    import threading

    from airspeed_fdi.monitor import Link, Monitor

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(10)
    cut = len(short) // 2

    def serve():  # the vehicle: half the stream, hang up, take the reconnect, the rest
        try:
            for part in (short[:cut], short[cut:]):
                conn, _ = srv.accept()
                conn.sendall(b"".join(m.get_msgbuf() for m in part))
                time.sleep(0.3)
                conn.close()
        finally:
            srv.close()

    server = threading.Thread(target=serve, daemon=True)
    server.start()
    mon = Monitor(Link(f"tcp:127.0.0.1:{srv.getsockname()[1]}"), stale_s=0.5)
    s = mon.run(duration=3.0)
    server.join(10)
    assert s["rows"] == 600 and s["counts"]["malformed"] <= 2
    assert s["link"]["state"] == "lost"  # the vehicle hung up for good at the end


def test_mavlink1_stream_is_read(tmp_path):
    from monitor_helpers import flight

    from airspeed_fdi.logs.writers import write_tlog

    path = write_tlog(tmp_path / "v1.tlog", flight(duration=30.0, fault="none"),
                      mavlink_version=1)
    bufs = [m.get_msgbuf() for m in tlog_messages(path)]
    assert all(b[0] == 0xFE for b in bufs)
    mt = MonitorThread()
    send(mt.port, bufs)
    s = mt.join()
    assert s["rows"] == 300 and s["stale_rows"] == 0 and s["counts"]["malformed"] == 0
