"""Aircraft simulator of the Banshee flights: ``airspeed_fdi.plant``.

A 3-DOF point mass with a roll loop (airframe), non-linear propeller and engine
(propulsion), mean wind + Dryden turbulence + gusts (wind), the Banshee-like autopilot that
holds airspeed with throttle on the pitot reading (autopilot), sampled sensors (sensors) and
faults (faults), loaded from TOML (scenario) and run by :class:`AircraftSim` /
:func:`simulate_flight` (flight; the whole flight in one compiled loop, kernel) and its
reference :func:`simulate_flight_steps`; where a flight's turbulence patches are and masks
inside/outside them for evaluations (conditions: :func:`patch_masks`). Parameters live in
``models/``; equations and the I/O table are in ``models/README.md``.
"""

from airspeed_fdi.plant.conditions import PatchMasks, patch_intervals, patch_masks
from airspeed_fdi.plant.flight import AircraftSim, Flight, simulate_flight, simulate_flight_steps
from airspeed_fdi.plant.scenario import (
                                         MODELS_DIR,
                                         SCENARIOS_DIR,
                                         AircraftModel,
                                         Scenario,
                                         load_aircraft,
                                         load_scenario,
                                         scenario_paths,
)

__all__ = ["AircraftModel", "AircraftSim", "Flight", "MODELS_DIR", "PatchMasks",
           "SCENARIOS_DIR", "Scenario", "load_aircraft", "load_scenario", "patch_intervals",
           "patch_masks", "scenario_paths", "simulate_flight", "simulate_flight_steps"]
