"""Live resampling: MAVLink messages in, uniform telemetry rows out, causally.

The streaming twin of :func:`airspeed_fdi.logs.table.build_table` on a tlog: the same
message -> signal table (:data:`airspeed_fdi.logs.tlog.SIGNAL_SOURCES`, each signal from the
most preferred message seen so far), the same zero-order hold
(:class:`airspeed_fdi.logs.resample.CausalHold`, the streaming form of ``resample_zoh``),
the same hold limits, credible ranges and GPS freshness rule, on the grid
``t0 + k / rate`` where ``t0`` is the first airspeed sample.

Time is the stream's clock (:class:`StreamClock`, from ``time_boot_ms``).  A message without
a time of its own (VFR_HUD, RPM, ESC_TELEMETRY_1_TO_4, and GPS_RAW_INT / AOA_SSA, whose
``time_usec`` may be UTC or boot time) takes the time of the next message that has one:
the value is never used before a later stamped message has arrived.  Row ``k`` is final,
and returned, once a message stamped later than its grid time (plus the 1 us slack of
``resample_zoh``) arrives.  Fed a tlog's messages in order, the rows equal ``read_log``'s
table (tested).

Differences with the offline table, all where the offline one looks at the whole log: the
hold limit uses the median period of the last :data:`RATE_WINDOW` samples, not of the log;
a preferred message that appears late takes over from then on; before the first GPS sample,
speed and course are 0 with ``gps_valid`` false (offline: NaN when the log has no GPS at
all); alpha is 0 until AOA_SSA is seen.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from airspeed_fdi.logs.resample import TIME_SLACK_S, CausalHold
from airspeed_fdi.logs.table import GPS_SIGNALS, HOLD_LIMIT_S, HOLD_PERIODS, PLAUSIBLE
from airspeed_fdi.logs.tlog import SIGNAL_SOURCES
from airspeed_fdi.logs.units import wrap_pi
from airspeed_fdi.monitor.clock import StreamClock

RATE_WINDOW = 15  #: source periods over which the median period is taken
#: signals the diagnoser cannot run without (as airspeed_fdi.logs.replay.REQUIRED)
REQUIRED = ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "h_p")


class _Source:
    """One signal from one message: its hold, its recent periods and its hold limit."""

    __slots__ = ("signal", "rank", "spec", "hold", "periods", "base_limit", "_limit")

    def __init__(self, signal: str, rank: int, spec: Any, base_limit: float) -> None:
        self.signal, self.rank, self.spec = signal, rank, spec
        self.hold = CausalHold()
        self.periods: deque[float] = deque(maxlen=RATE_WINDOW)
        self.base_limit = base_limit
        self._limit: float | None = base_limit

    def push(self, t: float, x: float) -> bool:
        last = self.hold.t
        if not self.hold.push(t, x):
            return False
        if last > -math.inf:
            self.periods.append(t - last)
            self._limit = None
        return True

    @property
    def limit(self) -> float:
        """max(base limit, HOLD_PERIODS median periods) [s], as build_table's."""
        if self._limit is None:
            p = sorted(self.periods)
            n = len(p)
            median = p[n // 2] if n % 2 else 0.5 * (p[n // 2 - 1] + p[n // 2])
            self._limit = max(self.base_limit, HOLD_PERIODS * median) if median > 0 \
                else self.base_limit
        return self._limit


class LiveTable:
    """Rows of the telemetry table (names of ``airspeed_fdi.signals.TELEMETRY_NAMES``) from
    live messages.

    ``push(msg)`` takes one decoded pymavlink message of the vehicle and returns the rows it
    made final (often none, sometimes several after a gap); each row is a dict of the
    telemetry names plus ``"_stale"``: the required signals that had no valid value.
    """

    def __init__(self, rate_hz: float = 10.0, hold_limits: dict[str, float] | None = None,
                 clock: StreamClock | None = None) -> None:
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate_hz: must be a positive number of Hz, got {rate_hz!r}")
        self.rate_hz = float(rate_hz)
        limits = dict(HOLD_LIMIT_S)
        limits.update(hold_limits or {})
        self.clock = clock or StreamClock()
        self.sources: dict[str, list[_Source]] = {}
        self.by_message: dict[str, list[_Source]] = {}
        for signal, specs in SIGNAL_SOURCES.items():
            for rank, spec in enumerate(specs):
                src = _Source(signal, rank, spec, limits.get(signal, 1.0))
                self.sources.setdefault(signal, []).append(src)
                self.by_message.setdefault(spec.message, []).append(src)
        self.best: dict[str, _Source] = {}  #: signal -> preferred source seen so far
        self.t0: float | None = None  #: stream time of the first airspeed sample [s]
        self.k = 0  #: index of the next row
        self._pending: dict[str, Any] = {}
        self.n_implausible: dict[str, int] = {}
        self.n_bad_value = 0  #: fields that could not be converted
        self.last_time: float | None = None  #: stream time of the newest stamped message

    # ------------------------------------------------------------------ input
    def push(self, msg: Any) -> list[dict[str, Any]]:
        """Take one message; return the rows made final by it."""
        name = msg.get_type()
        t_ms = getattr(msg, "time_boot_ms", None)
        if t_ms is None:
            if name in self.by_message:
                self._pending[name] = msg  # waits for the next stamped message's time
            return []
        t = self.clock.stamp(t_ms * 1e-3)
        if t is None:
            return []  # refused by the clock (counted there)
        self.last_time = t
        rows = self._advance(t) if self.t0 is not None else []
        if self._pending:
            for m in self._pending.values():
                self._apply(m, t)
            self._pending.clear()
        if name in self.by_message:
            self._apply(msg, t)
        return rows

    def finish(self) -> list[dict[str, Any]]:
        """The rows up to the newest stamped message (end of the stream)."""
        if self._pending and self.last_time is not None:
            for m in self._pending.values():
                self._apply(m, self.last_time)
            self._pending.clear()
        if self.t0 is None or self.last_time is None:
            return []
        return self._advance(self.last_time + 2 * TIME_SLACK_S)

    def _apply(self, msg: Any, t: float) -> None:
        for src in self.by_message[msg.get_type()]:
            try:
                x = src.spec.value_of(msg)
            except (TypeError, ValueError, AttributeError, OverflowError):
                self.n_bad_value += 1
                continue
            signal = src.signal
            if signal == "psi_gps":
                x = float(wrap_pi(x))
            lo_hi = PLAUSIBLE.get(signal)
            if lo_hi is not None and not lo_hi[0] <= x <= lo_hi[1] and math.isfinite(x):
                self.n_implausible[signal] = self.n_implausible.get(signal, 0) + 1
                x = math.nan
            if not src.push(t, x):
                continue
            best = self.best.get(signal)
            if best is None or src.rank < best.rank:
                self.best[signal] = src
            if signal == "v_pitot" and self.t0 is None:
                self.t0 = t

    # ------------------------------------------------------------------ output
    def grid_time(self, k: int) -> float:
        """Stream time of row ``k`` [s] (as build_table: t0 + round(k / rate, 9))."""
        return self.t0 + round(k / self.rate_hz, 9)

    def _advance(self, t: float) -> list[dict[str, Any]]:
        rows = []
        while True:
            g = self.grid_time(self.k)
            if not g < t - TIME_SLACK_S:
                return rows
            rows.append(self._row(self.k, g))
            self.k += 1

    def _value(self, signal: str, g: float) -> tuple[float, float, float]:
        """(held value, age, hold limit) of ``signal`` at grid time ``g``."""
        src = self.best.get(signal)
        if src is None:
            return math.nan, math.inf, math.inf
        x, age = src.hold.sample(g)
        return x, age, src.limit

    def _row(self, k: int, g: float) -> dict[str, Any]:
        row: dict[str, Any] = {"time": round(k / self.rate_hz, 9)}
        gps_fresh = True
        for signal in GPS_SIGNALS:
            x, age, limit = self._value(signal, g)
            gps_fresh = gps_fresh and signal in self.best and age <= limit
            row[signal] = x if math.isfinite(x) else 0.0  # hold the last fix, flag it stale
        for signal in ("v_pitot", "theta", "n_prop", "h_p", "throttle"):
            x, age, limit = self._value(signal, g)
            row[signal] = x if age <= limit else math.nan
        if "alpha" in self.best:
            x, age, limit = self._value("alpha", g)
            row["alpha"] = x if age <= limit else math.nan
        else:
            row["alpha"] = 0.0
        if "gps_valid" in self.best:
            x, age, limit = self._value("gps_valid", g)
            fix_ok = age <= limit and x > 0.5
        else:
            fix_ok = True
        row["gps_valid"] = bool(gps_fresh and fix_ok)
        row["_stale"] = [s for s in REQUIRED if not math.isfinite(row[s])
                         or (s in GPS_SIGNALS and not gps_fresh)]
        return row

    def source_of(self, signal: str) -> str | None:
        """The message.field feeding ``signal`` now (None: not seen yet)."""
        src = self.best.get(signal)
        return None if src is None else src.spec.source

    def latest(self, signal: str) -> tuple[float, float]:
        """(newest value, its age on the stream clock [s]) of ``signal``."""
        src = self.best.get(signal)
        if src is None or self.last_time is None:
            return math.nan, math.inf
        return src.hold.x, max(self.last_time - src.hold.t, 0.0)

