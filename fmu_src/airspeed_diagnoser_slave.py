"""AirspeedDiagnoser.fmu: FMI 2.0 co-simulation adapter over :class:`airspeed_fdi.Diagnoser`.

Inputs are one telemetry sample, outputs the diagnoser's record for it (residuals R1-R3,
GLRT statistics, R4, alarm, fault code, estimates); every field of ``DiagnoserConfig`` is a
parameter with the library default as start value.  Each doStep diagnoses the inputs set
before it, with the communication step as the sample time.  See fmu_src/README.md.

The GLRTs use the library's numba kernel where the host's Python can import numba and its
numpy reference otherwise (the two agree to about 1e-14 relative).
"""

from __future__ import annotations

import dataclasses
import operator

from airspeed_fdi_fmu_support import GuardedSlave, check_interface, register_variables
from pythonfmu import DefaultExperiment, Fmi2Slave

from airspeed_fdi import __version__
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.fmi.variables import diagnoser_variables
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

CONFIG_FIELDS = tuple(f.name for f in dataclasses.fields(DiagnoserConfig))
_INPUTS = operator.attrgetter(*INPUT_NAMES)


def sample_time(step_size: float) -> float:
    """The communication step as the sample time, rounded to 12 significant digits: a master
    counting time in integer nanoseconds (libcosim) hands over 1e8 * 1e-9 =
    0.10000000000000002 s, which would otherwise drift from a master counting in seconds."""
    return float(f"{step_size:.12g}")


class AirspeedDiagnoser(GuardedSlave, Fmi2Slave):
    author = "airspeed-fdi"
    description = ("Airspeed-sensor fault diagnosis for small UAVs (Hansen & Blanke): wind EKF, "
                   "adaptive thrust observer, Cauchy GLRTs, isolation and return to normal")
    version = __version__
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.1)
    state_attributes = ("diagnoser",)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        register_variables(self, diagnoser_variables())
        check_interface(self)
        self.diagnoser: Diagnoser | None = None

    def initialize(self) -> None:
        values = {name: getattr(self, name) for name in CONFIG_FIELDS}
        try:
            config = DiagnoserConfig(**values)
        except ValueError as exc:  # the message names the parameter
            raise ValueError(f"invalid parameter: {exc}") from None
        self.diagnoser = Diagnoser(config)

    def advance(self, current_time: float, step_size: float) -> None:
        if self.diagnoser is None:
            raise RuntimeError("doStep before exitInitializationMode")
        values = self.diagnoser.step_values(*_INPUTS(self), dt=sample_time(step_size))
        self.__dict__.update(zip(OUTPUT_NAMES, values, strict=True))  # the outputs by name
