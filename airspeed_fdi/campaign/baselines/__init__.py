"""Airspeed checks that autopilots already run, implemented from their documented behaviour.

* :mod:`.px4` - PX4's airspeed validator: the wind estimator's airspeed innovation, its excess
  over ``ASPD_FS_INNOV`` integrated and compared with ``ASPD_FS_INTEG``, failure declared after
  ``ASPD_FS_T_STOP``.
* :mod:`.ardupilot` - ArduPilot's ``AP_Airspeed`` health: the EKF's normalised airspeed
  innovation against ``ARSPD_WIND_GATE`` into a health probability, disable below 0.1.

Both share the small north/east wind estimator of :mod:`.wind` that keeps fusing airspeed
(subject to its own innovation gate), which is how the autopilots see the pitot.
Both only say "airspeed bad": they cannot isolate GPS or propulsion faults.
:func:`run_baselines` runs both over a whole flight in one compiled loop (:mod:`.kernel`);
:func:`run_baselines_reference` is the same with the classes called per sample.
"""

from airspeed_fdi.campaign.baselines.ardupilot import ArduPilotHealth, ArduPilotParams
from airspeed_fdi.campaign.baselines.px4 import PX4Params, PX4Validator
from airspeed_fdi.campaign.baselines.run import BASELINES, run_baselines, run_baselines_reference
from airspeed_fdi.campaign.baselines.wind import NEWindEstimator

__all__ = ["ArduPilotHealth", "ArduPilotParams", "BASELINES", "NEWindEstimator", "PX4Params",
           "PX4Validator", "run_baselines", "run_baselines_reference"]
