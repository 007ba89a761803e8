"""``--via-fmu-sample K``: run K tasks through the diagnoser FMU and compare with the library.

The same telemetry goes through :class:`airspeed_fdi.Diagnoser` and through
``build/fmus/AirspeedDiagnoser.fmu`` (:func:`airspeed_fdi.cosim.trace.diagnose_trace`: the
sample time as communication step, the scheme's configuration as start values).  Compared
per task: the largest g1..g3, the Weibull fit (b_w, k_w) of the fault-free g1, and the first
alarm time.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.campaign.backend import DT, make_flight
from airspeed_fdi.campaign.tasks import FlightTask
from airspeed_fdi.cosim.trace import DIAGNOSER_FMU

DEFAULT_FMU = DIAGNOSER_FMU  #: the one default (airspeed_fdi.cosim.trace.DIAGNOSER_FMU)


def pick_sample(tasks: list[FlightTask], k: int) -> list[FlightTask]:
    """``k`` tasks spread evenly over the campaign (deterministic)."""
    if k <= 0 or not tasks:
        return []
    idx = np.unique(np.linspace(0, len(tasks) - 1, min(k, len(tasks))).round().astype(int))
    return [tasks[i] for i in idx]


def run_fmu(fmu: Path, telemetry: dict[str, np.ndarray], config: Any) -> dict[str, np.ndarray]:
    """Diagnose a telemetry trace with the FMU; arrays named as OUTPUT_NAMES, one per sample
    (:func:`airspeed_fdi.cosim.trace.diagnose_trace`, stepped with the campaign's ``DT``)."""
    from airspeed_fdi.cosim.trace import diagnose_trace

    return diagnose_trace(telemetry, DT, config, fmu)


def compare(tasks: list[FlightTask], fmu: Path = DEFAULT_FMU) -> dict[str, Any]:
    """Library and FMU statistics side by side for ``tasks`` (the first scheme of each)."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.diagnoser import Diagnoser
    from airspeed_fdi.thresholds import weibull_fit

    if not Path(fmu).exists():
        from airspeed_fdi.cli import UserError

        raise UserError(f"--via-fmu-sample: {fmu} does not exist; build it first with "
                        "`python build_fmu.py`")
    rows = []
    for task in tasks:
        name, cfg_json = task.schemes[0]
        cfg = DiagnoserConfig.from_dict(json.loads(cfg_json))
        flight = make_flight(task)
        lib = Diagnoser(cfg).run(flight.telemetry, dt=DT)
        fmu_out = run_fmu(Path(fmu), flight.telemetry, cfg)
        t = np.asarray(flight.telemetry["time"], float)
        ff = (t >= task.settle_s) & (t < (flight.onset_s or math.inf))
        row: dict[str, Any] = {"task": task.task_id, "scheme": name}
        for path, out in (("library", lib), ("fmu", fmu_out)):
            row[f"{path}_max_g"] = [float(np.max(out[g])) for g in ("g1", "g2", "g3")]
            g1 = np.asarray(out["g1"], float)[ff]
            g1 = g1[np.isfinite(g1) & (g1 > 0)]
            row[f"{path}_weibull_g1"] = (list(weibull_fit(g1)) if g1.size > 20 and np.ptp(g1)
                                         else None)
            alarm = np.asarray(out["alarm"], bool)
            row[f"{path}_first_alarm_s"] = float(t[np.argmax(alarm)]) if alarm.any() else None
        row["max_abs_diff_g1"] = float(np.max(np.abs(np.asarray(lib["g1"], float)
                                                     - np.asarray(fmu_out["g1"], float))))
        rows.append(row)
    return {"fmu": str(fmu), "tasks": rows}


def report_lines(check: dict[str, Any]) -> list[str]:
    lines = ["## Library vs FMU path", "", f"FMU: `{check['fmu']}`", "",
             "| task | max g1 lib / FMU | Weibull g1 (b, k) lib / FMU | first alarm lib / FMU "
             "[s] | max abs g1 diff |", "|---|---|---|---|---|"]
    for r in check["tasks"]:
        wl, wf = r["library_weibull_g1"], r["fmu_weibull_g1"]
        w = ("-" if wl is None or wf is None else
             f"({wl[0]:.3g}, {wl[1]:.3g}) / ({wf[0]:.3g}, {wf[1]:.3g})")
        lines.append(f"| {r['task']} | {r['library_max_g'][0]:.4g} / {r['fmu_max_g'][0]:.4g} | "
                     f"{w} | {r['library_first_alarm_s']} / {r['fmu_first_alarm_s']} | "
                     f"{r['max_abs_diff_g1']:.3g} |")
    return lines + [""]
