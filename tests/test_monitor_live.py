"""Live resampling (airspeed_fdi.monitor.live): the streaming twin of the tlog reader's table;
the stream clock; the throttle-map fallback; CausalHold against resample_zoh."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from monitor_helpers import flight, make_tlog, tlog_messages

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.resample import CausalHold, resample_zoh
from airspeed_fdi.logs.writers import write_tlog
from airspeed_fdi.monitor.clock import StreamClock
from airspeed_fdi.monitor.live import LiveTable
from airspeed_fdi.monitor.nprop import LiveNprop
from airspeed_fdi.signals import TELEMETRY_NAMES


def _live_rows(messages, **kw):
    table = LiveTable(**kw)
    rows = []
    for m in messages:
        rows += table.push(m)
    return rows + table.finish(), table


def _columns(rows):
    return {k: np.array([r[k] for r in rows], dtype=float) for k in TELEMETRY_NAMES}


@pytest.fixture(scope="module")
def tlog(tmp_path_factory):
    return make_tlog(tmp_path_factory.mktemp("live") / "f.tlog", duration=60.0, onset=40.0)


def test_live_rows_equal_the_offline_table(tlog):
    offline = read_log(tlog).telemetry
    rows, table = _live_rows(tlog_messages(tlog))
    live = _columns(rows)
    assert len(rows) == len(offline["time"]) == 600
    for name in TELEMETRY_NAMES:
        np.testing.assert_allclose(live[name], offline[name], rtol=1e-12, atol=0,
                                   equal_nan=True, err_msg=name)
    assert table.source_of("v_gps") == "GPS_RAW_INT.vel"
    assert table.source_of("h_p") == "SCALED_PRESSURE.press_abs"


def test_message_after_the_cycles_last_stamp_is_one_sample_late(tmp_path):
    """AOA_SSA (no time_boot_ms) is written after the cycle's last stamped message: live, it
    takes the next cycle's time (documented in monitor.live)."""
    path = write_tlog(tmp_path / "a.tlog", flight(duration=30.0, fault="none", alpha=True))
    offline = read_log(path).telemetry["alpha"]
    live = _columns(_live_rows(tlog_messages(path))[0])["alpha"]
    np.testing.assert_allclose(live[1:], offline[:-1], rtol=1e-12)
    assert live[0] == 0.0  # no AOA_SSA seen yet: alpha 0, as when the log has none


def test_gap_in_the_stream_gives_stale_rows_and_no_crash(tlog):
    msgs = tlog_messages(tlog)
    t_ms = [getattr(m, "time_boot_ms", None) for m in msgs]
    # drop 5 s of messages (20-25 s of the flight: boot 25000-30000 ms)
    keep, cut = [], False
    for m, t in zip(msgs, t_ms, strict=True):
        if t is not None:
            cut = 25000 <= t < 30000
        if not cut:
            keep.append(m)
    rows, _ = _live_rows(keep)
    stale = np.array([bool(r["_stale"]) for r in rows])
    time = np.array([r["time"] for r in rows])
    assert len(rows) == 600
    assert stale[(time > 20.6) & (time < 24.9)].all()
    assert not stale[time < 19.9].any() and not stale[time > 25.1].any()


def test_clock_refuses_old_and_far_stamps_and_follows_a_reboot():
    c = StreamClock(max_jump_s=60.0, confirm=3)
    assert c.stamp(10.0) == 10.0 and c.stamp(10.1) == 10.1
    assert c.stamp(9.0) is None and c.n_out_of_order == 1  # reordered packet
    assert c.stamp(10.2) == 10.2
    assert c.stamp(5000.0) is None and c.n_jumps == 1  # corrupt far-future stamp
    assert c.stamp(10.3) == pytest.approx(10.3)
    # reboot: time_boot_ms restarts; after 3 consistent stamps the clock goes on from 10.3
    assert c.stamp(0.1) is None and c.stamp(0.2) is None
    assert c.stamp(0.3) == pytest.approx(10.3)
    assert c.stamp(0.4) == pytest.approx(10.4) and c.n_reanchored == 1


def test_out_of_order_messages_are_dropped_and_counted(tlog):
    msgs = tlog_messages(tlog)
    stamped = [i for i, m in enumerate(msgs) if m.get_type() == "ATTITUDE"]
    for a in stamped[100:110]:  # each of these ATTITUDE goes after the next one
        b = stamped[stamped.index(a) + 1]
        msgs[a], msgs[b] = msgs[b], msgs[a]
    rows, table = _live_rows(msgs)
    assert table.clock.n_out_of_order >= 5
    assert len(rows) == 600


def test_throttle_fallback_equals_the_offline_fit(tmp_path):
    path = write_tlog(tmp_path / "norpm.tlog", flight(duration=80.0, fault="none", rpm=False))
    window = (0.0, 40.0)
    config = DiagnoserConfig()
    offline = read_log(path, config=config, fit_window=window)
    assert offline.report.nprop_from_throttle
    rows, table = _live_rows(tlog_messages(path))
    fallback = LiveNprop(config, window)
    out = []
    for r in rows:
        out += fallback.feed(r, "n_prop" in table.best)
        if r["time"] < window[1]:
            assert not out  # rows wait for the fit
    out += fallback.flush()
    assert fallback.state == "map"
    assert fallback.map.describe()["model"] == offline.report.nprop_fallback["model"]
    np.testing.assert_allclose([r["n_prop"] for r in out], offline.telemetry["n_prop"],
                               rtol=1e-12)


def test_fallback_without_usable_throttle_says_why():
    fallback = LiveNprop(DiagnoserConfig(), (0.0, 1.0))
    rows = [{"time": 0.1 * k, "v_pitot": 20.0, "theta": 0.0, "h_p": 100.0,
             "throttle": math.nan, "n_prop": math.nan, "_stale": ["n_prop"]}
            for k in range(40)]
    out = []
    for r in rows:
        out += fallback.feed(r, False)
    assert fallback.state == "none" and "usable samples" in fallback.message
    assert len(out) == 40 and all(math.isnan(r["n_prop"]) for r in out)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 50.0), min_size=1, max_size=40, unique=True),
       st.lists(st.floats(-1.0, 52.0), min_size=1, max_size=40),
       st.floats(0.05, 5.0))
def test_causal_hold_equals_resample_zoh(t_src, t_grid, max_age):
    t_src = np.sort(np.array(t_src))
    x_src = np.arange(t_src.size, dtype=float)
    t_grid = np.sort(np.array(t_grid))
    want_x, want_age = resample_zoh(t_src, x_src, t_grid, max_age=max_age)
    hold = CausalHold(max_age)
    k = 0
    for g, wx, wa in zip(t_grid, want_x, want_age, strict=True):
        while k < t_src.size and t_src[k] <= g + 2e-6:  # the live order: what has arrived
            hold.push(float(t_src[k]), x_src[k])
            k += 1
        x, age = hold.sample(float(g))
        assert (math.isnan(x) and math.isnan(wx)) or x == wx
        assert age == pytest.approx(wa, abs=1e-12) or (math.isinf(age) and math.isinf(wa))


def test_causal_hold_refuses_time_that_does_not_increase():
    hold = CausalHold()
    assert hold.push(1.0, 5.0) and not hold.push(1.0, 6.0) and not hold.push(0.5, 7.0)
    assert not hold.push(math.nan, 1.0)
    assert hold.n_rejected == 3 and hold.sample(2.0) == (5.0, 1.0)


def _encoded(rows: int, with_gpi: bool = True, airspeed=lambda k: 20.0):
    """ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT, ESC_TELEMETRY_1_TO_4 at 10 Hz, decoded."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    out = []
    for k in range(rows):
        ms = 10_000 + 100 * k
        msgs = [mav.vfr_hud_encode(airspeed(k), 21.0, 0, 55, 300.0, 0.0),
                mav.esc_telemetry_1_to_4_encode([30] * 4, [1200] * 4, [500] * 4, [10] * 4,
                                                [6000, 1, 2, 3], [k % 255] * 4),
                mav.attitude_encode(ms, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0)]
        if with_gpi:
            msgs.append(mav.global_position_int_encode(ms, 0, 0, 300_000, 100_000, 300, 400,
                                                       0, 0))
        for m in msgs:
            out.append(mav.decode(bytearray(m.pack(mav))))
    return out


def test_global_position_and_esc_telemetry_feed_gps_and_n_prop():
    rows, table = _live_rows(_encoded(30))
    r = rows[10]
    assert r["v_gps"] == pytest.approx(5.0) and r["psi_gps"] == pytest.approx(
        math.atan2(4.0, 3.0))
    assert r["gps_valid"] and r["n_prop"] == pytest.approx(100.0)  # 6000 rpm = 100 rev/s
    assert r["h_p"] == pytest.approx(300.0) and r["throttle"] == pytest.approx(0.55)
    assert table.source_of("v_gps") == "GLOBAL_POSITION_INT.vx,vy"
    assert table.source_of("n_prop") == "ESC_TELEMETRY_1_TO_4.rpm[0]"
    assert not r["_stale"]


def test_implausible_values_are_dropped_and_counted():
    msgs = _encoded(30, airspeed=lambda k: 2.0e4 if k in (10, 11) else 20.0)
    rows, table = _live_rows(msgs)
    assert table.n_implausible == {"v_pitot": 2}
    v = [r["v_pitot"] for r in rows]
    assert math.isnan(v[10]) and math.isnan(v[11]) and v[12] == 20.0
    assert rows[10]["_stale"] == ["v_pitot"]


def test_without_gps_the_rows_say_so():
    rows, _ = _live_rows(_encoded(20, with_gpi=False))
    assert not any(r["gps_valid"] for r in rows)
    assert all(r["v_gps"] == 0.0 for r in rows)
    assert all(set(r["_stale"]) == {"v_gps", "psi_gps"} for r in rows)
