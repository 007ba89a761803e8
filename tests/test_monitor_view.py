"""The monitor's view (rich) and headless event lines, fed messages directly (no socket
traffic, no terminal)."""

import io

import pytest
from monitor_helpers import make_tlog, tlog_messages
from rich.console import Console

from airspeed_fdi.monitor import Link, Monitor
from airspeed_fdi.monitor.view import EventPrinter, render


@pytest.fixture(scope="module")
def diagnosed(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    mon = Monitor(Link("udpin:127.0.0.1:0"), log_path=d / "v.csv")
    for m in tlog_messages(make_tlog(d / "f.tlog")):
        mon.handle(m)
    mon.last_message_wall = mon.first_message_wall = mon.last_progress_wall
    mon.check_link()
    yield mon
    mon.close()


def _text(mon) -> str:
    console = Console(file=io.StringIO(), width=140, force_terminal=False)
    console.print(render(mon))
    return console.file.getvalue()


def test_view_shows_alarm_code_onset_statistics_and_inputs(diagnosed):
    text = _text(diagnosed)
    onset = diagnosed.alarms[0]["time_s"]
    assert "LINK OK" in text and "ALARM pitot (code 1) since" in text
    assert f"(onset t = {onset:.1f} s)" in text
    assert "R2 pitot-thrust" in text and "H1" in text  # a statistic over its threshold
    assert "VFR_HUD.airspeed" in text and "RPM.rpm1" in text
    assert "malformed 0" in text


def test_view_flags_a_lost_link(diagnosed):
    diagnosed.check_link(now=diagnosed.last_message_wall + 10.0)
    text = _text(diagnosed)
    assert "LINK LOST: no message for" in text
    diagnosed.check_link(now=diagnosed.last_message_wall)
    assert diagnosed.link_state == "ok"


def test_headless_printer_prints_each_event_once(diagnosed):
    out = io.StringIO()
    printer = EventPrinter(out)
    printer.update(diagnosed)
    printer.update(diagnosed)
    lines = out.getvalue().splitlines()
    assert sum("ALARM pitot (fault code 1)" in line for line in lines) == 1
    assert len(lines) == len(diagnosed.all_events)
