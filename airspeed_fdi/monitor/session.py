"""One monitoring session: link -> live table -> n_prop -> diagnoser -> CSV, alarms, state.

:class:`Monitor` runs the loop: it receives the vehicle's messages, resamples them
(:class:`LiveTable`), diagnoses each final row with :meth:`airspeed_fdi.Diagnoser.step`,
writes it to the CSV (replay's columns, then ``link_ok``, ``stale``, ``wall_time``; flushed
every :data:`FLUSH_S` s and at each alarm change), raises
alarm events (and the ``--on-alarm`` hook) on each rising edge, and watches the link: no
message for ``stale_s`` seconds is a lost link, messages without the stream clock moving is
a stalled stream; both are shown and recorded, never fatal.  The state it keeps is what the
view shows.
"""

from __future__ import annotations

import json
import time
from collections import deque
from pathlib import Path
from typing import Any

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.faults import fault_name
from airspeed_fdi.logs.nprop_fallback import ThrottleMap
from airspeed_fdi.logs.table import TableCsvWriter
from airspeed_fdi.monitor.alarm import AlarmHook
from airspeed_fdi.monitor.link import Link
from airspeed_fdi.monitor.live import LiveTable
from airspeed_fdi.monitor.nprop import LiveNprop
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

#: the CSV: replay's result columns (airspeed_fdi.logs.replay.write_result), then the
#: monitor's own: link_ok (row not inside a link outage), stale (a required input had no
#: valid value), wall_time (UNIX time the row was diagnosed [s])
REPLAY_COLUMNS = ("time", *INPUT_NAMES, "throttle", "fault_f", *OUTPUT_NAMES)
CSV_COLUMNS = (*REPLAY_COLUMNS, "link_ok", "stale", "wall_time")
LATENCY_SAMPLES = 100_000  #: per-message processing times kept for the summary
FLUSH_S = 0.5  #: the CSV is flushed at least this often [s] (and at each alarm change)


class Monitor:
    """The live diagnosis of one link; see the module docstring.

    Args:
        link: an open :class:`Link`.
        config: the aircraft's diagnoser configuration.
        rate_hz: the diagnoser's rate [Hz].
        log_path: CSV to write (None: none).
        hook: the ``--on-alarm`` command.
        nprop_window: (start, stop) [s] of the throttle-map fit when rpm is missing.
        nprop_map: a throttle map to use instead of fitting one.
        stale_s: no message (or no clock progress) for this long [s] flags the link.
    """

    def __init__(self, link: Link, config: DiagnoserConfig | None = None, *,
                 rate_hz: float = 10.0, log_path: str | Path | None = None,
                 hook: AlarmHook | None = None,
                 nprop_window: tuple[float, float] | None = None,
                 nprop_map: ThrottleMap | None = None, stale_s: float = 2.0) -> None:
        self.link = link
        self.config = config if config is not None else DiagnoserConfig()
        self.dt = 1.0 / rate_hz
        self.table = LiveTable(rate_hz)
        self.nprop = LiveNprop(self.config, nprop_window, nprop_map)
        self.diagnoser = Diagnoser(self.config)
        self.hook = hook
        self.stale_s = stale_s
        self.log_path = Path(log_path) if log_path is not None else None
        self.writer = TableCsvWriter(self.log_path, list(CSV_COLUMNS)) \
            if self.log_path is not None else None
        self.alarms: list[dict[str, Any]] = []
        self.alarm_onset: float | None = None  #: stream time the active alarm was raised [s]
        self.last_row: dict[str, Any] | None = None
        self.last_record: dict[str, Any] | None = None
        self.n_rows = 0
        self.n_stale_rows = 0
        self.events: deque[tuple[float, str]] = deque(maxlen=8)
        self.printed_events = 0  #: events handed to a printer so far
        self.all_events: list[tuple[float, str]] = []
        self.latency_s: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.started = time.time()
        self.last_message_wall: float | None = None
        self.first_message_wall: float | None = None
        self.last_progress_wall: float | None = None
        self.link_state = "waiting"  #: waiting, ok, lost, stalled
        self.outages: list[float] = []  #: length of each finished outage [s]
        self._outage_start: float | None = None
        self._nprop_state = self.nprop.state
        self._stop = False
        self._next_flush = 0.0
        self.closed = False

    # ------------------------------------------------------------------ events
    def event(self, text: str) -> None:
        """Record one event (shown by the view, printed in headless mode)."""
        item = (time.time(), text)
        self.events.append(item)
        self.all_events.append(item)

    # ------------------------------------------------------------------ data path
    def handle(self, msg: Any, t_recv: float | None = None) -> None:
        """Process one message of the vehicle (``t_recv``: its perf_counter time)."""
        rows = self.table.push(msg)
        if rows:
            measured = "n_prop" in self.table.best
            for row in rows:
                for ready in self.nprop.feed(row, measured):
                    self._diagnose(ready)
            self.last_progress_wall = time.time()
            if self.nprop.state != self._nprop_state:
                self._nprop_state = self.nprop.state
                self.event(self.nprop.message)
        if t_recv is not None:
            self.latency_s.append(time.perf_counter() - t_recv)

    def _diagnose(self, row: dict[str, Any]) -> None:
        rec = self.diagnoser.step(**{n: row[n] for n in INPUT_NAMES}, dt=self.dt)  # by name
        wall = time.time()
        t = row["time"]
        was = self.last_record is not None and self.last_record["alarm"]
        if rec["alarm"] and not was:
            self._raise_alarm(t, rec, wall)
        elif was and not rec["alarm"]:
            self.event(f"t={t:.1f} s: alarm cleared")
            self.alarm_onset = None
        stale = bool(row["_stale"])
        self.n_stale_rows += stale
        clock = self.table.last_time
        link_ok = clock is None or clock - (self.table.t0 + t) <= self.stale_s
        if self.writer is not None:
            self.writer.write_row(
                [t, *(row[n] for n in INPUT_NAMES), row["throttle"], 0.0,
                 *(rec[n] for n in OUTPUT_NAMES), link_ok, stale, wall])
            if wall >= self._next_flush or rec["alarm"] != was:
                self.writer.flush()
                self._next_flush = wall + FLUSH_S
        self.last_row, self.last_record = row, rec
        self.n_rows += 1

    def _raise_alarm(self, t: float, rec: dict[str, Any], wall: float) -> None:
        code = int(rec["fault_code"])
        levels = [s.level for s in self.diagnoser.slopes]
        alarm = {"time_s": float(t), "fault_code": code,
                 "fault": fault_name(code), "wall_time": wall,
                 **{f"r{i + 1}_level": float(levels[i]) for i in range(3)},
                 **{f"g{i}": float(rec[f"g{i}"]) for i in (1, 2, 3)}}
        self.alarms.append(alarm)
        self.alarm_onset = float(t)
        self.event(f"t={t:.1f} s: ALARM {alarm['fault']} (fault code {code}), "
                   f"g1/g2/g3 = {rec['g1']:.3g}/{rec['g2']:.3g}/{rec['g3']:.3g}")
        if self.hook is not None and not self.hook.fire(alarm):
            self.event("--on-alarm command not started (too many running or failed)")

    # ------------------------------------------------------------------ link watch
    def check_link(self, now: float | None = None) -> str:
        """Update and return the link state from the wall clock ``now`` [s]."""
        now = time.time() if now is None else now
        if self.last_message_wall is None:
            state = "waiting"
        elif now - self.last_message_wall > self.stale_s:
            state = "lost"
        elif now - (self.last_progress_wall or self.first_message_wall) > self.stale_s:
            state = "stalled"
        else:
            state = "ok"
        if state != self.link_state:
            if state in ("lost", "stalled") and self._outage_start is None:
                self._outage_start = self.last_message_wall if state == "lost" else \
                    (self.last_progress_wall or self.first_message_wall)
            if state == "lost":
                self.event(f"LINK LOST: no message for {now - self.last_message_wall:.1f} s")
            elif state == "stalled":
                self.event("STREAM STALLED: messages arrive but the stream clock "
                           "(time_boot_ms) does not advance")
            elif state == "ok" and self.link_state in ("lost", "stalled"):
                if self._outage_start is not None:
                    self.outages.append(now - self._outage_start)
                    self._outage_start = None
                self.event(f"link ok again ({self.link_state} before)")
            elif state == "ok":
                self.event(f"receiving from system {self.link.sysid}")
            self.link_state = state
        return state

    def poll(self, timeout: float = 0.1) -> int:
        """Receive for up to ``timeout`` [s] and process what came; messages processed."""
        n = 0
        for t_recv, msg in self.link.receive(timeout):
            self.handle(msg, t_recv)
            n += 1
        if n:
            self.last_message_wall = time.time()
            if self.first_message_wall is None:
                self.first_message_wall = self.last_message_wall
        if self.hook is not None:
            self.hook.reap()
        self.check_link()
        return n

    def stop(self) -> None:
        """Ask :meth:`run` to return (safe from another thread or a signal handler)."""
        self._stop = True

    def run(self, duration: float | None = None, max_idle: float | None = None,
            view: Any = None, refresh_s: float = 0.25) -> dict[str, Any]:
        """Monitor until :meth:`stop`, Ctrl-C, ``duration`` [s] or ``max_idle`` [s] without
        any message once data came; then :meth:`close`.  ``view`` (``update(monitor)``) is
        refreshed every ``refresh_s`` [s].  Returns the summary."""
        t_end = None if duration is None else time.monotonic() + duration
        next_view = 0.0
        where = self.link.local_address
        self.event(f"monitoring {self.link.connection}"
                   + (f" (bound to {where[0]}:{where[1]})" if where else ""))
        try:
            while not self._stop:
                self.poll(0.05)
                now = time.monotonic()
                if view is not None and now >= next_view:
                    view.update(self)
                    next_view = now + refresh_s
                if t_end is not None and now >= t_end:
                    break
                last = self.link.last_data_wall
                if max_idle is not None and last is not None and \
                        time.time() - last > max_idle:
                    self.event(f"no message for {max_idle:g} s (--max-idle): stopping")
                    break
        except KeyboardInterrupt:
            self.event("interrupted: closing the log")
        finally:
            summary = self.close()
            if view is not None:
                view.update(self)
        return summary

    # ------------------------------------------------------------------ the end
    def close(self) -> dict[str, Any]:
        """Diagnose the rows still pending, close the CSV (flushed), wait briefly for
        alarm commands, write ``<log>_summary.json``; returns the summary."""
        if self.closed:
            return self.summary()
        self.closed = True
        measured = "n_prop" in self.table.best
        for row in self.table.finish():
            for ready in self.nprop.feed(row, measured):
                self._diagnose(ready)
        for ready in self.nprop.flush():
            self._diagnose(ready)
        if self.writer is not None:
            self.writer.close()
        if self.hook is not None:
            self.hook.wait(5.0)
        self.link.close()
        summary = self.summary()
        if self.log_path is not None:
            path = self.log_path.with_name(self.log_path.stem + "_summary.json")
            path.write_text(json.dumps(summary, indent=2) + "\n")
        return summary

    def counts(self) -> dict[str, int]:
        """Everything counted on the way: link, clock, values."""
        c = self.link.counts
        clock = self.table.clock
        holds = sum(src.hold.n_rejected for srcs in self.table.sources.values()
                    for src in srcs)
        return {"messages": c.messages, "malformed": c.malformed, "unsigned": c.unsigned,
                "bad_signature": c.bad_signature, "other_system": c.other_system,
                "link_errors": c.errors, "before_lock": c.before_lock,
                "out_of_order": clock.n_out_of_order,
                "time_jumps": clock.n_jumps, "clock_reanchored": clock.n_reanchored,
                "repeated_time": holds, "implausible": sum(self.table.n_implausible.values()),
                "bad_value": self.table.n_bad_value}

    def summary(self) -> dict[str, Any]:
        """Rows, alarms (as replay's summary lists them), counts, link outages, latency."""
        lat = sorted(self.latency_s)

        def q(p: float) -> float | None:
            return None if not lat else 1e6 * lat[min(len(lat) - 1, int(p * len(lat)))]

        open_outage = [] if self._outage_start is None else [time.time() - self._outage_start]
        hook = None if self.hook is None else {
            "started": self.hook.n_started, "failed": self.hook.n_failed,
            "skipped": self.hook.n_skipped}
        return {
            "rows": self.n_rows, "rate_hz": 1.0 / self.dt,
            "duration_s": self.n_rows * self.dt, "stale_rows": self.n_stale_rows,
            "alarms": [{k: a[k] for k in ("time_s", "fault_code", "fault")}
                       for a in self.alarms],
            "counts": self.counts(), "nprop": self.nprop.message or self.nprop.state,
            "link": {"state": self.link_state, "outages": len(self.outages)
                     + (self._outage_start is not None),
                     "longest_outage_s": max(self.outages + open_outage, default=0.0)},
            "latency_us": {"median": q(0.5), "p99": q(0.99),
                           "max": None if not lat else 1e6 * lat[-1]},
            "on_alarm": hook,
            "log": None if self.log_path is None else str(self.log_path),
        }


def summary_text(s: dict[str, Any]) -> str:
    """The summary as a few lines."""
    lines = [f"{s['rows']} rows diagnosed ({s['duration_s']:.1f} s at {s['rate_hz']:g} Hz), "
             f"{s['stale_rows']} with a stale input"]
    for a in s["alarms"]:
        lines.append(f"alarm at t = {a['time_s']:.1f} s, fault code {a['fault_code']} "
                     f"({a['fault']})")
    if not s["alarms"]:
        lines.append("no alarm")
    c = s["counts"]
    lines.append("messages {messages}, dropped: malformed {malformed}, unsigned {unsigned}, "
                 "bad signature {bad_signature}, out of order {out_of_order}, time jumps "
                 "{time_jumps}, repeated time {repeated_time}, implausible {implausible}, "
                 "other system {other_system}".format(**c))
    link = s["link"]
    lines.append(f"link outages: {link['outages']} (longest {link['longest_outage_s']:.1f} s)")
    lat = s["latency_us"]
    if lat["median"] is not None:
        lines.append(f"processing per message: median {lat['median']:.0f} us, p99 "
                     f"{lat['p99']:.0f} us, max {lat['max']:.0f} us")
    lines.append(f"n_prop: {s['nprop']}")
    if s["log"]:
        lines.append(f"log: {s['log']}")
    return "\n".join(lines)

