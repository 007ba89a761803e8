"""airspeed-fdi: airspeed-sensor fault diagnosis for small fixed-wing UAVs.

Data flows one way: telemetry -> residual generators (:class:`WindEKF`, :class:`ThrustObserver`)
-> change detectors (:class:`CauchyGLRT`) -> decision (hold, alarm, isolation, return to
normal), assembled by :class:`Diagnoser`.  The package imports nothing from FMI; the FMUs in
``fmu_src/`` are thin adapters over it.  Equation numbers refer to Hansen & Blanke,
"Diagnosis of Airspeed Measurement Faults for Unmanned Aerial Vehicles".

Public names are imported lazily (PEP 562), so ``import airspeed_fdi.glrt`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "isa_density": "airspeed_fdi.atmosphere",
    "DiagnoserConfig": "airspeed_fdi.config",
    "Diagnoser": "airspeed_fdi.diagnoser",
    "detector_statistics": "airspeed_fdi.diagnoser",
    "v2_detector_names": "airspeed_fdi.v2_channels",
    "CauchyGLRT": "airspeed_fdi.glrt",
    "cauchy_glr": "airspeed_fdi.glrt",
    "cauchy_mle": "airspeed_fdi.glrt",
    "cauchy_log_glr": "airspeed_fdi.glrt",
    "design_threshold": "airspeed_fdi.thresholds",
    "weibull_fit_ci": "airspeed_fdi.thresholds",
    "SlopeEstimator": "airspeed_fdi.reset",
    "ls_slope": "airspeed_fdi.reset",
    "r4": "airspeed_fdi.reset",
    "DecisionLogic": "airspeed_fdi.decision",
    "ChannelConfig": "airspeed_fdi.channels",
    "DetectorConfig": "airspeed_fdi.channels",
    "register_detector": "airspeed_fdi.channels",
    "register_residual": "airspeed_fdi.channels",
    "FAULT_NAMES": "airspeed_fdi.faults",
    "fault_name": "airspeed_fdi.faults",
    "rising_edges": "airspeed_fdi.faults",
    "PropellerModel": "airspeed_fdi.propeller",
    "detection_probability": "airspeed_fdi.thresholds",
    "gumbel_fit": "airspeed_fdi.thresholds",
    "weibull_fit": "airspeed_fdi.thresholds",
    "weibull_threshold": "airspeed_fdi.thresholds",
    "ThrustObserver": "airspeed_fdi.thrust_observer",
    "stability_bound": "airspeed_fdi.thrust_observer",
    "WindEKF": "airspeed_fdi.wind_ekf",
    "fit_config": "airspeed_fdi.identify",
    "fit_config_report": "airspeed_fdi.identify",
    "calibrate_config": "airspeed_fdi.identify",
    "calibrate_config_report": "airspeed_fdi.identify",
    "FitReport": "airspeed_fdi.identify",
    "CalibrationReport": "airspeed_fdi.identify",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'airspeed_fdi' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
