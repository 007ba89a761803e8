"""Passthrough.fmu: the diagnoser's inputs and outputs with no computation (benchmark only).

Each doStep copies two inputs to two outputs, so its steps/s is the FMI floor of a
pythonfmu slave with this interface: what ``benchmarks/bench_fmu.py`` compares the
diagnoser's rate against.
"""

from __future__ import annotations

from airspeed_fdi_fmu_support import GuardedSlave, check_interface, register_variables
from pythonfmu import DefaultExperiment, Fmi2Slave

from airspeed_fdi.fmi.variables import passthrough_variables


class Passthrough(GuardedSlave, Fmi2Slave):
    author = "airspeed-fdi"
    description = "The AirspeedDiagnoser interface with a trivial step (benchmark reference)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.1)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        register_variables(self, passthrough_variables())
        check_interface(self)

    def advance(self, current_time: float, step_size: float) -> None:
        self.r1 = self.v_pitot
        self.input_ok = self.gps_valid
