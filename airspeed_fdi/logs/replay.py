"""Replay a telemetry table through the diagnoser (library or FMU), optionally with an
injected pitot fault, and summarise what was detected and how fast.

:func:`replay` returns a :class:`ReplayResult`; :func:`write_result` writes the result CSV
(time, the inputs as diagnosed, the injected fault f, every diagnoser output), the
paper-style figure and the summary (JSON and text) into a directory.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.faults import FAULT_NAMES, fault_name, rising_edges
from airspeed_fdi.logs.inject import FaultSpec, inject
from airspeed_fdi.logs.table import LogTelemetry, write_table_csv
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

#: signals without which the diagnoser cannot run at all
REQUIRED = ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "h_p")


class ReplayError(ValueError):
    """The table cannot be replayed (the message names the missing signal)."""


@dataclass
class ReplayResult:
    """Inputs as diagnosed, the fault added, the diagnoser's outputs and the summary."""

    inputs: dict[str, np.ndarray]
    fault_f: np.ndarray
    outputs: dict[str, np.ndarray]
    summary: dict[str, Any]
    config: Any
    fault: FaultSpec | None = None
    log: LogTelemetry | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _first(time: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(time[idx[0]]) if idx.size else None


def summarize(time: np.ndarray, outputs: dict[str, np.ndarray], config: Any,
              fault: FaultSpec | None = None) -> dict[str, Any]:
    """Alarm times, fault code, detection delay after the injected onset, per-residual
    first crossings, false alarms before the onset, thresholds and peak statistics.

    The detection delay is from the onset to the first alarm *raised* at or after it (an
    alarm still latched from before the onset does not count; it is reported).
    """
    t = np.asarray(time, dtype=float)
    alarm = np.asarray(outputs["alarm"], dtype=bool)
    code = np.asarray(outputs["fault_code"]).astype(int)
    edges = rising_edges(alarm)
    onset = fault.onset_s if fault is not None else math.inf
    gammas = (config.gamma1, config.gamma2, config.gamma3)
    s: dict[str, Any] = {
        "samples": int(t.size),
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "input_ok_fraction": float(np.mean(outputs["input_ok"])) if t.size else 0.0,
        "thresholds": {"gamma1": gammas[0], "gamma2": gammas[1], "gamma3": gammas[2],
                       "hold_fraction": config.hold_fraction},
        "alarms": [{"time_s": float(t[i]), "fault_code": int(code[i]),
                    "fault": fault_name(code[i])}
                   for i in edges],
        "normal_restored_s": [float(t[i]) for i in rising_edges(outputs["normal_restored"])],
        "detection": getattr(config, "detection", "paper"),
        "false_alarms_before_onset": int(np.count_nonzero(t[edges] < onset)),
        "fault": None,
    }
    before = t < onset
    s["peak_before_onset"] = {
        g: (float(np.nanmax(outputs[g][before])) if before.any() else None)
        for g in ("g1", "g2", "g3")}
    if fault is not None:
        after = t >= onset
        k0 = int(np.argmax(after)) if after.any() else t.size
        active = bool(k0 > 0 and alarm[k0 - 1])  # an alarm raised before the onset holds
        new = edges[edges >= k0]
        k = int(new[0]) if new.size else None
        s["fault"] = {
            "kind": fault.kind, "label": fault.label, "onset_s": fault.onset_s,
            "detected": k is not None,
            "alarm_active_at_onset": active,
            "alarm_s": None if k is None else float(t[k]),
            "delay_s": None if k is None else float(t[k]) - onset,
            "fault_code": None if k is None else int(code[k]),
            "isolated_as": None if k is None else FAULT_NAMES.get(int(code[k]), "?"),
            # Table III compares R1 and R2 separately: when each GLRT crossed its threshold
            "first_crossing_delay_s": {
                f"g{i}": (None if (c := _first(t, after & (outputs[f"g{i}"] > gammas[i - 1])))
                          is None else c - onset) for i in (1, 2, 3)},
            "hold_delay_s": (None if (h := _first(t, after & np.asarray(
                outputs["adaptation_hold"], bool))) is None else h - onset),
        }
    return s


def summary_text(s: dict[str, Any]) -> str:
    """The summary as a few human-readable lines."""
    lines = [f"{s['samples']} samples ({s['duration_s']:.1f} s), inputs usable "
             f"{100 * s['input_ok_fraction']:.1f} %"]
    th = s["thresholds"]
    if s.get("detection") == "v2":  # g_i = the channel's floated statistic over its threshold
        lines.append("detection v2: g1/2/3 are each channel's statistic over its threshold "
                     "(alarm at 1; the detectors' thresholds are in the configuration)")
    else:
        lines.append(f"thresholds gamma1/2/3 = {th['gamma1']:.4g} / {th['gamma2']:.4g} / "
                     f"{th['gamma3']:.4g}")
    if s["alarms"]:
        for a in s["alarms"]:
            lines.append(f"alarm at t = {a['time_s']:.1f} s, fault code {a['fault_code']} "
                         f"({a['fault']})")
    else:
        lines.append("no alarm")
    f = s["fault"]
    if f is not None:
        lines.append(f"injected: {f['label']}")
        if f["alarm_active_at_onset"]:
            lines.append("an alarm raised before the onset was still on at the onset")
        if f["detected"]:
            lines.append(f"detected {f['delay_s']:.1f} s after onset, isolated as "
                         f"{f['isolated_as']} (code {f['fault_code']})")
        else:
            lines.append("not detected (no alarm raised after the onset)")
        cross = ", ".join(f"{g} {'-' if d is None else f'{d:.1f} s'}"
                          for g, d in f["first_crossing_delay_s"].items())
        lines.append(f"first threshold crossing after onset: {cross}")
    # without an injected fault there is no onset: the log's alarms are false only if the
    # log is fault free, which the replay cannot know
    n = s["false_alarms_before_onset"]
    lines.append(f"false alarms before onset: {n}" if f is not None else
                 f"alarms (no fault injected: false alarms if the log is fault free): {n}")
    peak = ", ".join(f"{g} {v:.3g}" for g, v in s["peak_before_onset"].items() if v is not None)
    if peak:
        lines.append(f"peak statistics {'before onset' if f is not None else 'of the log'}: "
                     f"{peak}")
    return "\n".join(lines)


def check_replayable(log: LogTelemetry) -> None:
    """ReplayError naming every required signal the table does not have."""
    tel = log.telemetry
    missing = [n for n in REQUIRED if not np.isfinite(np.asarray(tel[n], float)).any()]
    if missing:
        why = {"n_prop": " (no rpm, and no throttle to derive it from)"}
        detail = ", ".join(f"{n}{why.get(n, '')}" for n in missing)
        raise ReplayError(f"{log.report.path}: cannot replay: no usable {detail} in the log")


def replay(log: LogTelemetry, config: Any = None, fault: FaultSpec | None = None,
           via_fmu: bool = False, fmu_path: str | Path | None = None,
           input_csv: str | Path | None = None) -> ReplayResult:
    """Diagnose a telemetry table, with ``fault`` added to its pitot signal if given.

    ``via_fmu`` runs the diagnoser FMU through fmpy instead of the library
    (:mod:`airspeed_fdi.logs.fmu`).  Raises :class:`ReplayError` when a required signal is
    missing, :class:`airspeed_fdi.logs.fmu.FmuUnavailable` when the FMU cannot run.
    """
    from airspeed_fdi.config import DiagnoserConfig

    config = config if config is not None else DiagnoserConfig()
    check_replayable(log)
    tel = log.telemetry
    if fault is not None:
        if fault.onset_s > float(tel["time"][-1]):
            raise ReplayError(f"fault onset {fault.onset_s:g} s is after the end of the log "
                              f"({float(tel['time'][-1]):.1f} s)")
        tel, f = inject(tel, fault)
    else:
        f = np.zeros(len(tel["time"]))
    inputs = {"time": tel["time"], **{k: tel[k] for k in INPUT_NAMES}}
    if via_fmu:
        from airspeed_fdi.logs.fmu import DEFAULT_FMU, run_fmu

        out = run_fmu(inputs, log.dt, config, fmu_path or DEFAULT_FMU, input_csv)
    else:
        from airspeed_fdi.diagnoser import Diagnoser

        out = Diagnoser(config).run(inputs, dt=log.dt)
    summary = summarize(tel["time"], out, config, fault)
    summary["engine"] = "fmu" if via_fmu else "library"
    summary["log"] = {"path": log.report.path, "format": log.report.format,
                      "nprop_from_throttle": log.report.nprop_from_throttle,
                      "alpha_logged": log.report.alpha_logged}
    return ReplayResult(dict(inputs, throttle=tel["throttle"]), f, out, summary, config,
                        fault, log)


def write_result(result: ReplayResult, out_dir: str | Path, stem: str = "replay",
                 plot: bool = True) -> dict[str, Path]:
    """Write ``<stem>.csv``, ``<stem>.png``, ``<stem>_summary.json`` and ``.txt``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = {"time": result.inputs["time"]}
    cols.update({k: v for k, v in result.inputs.items() if k != "time"})
    cols["fault_f"] = result.fault_f
    cols.update({k: result.outputs[k] for k in OUTPUT_NAMES})
    target = out_dir / f"{stem}.csv"
    if result.log is not None and target.resolve() == Path(result.log.report.path).resolve():
        raise ReplayError(f"{target}: the result would overwrite the log; choose another "
                          "output directory or name")
    paths = {"csv": write_table_csv(target, cols)}
    paths["json"] = out_dir / f"{stem}_summary.json"
    paths["json"].write_text(json.dumps(result.summary, indent=2) + "\n")
    paths["txt"] = out_dir / f"{stem}_summary.txt"
    paths["txt"].write_text(summary_text(result.summary) + "\n")
    if plot:
        from airspeed_fdi.logs.plot import plot_replay

        paths["png"] = plot_replay(result, out_dir / f"{stem}.png")
    return paths
