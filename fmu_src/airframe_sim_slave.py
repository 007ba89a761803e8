"""AirframeSim.fmu: FMI 2.0 co-simulation adapter over :class:`airspeed_fdi.plant.AircraftSim`
(its compiled step, :class:`~airspeed_fdi.plant.compiled_sim.CompiledAircraftSim`, with numba).

Its parameters are the scalar fields of a scenario's [flight] [wind] [autopilot] [fault]
tables, named ``table.field`` (the scenario's override keys), plus ``aircraft``, a model
bundled in the FMU.  Each doStep advances exactly one telemetry sample: the communication
step must equal ``flight.sample_time_s`` (another step is refused with fmi2Error).  The
outputs carry the telemetry under the diagnoser's input names, the throttle and the truth.
See fmu_src/README.md.
"""

from __future__ import annotations

import operator
from pathlib import Path
from typing import Any

from airspeed_fdi_fmu_support import (
    GuardedSlave,
    StepRefused,
    check_interface,
    compile_off_the_call_stack,
    in_fmu,
    register_variables,
)
from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from airspeed_fdi import __version__
from airspeed_fdi.fmi.variables import airframe_io, airframe_parameters
from airspeed_fdi.plant.scenario import Scenario

PARAMETERS = airframe_parameters()
OUTPUTS = tuple(v.name for v in airframe_io() if v.causality == "output")
STEP_TOLERANCE = 1e-9  # relative mismatch allowed between the step and the sample time
#: the outputs a sample carries (all but loss_of_control)
SAMPLE_OUTPUTS = tuple(name for name in OUTPUTS if name != "loss_of_control")


def scenario_from_parameters(values: dict[str, Any],
                             models_dir: Path | None = None) -> Scenario:
    """The scenario the parameter values describe (ValueError names a bad parameter);
    the aircraft model is read from ``models_dir`` (this FMU's ``resources/models``)."""
    data: dict[str, Any] = {"name": "AirframeSim", "aircraft": values["aircraft"]}
    for v in PARAMETERS:
        if "." not in v.name:
            continue
        table, field = v.name.split(".")
        value = values[v.name]
        if v.items:  # a coded choice
            value = v.item_name(value)
        data.setdefault(table, {})[field] = value
    return Scenario.from_dict(data, source="AirframeSim parameters", models_dir=models_dir)


def make_sim(scenario: Scenario) -> Any:
    """The step-able flight: :class:`CompiledAircraftSim` (each step one compiled call,
    bit-identical to :class:`AircraftSim`, several times faster) when the scenario's backend
    resolves to numba, else the :class:`AircraftSim` step loop (a host without numba)."""
    from airspeed_fdi.plant import backend
    from airspeed_fdi.plant.flight import AircraftSim

    if backend.resolve(scenario.flight.backend) == "numba":
        from airspeed_fdi.plant.compiled_sim import CompiledAircraftSim

        return CompiledAircraftSim(scenario)
    return AircraftSim(scenario)


def sample_picker(sim: Any) -> Any:
    """For a sim with ``advance_sample``/``sample_values`` (:class:`CompiledAircraftSim`):
    the function picking :data:`SAMPLE_OUTPUTS` from ``sample_values()``; else None."""
    keys = getattr(sim, "SAMPLE_VALUE_KEYS", None)
    if keys is None:
        return None
    return operator.itemgetter(*(keys.index(name) for name in SAMPLE_OUTPUTS))


def warm_up(models_dir: Path | None = None) -> None:
    """Two samples of a default flight: numba compiles (or loads from the kernel cache,
    ``airspeed_fdi/_numba_cache.py``, keyed by the content of the plant's sources) the
    dynamics a step runs."""
    try:
        import numba  # noqa: F401
    except ImportError:
        pass  # the plant's Python backend: nothing to compile
    else:
        from airspeed_fdi import _numba_cache

        _numba_cache.install()  # before the plant's functions are compiled
    sim = make_sim(scenario_from_parameters({v.name: v.start for v in PARAMETERS},
                                            models_dir))
    sim.step(True)
    sim.step(False)


class AirframeSim(GuardedSlave, Fmi2Slave):
    author = "airspeed-fdi"
    description = ("Fixed-wing UAV (Banshee-class) flight simulation: 6-DOF-reduced dynamics, "
                   "autopilot, wind and turbulence, sensors and injected faults")
    version = __version__
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.1)
    state_attributes = ("sim",)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        register_variables(self, PARAMETERS + airframe_io())
        check_interface(self)
        self.sim = None  # the airspeed_fdi.plant.flight.AircraftSim, at initialisation
        self._pick = None  # sample_picker(self.sim)
        if in_fmu(self):  # compile (or load) the numba dynamics now, not in the first doStep
            compile_off_the_call_stack(self._warm_up)

    def _warm_up(self) -> None:
        warm_up(self._models_dir())

    def _models_dir(self) -> Path | None:
        """This FMU's own aircraft models: the plant's default folder is beside the
        ``airspeed_fdi`` package that was imported first in the process, which may be
        another (since deleted) extraction of this FMU."""
        if not self.resources:
            return None
        path = Path(self.resources) / "models"
        return path if path.is_dir() else None

    def initialize(self) -> None:
        scenario = scenario_from_parameters({v.name: getattr(self, v.name) for v in PARAMETERS},
                                            self._models_dir())
        self.sim = make_sim(scenario)
        self._pick = sample_picker(self.sim)
        self._publish(self.sim.sample)

    def advance(self, current_time: float, step_size: float) -> None:
        sim = self.sim
        if sim is None:
            raise RuntimeError("doStep before exitInitializationMode")
        if not abs(step_size - sim.sample_time) <= STEP_TOLERANCE * sim.sample_time:
            raise StepRefused(f"communication step {step_size!r} s: AirframeSim advances one "
                             f"telemetry sample per step, flight.sample_time_s = "
                             f"{sim.sample_time!r} s")
        if not sim.done:  # after the end of the flight or a loss of control: hold
            if self._pick is not None:  # compiled: the outputs without the sample dict
                if sim.advance_sample(bool(self.speed_hold_enable)):
                    self._publish_values(self._pick(sim.sample_values()))
                self.loss_of_control = sim.loss_of_control_reason is not None
            else:
                self._publish(sim.step(bool(self.speed_hold_enable)))
            if sim.loss_of_control_reason is not None:
                self.log(f"control lost at t = {sim.loss_of_control_time:g} s: "
                         f"{sim.loss_of_control_reason}; the outputs hold the last sample",
                         Fmi2Status.warning)

    def _publish(self, sample: dict[str, Any]) -> None:
        for name in OUTPUTS:
            if name == "loss_of_control":
                self.loss_of_control = self.sim.loss_of_control_reason is not None
            else:
                setattr(self, name, sample[name])

    def _publish_values(self, values: tuple[float, ...]) -> None:
        """:data:`SAMPLE_OUTPUTS` from :meth:`CompiledAircraftSim.sample_values` (the values
        the sample dict holds; its Booleans are the floats compared with 0.0)."""
        outputs = self.__dict__
        outputs.update(zip(SAMPLE_OUTPUTS, values, strict=True))
        outputs["gps_valid"] = outputs["gps_valid"] != 0.0
        outputs["fault_active"] = outputs["fault_active"] != 0.0
