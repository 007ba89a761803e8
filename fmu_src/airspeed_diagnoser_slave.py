"""AirspeedDiagnoser.fmu: FMI 2.0 co-simulation adapter over :class:`airspeed_fdi.Diagnoser`.

Inputs are one telemetry sample, outputs the diagnoser's record for it (residuals R1-R3,
GLRT statistics, R4, alarm, fault code, estimates); every field of ``DiagnoserConfig`` is a
parameter whose start value is the configuration the FMU was built with
(``resources/airspeed_fdi_diagnoser_defaults.toml``, by default the calibrated Banshee
configuration models/diagnoser_banshee.toml; ``build_fmu.py --config``).  Each doStep
diagnoses the inputs set before it, with the communication step as the sample time.  The
thresholds gamma1..3, gamma_clog, hold_fraction and the v2 detectors' threshold_* are
tunable.  See fmu_src/README.md.

The GLRTs use the library's numba kernel where the host's Python can import numba and its
numpy reference otherwise (the two agree to about 1e-14 relative); the kernels are compiled
(or loaded from the user's cache) at instantiation for the start values (and again at
initialisation for parameters set to other values), never inside doStep.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import operator
from pathlib import Path

from airspeed_fdi_fmu_support import (
    GuardedSlave,
    StepRefused,
    check_interface,
    compile_off_the_call_stack,
    in_fmu,
    numba_blas_probe_without_scipy_linalg,
    register_variables,
)
from pythonfmu import DefaultExperiment, Fmi2Slave

from airspeed_fdi import __version__
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.fmi.variables import diagnoser_variables
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES

CONFIG_FIELDS = tuple(f.name for f in dataclasses.fields(DiagnoserConfig))
_INPUTS = operator.attrgetter(*INPUT_NAMES)
#: the start values, written by build_fmu.py beside the slave script
DEFAULTS_FILE = "airspeed_fdi_diagnoser_defaults.toml"
#: DefaultExperiment: fmpy's simulate_fmu doubles stepSize while (stop - start) / step >
#: 1000, so its derived output interval is 0.4 s here; the inputs being discrete, it also
#: steps to every change of an input, i.e. at each 0.1 s telemetry sample (fmu_src/README.md)
STOP_TIME = 300.1
_POSITIONAL = False  #: set at initialisation (``_positional_inputs``)


def diagnoser_class() -> type:
    """:class:`airspeed_fdi.diagnoser.Diagnoser`, imported on first use: importing it loads
    (or compiles) the numba kernels, which must not happen on pythonfmu's call stack (see
    ``compile_off_the_call_stack``), so the slave module does not import it at the top."""
    from airspeed_fdi.diagnoser import Diagnoser

    return Diagnoser


def _positional_inputs() -> bool:
    """``Diagnoser.step_values`` takes the inputs in INPUT_NAMES order, then ``dt``: the step
    can pass them by position (saves a dict and a keyword call per step)."""
    params = tuple(inspect.signature(diagnoser_class().step_values).parameters)
    return params[1:] == (*INPUT_NAMES, "dt")


def default_config(resources: str | None) -> DiagnoserConfig:
    """The configuration the FMU was built with (its parameters' start values)."""
    path = Path(resources) / DEFAULTS_FILE if resources else None
    if path is not None and path.is_file():
        return DiagnoserConfig.from_toml(path)
    return DiagnoserConfig()


def warm_up(config: DiagnoserConfig, samples: int = 60) -> None:
    """Run throw-away Diagnosers over synthetic telemetry so that numba compiles (or loads
    from its cache) every kernel a step can use, here rather than inside a doStep.

    ``settle_time = 0`` puts every sample through the GLRTs; the samples are a steady flight
    with a deterministic wobble, a constant stretch (degenerate windows) and a step.  Both
    engines run: the compiled whole-step kernel and the objects (whose GLRTs have their own
    kernel, used for a sample the compiled kernel hands back); reading a component half-way
    also exercises the switch between the two.
    """
    config = config.replace(settle_time=0.0)
    with numba_blas_probe_without_scipy_linalg():  # numba's target starts in the first step
        diagnoser_cls = diagnoser_class()
        for engine in ("auto", "reference"):
            diagnoser = diagnoser_cls(config, engine=engine)
            for k in range(samples):
                wobble = math.sin(0.7 * k) + 0.5 * math.sin(2.3 * k)
                v_pitot = 50.0 + (0.3 * wobble if k < samples // 3 else 0.0) + (
                    8.0 if k > 2 * samples // 3 else 0.0)
                diagnoser.step_values(v_pitot, 48.0 + 0.2 * wobble, 0.3, 0.05,
                                      75.0 + 0.5 * wobble, 0.05, 300.0, True, dt=0.1)
                if k == samples // 2:
                    diagnoser.logic  # noqa: B018 - the objects become current (as a tune)


def sample_time(step_size: float) -> float:
    """The communication step as the sample time, rounded to 12 significant digits: a master
    counting time in integer nanoseconds (libcosim) hands over 1e8 * 1e-9 =
    0.10000000000000002 s, which would otherwise drift from a master counting in seconds."""
    return float(f"{step_size:.12g}")


class AirspeedDiagnoser(GuardedSlave, Fmi2Slave):
    author = "airspeed-fdi"
    description = ("Airspeed-sensor fault diagnosis for small UAVs (Hansen & Blanke): wind EKF, "
                   "adaptive thrust observer, Cauchy GLRTs or the v2 matched GLRs with "
                   "floating thresholds and clog channel, isolation and return to normal")
    version = __version__
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=STOP_TIME, step_size=0.1)
    state_attributes = ("diagnoser",)
    _last_step = math.nan  #: the last communication step [s] and its sample time [s]
    _last_dt = math.nan

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        defaults = default_config(self.resources)
        register_variables(self, diagnoser_variables(defaults))
        check_interface(self)
        self.diagnoser = None  # the airspeed_fdi.diagnoser.Diagnoser, at initialisation
        self._warmed = None  #: the configuration the kernels were warmed up with
        if in_fmu(self):  # not at build time
            compile_off_the_call_stack(warm_up, defaults)
            self._warmed = defaults

    def initialize(self) -> None:
        values = {name: getattr(self, name) for name in CONFIG_FIELDS}
        try:
            config = DiagnoserConfig(**values)
        except ValueError as exc:  # the message names the parameter and the bound
            raise ValueError(f"invalid parameter: {exc}") from None
        if self._warmed is not None and config != self._warmed:
            # parameters set before initialisation (another detection scheme, other
            # channels) may call kernels the start values did not: load them now, not in
            # the first detection step (nothing is compiled when they are in the cache)
            compile_off_the_call_stack(warm_up, config)
            self._warmed = config
        global _POSITIONAL
        _POSITIONAL = _positional_inputs()
        self.diagnoser = diagnoser_class()(config)

    def tune(self, changes: dict[str, object]) -> None:
        """New thresholds (gamma_i, gamma_clog, the v2 detectors' thresholds) / hold fraction
        for the running diagnoser (checked as a whole)."""
        diagnoser = self.diagnoser
        if diagnoser is None:
            return
        try:
            config = diagnoser.config.replace(**changes)
        except ValueError as exc:
            raise ValueError(f"invalid parameter: {exc}") from None
        diagnoser.set_thresholds(config)

    def advance(self, current_time: float, step_size: float) -> None:
        if self.diagnoser is None:
            raise RuntimeError("doStep before exitInitializationMode")
        if not (step_size > 0.0 and math.isfinite(step_size)):
            raise StepRefused(f"the communication step must be a positive number of "
                              f"seconds (the sample time), got {step_size!r}")
        if step_size != self._last_step:  # the rounding of sample_time, once per step size
            self._last_step, self._last_dt = step_size, sample_time(step_size)
        if _POSITIONAL:
            values = self.diagnoser.step_values(*_INPUTS(self), self._last_dt)
        else:  # the inputs by name
            values = self.diagnoser.step_values(**dict(zip(INPUT_NAMES, _INPUTS(self),
                                                           strict=True)), dt=self._last_dt)
        self.__dict__.update(zip(OUTPUT_NAMES, values, strict=True))  # the outputs by name
