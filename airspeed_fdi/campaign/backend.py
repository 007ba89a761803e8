"""Where a task's telemetry comes from: the aircraft simulator or the synthetic trace.

``make_flight(task)`` returns a :class:`FlightData`: the telemetry the diagnoser sees, the
time of fault onset and (icing) of recovery, and the time control was lost, if it was.
``check_task(task)`` builds the scenario without flying it, so a campaign with an unknown
scenario key fails before any work is done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.campaign.tasks import SCENARIO_OF_KIND, FlightTask

DT = 0.1  #: telemetry sample time [s] (10 Hz, as the paper's)
#: task kind -> the plant's fault type (used when a kind has no scenario file of its own)
PLANT_FAULT_TYPE = {"h0": "none", "step": "pitot_step", "ramp": "pitot_ramp",
                    "clog": "pitot_clog", "icing": "icing", "gps_bias": "gps_bias",
                    "thrust_loss": "thrust_loss", "engine_failure": "engine_failure"}


@dataclass
class FlightData:
    """One flown task: telemetry and the truth the figures need."""

    telemetry: dict[str, np.ndarray]
    onset_s: float | None  #: fault onset T_f [s]; None for a fault-free flight
    fault_end_s: float | None  #: when the fault went away again (icing recovery) [s]
    loss_of_control_s: float | None  #: when control was lost [s], None if never
    fault_active: np.ndarray | None  #: truth per sample, if the source gives it
    #: truth per sample: inside a turbulence patch (airspeed_fdi.plant.conditions), if known
    in_patch: np.ndarray | None = None


def _overrides(task: FlightTask) -> dict[str, Any]:
    """The scenario overrides of a task, in the plant's dotted-key form."""
    o: dict[str, Any] = {"seed": task.seed, "duration_s": task.duration_s,
                         "wind.turbulence": task.turbulence}
    if task.wind_speed is not None:
        o["wind.speed"] = task.wind_speed
    if task.magnitude is not None:
        o["fault.magnitude"] = task.magnitude
    if task.rate is not None:
        o["fault.rate"] = task.rate
    if task.onset_s is not None:
        o["fault.onset_s"] = task.onset_s
    o.update(dict(task.extra))
    return o


def _file_stamps(path: Path) -> tuple[tuple[str, int, int], ...]:
    """(name, size, mtime) of a scenario file and of the model files beside its directory
    (the aircraft it names): a changed file gives a new key, so a new load."""
    files = [path, *sorted(path.parent.parent.glob("*.toml"))]
    return tuple((str(f), st.st_size, st.st_mtime_ns) for f in files
                 for st in (f.stat(),))


@lru_cache(maxsize=32)
def _loaded(path: str, stamps: tuple[tuple[str, int, int], ...]):
    """A scenario file loaded once per process and file version (the scenario is frozen:
    each task gets its own copy from ``with_overrides``); ``stamps`` is the cache key."""
    from airspeed_fdi.plant.scenario import load_scenario

    return load_scenario(path)


def plant_scenario(task: FlightTask):
    """The plant :class:`Scenario` of a task (raises ValueError on an unknown key)."""
    try:
        from airspeed_fdi.plant.scenario import SCENARIOS_DIR
    except ImportError as exc:
        raise ValueError(f"backend 'plant': the aircraft simulator is not available ({exc}); "
                         "use --backend synthetic") from exc
    path = SCENARIOS_DIR / f"{task.scenario}.toml"
    overrides = _overrides(task)
    if not path.exists():  # no file for this fault: the fault-free flight with the fault set
        base = SCENARIOS_DIR / f"{SCENARIO_OF_KIND['h0']}.toml"
        if not base.exists():
            raise ValueError(f"backend 'plant': no scenario file {path} (nor {base})")
        path = base
        overrides = {"fault.type": PLANT_FAULT_TYPE[task.kind], **overrides}
    return _loaded(str(path), _file_stamps(path)).with_overrides(overrides)


def _synthetic(task: FlightTask) -> FlightData:
    from airspeed_fdi.synthetic import synthetic_flight

    if task.kind not in ("h0", "step", "ramp"):
        raise ValueError(f"backend 'synthetic' has no {task.kind!r} fault (only h0, step, "
                         "ramp); use the plant backend")
    if task.extra:
        raise ValueError(f"backend 'synthetic': unknown scenario key(s) "
                         f"{', '.join(k for k, _ in task.extra)}")
    fault = {"h0": "none"}.get(task.kind, task.kind)
    onset = task.onset_s if task.onset_s is not None else 0.5 * task.duration_s
    kwargs: dict[str, Any] = {}
    if task.wind_speed is not None:
        kwargs["wind_speed"] = task.wind_speed
    tel = synthetic_flight(duration=task.duration_s, dt=DT, seed=task.seed, fault=fault,
                           onset=onset, magnitude=task.magnitude or 0.0, rate=task.rate,
                           **kwargs)
    truth = tel.pop("fault_value")
    tel.pop("v_air_true", None)
    return FlightData(tel, None if fault == "none" else onset, None, None, truth != 0.0)


def _first_time(time: np.ndarray, mask: np.ndarray) -> float | None:
    return float(time[np.argmax(mask)]) if np.any(mask) else None


def _plant(task: FlightTask) -> FlightData:
    from airspeed_fdi.plant import simulate_flight

    flight = simulate_flight(plant_scenario(task))
    tel = {k: np.asarray(v) for k, v in flight.telemetry.items()}
    truth = getattr(flight, "truth", {}) or {}
    t = np.asarray(tel["time"], dtype=float)
    active = truth.get("fault_active")
    active = None if active is None else np.asarray(active, dtype=bool)
    onset = fault_end = None
    if task.kind != "h0":
        onset = _first_time(t, active) if active is not None else None
        if onset is None:
            onset = task.onset_s
        if active is not None and onset is not None:
            after = (t > onset) & ~active
            fault_end = _first_time(t, after)
    loc = getattr(flight, "loss_of_control_time", None)
    loc = None if loc is None or not math.isfinite(float(loc)) else float(loc)
    patch = truth.get("in_patch")
    patch = None if patch is None else np.asarray(patch, dtype=bool)
    return FlightData(tel, onset, fault_end, loc, active, patch)


def make_flight(task: FlightTask) -> FlightData:
    """Fly one task with its backend."""
    return _synthetic(task) if task.backend == "synthetic" else _plant(task)


def check_task(task: FlightTask) -> None:
    """Raise ValueError if the task's scenario cannot be built (unknown keys, values)."""
    if task.backend == "synthetic":
        if task.kind not in ("h0", "step", "ramp") or task.extra:
            _synthetic(task.__class__(**{**task.__dict__, "duration_s": task.settle_s + 1}))
        return
    plant_scenario(task)
