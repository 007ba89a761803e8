"""The one-screen summary of a co-simulation: when the fault came, when it was found, what
it was taken for, and how long the operator had before control was lost."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from airspeed_fdi.faults import FAULT_NAMES as FAULT_CODES  # the old name, kept
from airspeed_fdi.faults import rising_edges


@dataclass(frozen=True)
class Summary:
    """Times in seconds of flight; None where the event did not happen.  Times are those of
    the communication points where the FMU outputs show the event (the diagnoser's record of
    the sample taken at t_k is output at t_k+1)."""

    duration: float
    fault_onset: float | None
    first_alarm: float | None  #: first alarm of the flight, false or not
    false_alarms: int  #: alarms raised before the onset (all of them without a fault)
    detection: float | None  #: first alarm raised at or after the onset
    alarm_on_at_onset: float | None  #: when the alarm still on at the onset was raised
    detection_delay: float | None  #: detection - onset
    fault_code_at_detection: int | None
    fault_code_final: int
    loss_of_control: float | None
    time_left: float | None  #: loss of control - detection

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def summarize(columns: Mapping[str, np.ndarray]) -> Summary:
    """The summary of result ``columns`` (``time``, ``alarm``, ``fault_code``,
    ``fault_active``, ``loss_of_control``)."""
    t = np.asarray(columns["time"], dtype=float)
    alarm = np.asarray(columns["alarm"], dtype=bool)
    codes = np.asarray(columns["fault_code"]).astype(int)
    fault = np.asarray(columns.get("fault_active", np.zeros(t.size)), dtype=bool)
    loss = np.asarray(columns.get("loss_of_control", np.zeros(t.size)), dtype=bool)
    rising = rising_edges(alarm)
    k_onset = int(np.flatnonzero(fault)[0]) if fault.any() else None
    onset = float(t[k_onset]) if k_onset is not None else None
    false_alarms = int(np.sum(t[rising] < onset)) if onset is not None else int(rising.size)
    detection = code = on_at_onset = None
    if k_onset is not None:
        if alarm[k_onset]:
            on_at_onset = float(t[rising[rising <= k_onset][-1]])
        after = rising[rising > k_onset] if alarm[k_onset] else rising[rising >= k_onset]
        if after.size:
            k = int(after[0])
            detection = float(t[k])
            window = codes[k:k + 50]  # the isolation settles within a few samples
            code = int(window[window != 0][0]) if np.any(window != 0) else int(window[0])
    k_loss = int(np.flatnonzero(loss)[0]) if loss.any() else None
    loss_t = float(t[k_loss]) if k_loss is not None else None
    return Summary(
        duration=float(t[-1] - t[0]), fault_onset=onset,
        first_alarm=float(t[rising[0]]) if rising.size else None, false_alarms=false_alarms,
        detection=detection, alarm_on_at_onset=on_at_onset,
        detection_delay=detection - onset if detection is not None else None,
        fault_code_at_detection=code, fault_code_final=int(codes[-1]),
        loss_of_control=loss_t,
        time_left=loss_t - detection if loss_t is not None and detection is not None
        else None)


def _s(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} s"


def _code(code: int | None) -> str:
    return "-" if code is None else f"{code} ({FAULT_CODES.get(code, '?')})"


def format_summary(s: Summary, title: str = "") -> str:
    """The summary as a few aligned lines of text."""
    rows = [
        ("flight", _s(s.duration)),
        ("fault onset (truth)", _s(s.fault_onset) if s.fault_onset is not None
         else "no fault"),
        ("first alarm", _s(s.first_alarm) if s.first_alarm is not None else "no alarm"),
        ("false alarms", f"{s.false_alarms}" + (" (before the onset)"
                                                if s.fault_onset is not None else "")),
        ("alarm after onset", _s(s.detection) if s.detection is not None
         else ("none" if s.fault_onset is not None else "-")),
        *([("alarm on at onset", f"yes, raised at {s.alarm_on_at_onset:.1f} s")]
          if s.alarm_on_at_onset is not None else []),
        ("delay after onset", _s(s.detection_delay)),
        ("fault code at alarm", _code(s.fault_code_at_detection)),
        ("fault code at end", _code(s.fault_code_final)),
        ("loss of control", _s(s.loss_of_control) if s.loss_of_control is not None
         else "none"),
        ("time left after alarm", _s(s.time_left)),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [title] if title else []
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)
