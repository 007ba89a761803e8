"""Your own aircraft from its own fault-free flights: fit its model, calibrate its thresholds.

* :func:`fit_config` (:mod:`.fit`): thrust map, drag, throttle map, pitot noise and
  prewhitening from telemetry (a diagnoser v2 base: also its noise model, :mod:`.v2noise`),
  with a :class:`FitReport` (fit quality, what was assumed);
* :func:`calibrate_config` (:mod:`.calibrate`): thresholds for a stated false-alarm rate (the
  paper's gamma_i by (43)-(44); diagnoser v2's detector thresholds and hold level by the
  campaign's tail design, :mod:`.v2thresholds`), with a :class:`CalibrationReport`
  (threshold uncertainty, hours needed to show the rate).

``airspeed-fdi fit`` and ``airspeed-fdi calibrate --logs`` (:mod:`.cli`) do the same on log
files; docs/your-aircraft.md walks through it.
"""

from airspeed_fdi.identify.calibrate import (
    CalibrationReport,
    CalibrationWarning,
    calibrate_config,
    calibrate_config_report,
)
from airspeed_fdi.identify.fit import FitReport, FitWarning, fit_config, fit_config_report
from airspeed_fdi.identify.telemetry import TelemetryError

__all__ = ["CalibrationReport", "CalibrationWarning", "FitReport", "FitWarning",
           "TelemetryError", "calibrate_config", "calibrate_config_report", "fit_config",
           "fit_config_report"]
