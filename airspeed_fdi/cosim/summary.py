"""The one-screen summary of a co-simulation: when the fault came, when it was found, what
it was taken for, and how long the operator had before control was lost."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

FAULT_CODES = {0: "none", 1: "pitot", 2: "GPS/wind", 3: "propulsion/thrust model",
               9: "undetermined"}


@dataclass(frozen=True)
class Summary:
    """Times in seconds of flight; None where the event did not happen."""

    duration: float
    fault_onset: float | None
    first_alarm: float | None
    detection_delay: float | None  #: first alarm - onset
    fault_code_at_alarm: int | None
    fault_code_final: int
    false_alarm: bool  #: an alarm before the onset (or without a fault)
    loss_of_control: float | None
    time_left: float | None  #: loss of control - first alarm

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def _first(time: np.ndarray, flags: np.ndarray | None) -> int | None:
    if flags is None:
        return None
    idx = np.flatnonzero(np.asarray(flags, dtype=bool))
    return int(idx[0]) if idx.size else None


def summarize(columns: Mapping[str, np.ndarray]) -> Summary:
    """The summary of result ``columns`` (``time``, ``alarm``, ``fault_code``,
    ``fault_active``, ``loss_of_control``)."""
    t = np.asarray(columns["time"], dtype=float)
    k_onset = _first(t, columns.get("fault_active"))
    k_alarm = _first(t, columns.get("alarm"))
    k_loss = _first(t, columns.get("loss_of_control"))
    codes = np.asarray(columns["fault_code"]).astype(int)
    onset = float(t[k_onset]) if k_onset is not None else None
    alarm = float(t[k_alarm]) if k_alarm is not None else None
    loss = float(t[k_loss]) if k_loss is not None else None
    code_at_alarm = None
    if k_alarm is not None:  # the isolation settles within a few samples of the alarm
        after = codes[k_alarm:k_alarm + 50]
        nonzero = after[after != 0]
        code_at_alarm = int(nonzero[0]) if nonzero.size else int(after[0])
    return Summary(
        duration=float(t[-1] - t[0]), fault_onset=onset, first_alarm=alarm,
        detection_delay=(alarm - onset) if alarm is not None and onset is not None else None,
        fault_code_at_alarm=code_at_alarm, fault_code_final=int(codes[-1]),
        false_alarm=alarm is not None and (onset is None or alarm < onset),
        loss_of_control=loss,
        time_left=(loss - alarm) if loss is not None and alarm is not None else None)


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
        ("delay after onset", _s(s.detection_delay)),
        ("fault code at alarm", _code(s.fault_code_at_alarm)),
        ("fault code at end", _code(s.fault_code_final)),
        ("false alarm", "yes" if s.false_alarm else "no"),
        ("loss of control", _s(s.loss_of_control) if s.loss_of_control is not None
         else "none"),
        ("time left after alarm", _s(s.time_left)),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [title] if title else []
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)
