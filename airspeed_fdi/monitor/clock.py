"""The stream's clock: the autopilot's ``time_boot_ms``, kept monotone.

A live MAVLink stream carries its own time in the messages that have ``time_boot_ms``
(ATTITUDE, GLOBAL_POSITION_INT, SCALED_PRESSURE, SYSTEM_TIME, ...).  The monitor's clock
follows it, so that resampling does not depend on when packets arrive.  A time behind the
clock (a reordered or replayed packet) or more than ``max_jump_s`` ahead of it (a corrupt
stamp) is refused and counted; when ``confirm`` consecutive refused stamps agree with one
another (an autopilot reboot, a long outage), the clock continues from where it was on the
new time base (counted as a re-anchor), instead of stalling for ever.
"""

from __future__ import annotations


class StreamClock:
    """Monotone stream time [s] from message stamps [s]; see the module docstring."""

    def __init__(self, max_jump_s: float = 60.0, confirm: int = 5) -> None:
        self.max_jump_s = max_jump_s
        self.confirm = confirm
        self.offset = 0.0  #: stream time minus message stamp [s]
        self.now: float | None = None  #: stream time of the newest accepted stamp [s]
        self.n_out_of_order = 0  #: stamps refused for being behind the clock
        self.n_jumps = 0  #: stamps refused for being too far ahead
        self.n_reanchored = 0  #: new time bases adopted
        self._pending: list[float] = []

    def stamp(self, t_msg: float) -> float | None:
        """Stream time [s] of a message stamped ``t_msg`` [s], or None (refused)."""
        t = t_msg + self.offset
        now = self.now
        if now is None:
            self.now = t
            return t
        if now <= t <= now + self.max_jump_s:
            self.now = t
            if self._pending:
                self._pending.clear()
            return t
        if t < now:
            self.n_out_of_order += 1
        else:
            self.n_jumps += 1
        p = self._pending
        if p and 0.0 <= t_msg - p[-1] <= self.max_jump_s:
            p.append(t_msg)
        else:
            p[:] = [t_msg]
        if len(p) < self.confirm:
            return None
        self.offset = now - t_msg  # continue on the new time base from the current time
        self.n_reanchored += 1
        p.clear()
        return now
