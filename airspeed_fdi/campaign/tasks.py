"""Flight tasks of a campaign: what to fly (scenario, seed, fault) and how to diagnose it.

A task is a frozen, JSON-serialisable record; its id is a hash of its content, so the same
campaign command always produces the same ids (that is what lets a killed campaign resume) and
a changed setting produces new ones (old results are never mistaken for new).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

#: fault kinds a task can carry -> the true fault class used for isolation figures
FAULT_CLASS = {
    "h0": "none",
    "step": "pitot",
    "ramp": "pitot",
    "clog": "pitot",
    "icing": "pitot",
    "gps_bias": "gps",
    "thrust_loss": "propulsion",
    "engine_failure": "propulsion",
}
#: task kind -> plant scenario name (models/scenarios/<name>.toml)
SCENARIO_OF_KIND = {
    "h0": "fault_free",
    "step": "pitot_step",
    "ramp": "pitot_ramp",
    "clog": "pitot_clog",
    "icing": "icing",
    "gps_bias": "gps_bias",
    "thrust_loss": "thrust_loss",
    "engine_failure": "engine_failure",
}
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")
BACKENDS = ("plant", "synthetic")


@dataclass(frozen=True)
class FlightTask:
    """One independent flight of a campaign.

    Attributes:
        kind: fault kind, a key of :data:`FAULT_CLASS` (``"h0"`` = fault free).
        seed: random seed of the flight (noise, turbulence).
        duration_s: flight length [s].
        turbulence: turbulence level, one of :data:`TURBULENCE_LEVELS`.
        wind_speed: mean wind [m/s] (None: the scenario's).
        magnitude: fault size (step/ramp A [m/s]; other kinds: the scenario's unit), None:
            the scenario's.
        rate: ramp slope s_r [m/s^2] (ramps only).
        onset_s: fault onset T_f [s] (None: the scenario's).
        settle_s: start-up time excluded from every figure [s].
        schemes: ``(name, DiagnoserConfig as JSON)`` pairs, each run on the same telemetry.
        backend: ``"plant"`` (airspeed_fdi.plant) or ``"synthetic"`` (airspeed_fdi.synthetic).
        keep_stats: store a decimated copy of g1..g3 (calibration input).
        extra: further scenario overrides, ``(dotted key, value)`` pairs.
        window_s: detection window: time allowed after the fault is complete [s] (see
            :meth:`complete_s`); None = until the flight's end (clog: loss of control).
    """

    kind: str
    seed: int
    duration_s: float
    turbulence: str = "moderate"
    wind_speed: float | None = None
    magnitude: float | None = None
    rate: float | None = None
    onset_s: float | None = None
    settle_s: float = 60.0
    schemes: tuple[tuple[str, str], ...] = ()
    backend: str = "plant"
    keep_stats: bool = False
    extra: tuple[tuple[str, Any], ...] = field(default=())
    window_s: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_CLASS:
            raise ValueError(f"task kind {self.kind!r} is not one of {', '.join(FAULT_CLASS)}")
        if self.turbulence not in TURBULENCE_LEVELS:
            raise ValueError(f"turbulence {self.turbulence!r} is not one of "
                             f"{', '.join(TURBULENCE_LEVELS)}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend {self.backend!r} is not one of {', '.join(BACKENDS)}")
        if not self.duration_s > self.settle_s:
            raise ValueError(f"duration_s {self.duration_s} must exceed settle_s "
                             f"{self.settle_s}")

    def complete_s(self, onset_s: float) -> float:
        """When the fault is complete [s]: the onset for steps and biases, the time its size
        is reached for ramps and growing thrust losses (magnitude / rate after onset)."""
        if self.kind in ("ramp", "thrust_loss") and self.rate and self.magnitude:
            return onset_s + float(self.magnitude) / float(self.rate)
        return onset_s

    @property
    def scenario(self) -> str:
        return SCENARIO_OF_KIND[self.kind]

    @property
    def fault_class(self) -> str:
        return FAULT_CLASS[self.kind]

    def to_json(self) -> str:
        """The task as compact, key-sorted JSON (computed once per task object)."""
        text = self.__dict__.get("_json")
        if text is None:  # a frozen dataclass: cache beside the fields, not as one
            text = json.dumps(dataclasses.asdict(self), sort_keys=True, separators=(",", ":"))
            object.__setattr__(self, "_json", text)
        return text

    @classmethod
    def from_json(cls, text: str) -> FlightTask:
        d = json.loads(text)
        d["schemes"] = tuple(tuple(s) for s in d["schemes"])
        d["extra"] = tuple(tuple(e) for e in d["extra"])
        return cls(**d)

    @property
    def task_id(self) -> str:
        """Stable id: kind plus a hash of every field."""
        task_id = self.__dict__.get("_id")
        if task_id is None:
            digest = hashlib.sha256(self.to_json().encode()).hexdigest()[:16]
            task_id = f"{self.kind}-{digest}"
            object.__setattr__(self, "_id", task_id)
        return task_id

    @property
    def hours(self) -> float:
        return self.duration_s / 3600.0


def scheme_pairs(schemes: dict[str, Any]) -> tuple[tuple[str, str], ...]:
    """``{name: DiagnoserConfig}`` -> the sorted ``(name, JSON)`` pairs a task carries."""
    return tuple((name, json.dumps(cfg.to_dict(), sort_keys=True))
                 for name, cfg in sorted(schemes.items()))
