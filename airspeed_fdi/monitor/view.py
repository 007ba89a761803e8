"""What the operator sees: a live terminal view (rich), or event lines when headless.

:func:`render` draws a :class:`Monitor`'s state: a banner (link state, alarm, fault code,
time since onset), the airspeeds, the residuals and their statistics against the
thresholds, the inputs with their age and source, and the counters of what was dropped.
:class:`TerminalView` refreshes it in place (``rich.live.Live``, refreshed by the loop, no
thread); :class:`EventPrinter` prints each event as one line (no terminal needed).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, TextIO

from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

INPUT_ROWS = ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "h_p", "alpha", "throttle")


def _num(x: Any, fmt: str = ".2f") -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return format(x, fmt) if math.isfinite(x) else "-"


def banner(mon: Any) -> Text:
    """One line: link state, stream time, alarm with fault code and time since onset."""
    state = mon.link_state
    style = {"ok": "bold green", "waiting": "yellow"}.get(state, "bold white on red")
    what = {"ok": "LINK OK", "waiting": f"WAITING FOR DATA on {mon.link.connection}",
            "lost": "LINK LOST", "stalled": "STREAM STALLED"}[state]
    if state == "lost" and mon.last_message_wall is not None:
        what += f": no message for {time.time() - mon.last_message_wall:.1f} s"
    text = Text(f" {what} ", style=style)
    row, rec = mon.last_row, mon.last_record
    if row is not None:
        text.append(f"  t = {row['time']:.1f} s  rows {mon.n_rows}")
        if row["_stale"]:
            text.append(f"  stale: {', '.join(row['_stale'])}", style="bold red")
    if mon.nprop.state == "waiting" and mon.nprop.waiting_rows:
        text.append(f"  fitting the throttle map ({mon.nprop.waiting_rows} rows, until "
                    f"t = {mon.nprop.window[1]:g} s)", style="yellow")
    if rec is not None and rec["alarm"] and mon.alarm_onset is not None:
        a = mon.alarms[-1]
        since = row["time"] - mon.alarm_onset
        text.append(f"  ALARM {a['fault']} (code {rec['fault_code']}) since {since:.1f} s "
                    f"(onset t = {mon.alarm_onset:.1f} s)", style="bold white on red")
    elif rec is not None:
        text.append("  no alarm", style="green")
    return text


def _airspeeds(rec: dict[str, Any] | None, row: dict[str, Any] | None) -> Table:
    t = Table(title="airspeeds [m/s]", expand=True)
    for name in ("pitot", "GPS + wind", "thrust", "u_hat", "wind", "pitot scale"):
        t.add_column(name, justify="right")
    if rec is not None and row is not None:
        t.add_row(_num(row["v_pitot"]), _num(rec["v_gps2air"]), _num(rec["v_thrust"]),
                  _num(rec["u_hat"]),
                  f"{_num(rec['wind_speed'], '.1f')} @ "
                  f"{_num(math.degrees(rec['wind_dir']), '.0f')} deg",
                  _num(rec["pitot_scale"], ".3f"))
    return t


def _detectors(rec: dict[str, Any] | None, mon: Any) -> Table:
    t = Table(title="residuals and GLRT statistics (42) against thresholds", expand=True)
    for name in ("", "residual [m/s]", "statistic", "threshold", "ratio", "decision"):
        t.add_column(name, justify="right")
    c = mon.config
    gammas = (c.gamma1, c.gamma2, c.gamma3)
    for i, label in enumerate(("R1 pitot-GPS", "R2 pitot-thrust", "R3 GPS-thrust"), start=1):
        if rec is None:
            t.add_row(label, "-", "-", _num(gammas[i - 1], ".4g"), "-", "-")
            continue
        g = float(rec[f"g{i}"])
        ratio = g / gammas[i - 1]
        over = bool(rec[f"d{i}"])
        bar = "#" * min(10, max(0, int(10 * ratio))) if math.isfinite(ratio) else ""
        t.add_row(label, _num(rec[f"r{i}"]), _num(g, ".4g"), _num(gammas[i - 1], ".4g"),
                  Text(f"{ratio:.2f} {bar}", style="bold red" if over else ""),
                  Text("H1" if over else "H0", style="bold red" if over else "green"))
    return t


def _inputs(mon: Any) -> Table:
    t = Table(title="inputs (stream time)", expand=True)
    for name, just in (("signal", "left"), ("value", "right"), ("age [s]", "right"),
                       ("from", "left")):
        t.add_column(name, justify=just)
    row = mon.last_row or {}
    for name in INPUT_ROWS:
        x, age = mon.table.latest(name)
        source = mon.table.source_of(name) or "-"
        if name == "n_prop" and mon.nprop.state == "map":
            source, x = "throttle map", row.get("n_prop", math.nan)
        stale = name in row.get("_stale", ())
        t.add_row(Text(name, style="bold red" if stale else ""), _num(x, ".3f"),
                  _num(age, ".2f"), source)
    return t


def _counters(mon: Any) -> Text:
    c = mon.counts()
    text = Text("messages {messages}  dropped: malformed {malformed}, unsigned {unsigned}, "
                "bad signature {bad_signature}, out of order {out_of_order}, time jumps "
                "{time_jumps}, repeated time {repeated_time}, implausible {implausible}, "
                "other system {other_system}".format(**c))
    if mon.link.last_error:
        text.append(f"\nlink error: {mon.link.last_error}", style="red")
    return text


def render(mon: Any) -> Group:
    """The whole view of one monitor's state."""
    rec = mon.last_record
    events = Text("\n".join(f"{time.strftime('%H:%M:%S', time.localtime(w))} {e}"
                            for w, e in mon.events) or "-")
    return Group(
        Panel(banner(mon), title=f"airspeed-fdi monitor  {mon.link.connection}"
              + (f"  system {mon.link.sysid}" if mon.link.sysid is not None else "")),
        _airspeeds(rec, mon.last_row), _detectors(rec, mon), _inputs(mon),
        Panel(_counters(mon), title="counters"), Panel(events, title="events"))


class TerminalView:
    """The live view in a terminal; a context manager (restores the terminal on exit)."""

    def __init__(self, console: Console | None = None) -> None:
        self.console = console or Console()
        self.live = Live(console=self.console, auto_refresh=False, transient=False)

    def __enter__(self) -> TerminalView:
        self.live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.live.__exit__(None, None, None)

    def update(self, mon: Any) -> None:
        self.live.update(render(mon), refresh=True)


class EventPrinter:
    """Headless: each new event as one line on ``stream`` (default stdout)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdout

    def __enter__(self) -> EventPrinter:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def update(self, mon: Any) -> None:
        new = mon.all_events[mon.printed_events:]
        for wall, text in new:
            stamp = time.strftime("%H:%M:%S", time.localtime(wall))
            print(f"{stamp} {text}", file=self.stream)
        mon.printed_events += len(new)
        if new:
            self.stream.flush()
