"""Campaigns: many independent simulated flights, run on Dask, to design and judge the diagnosis.

``tasks`` (what to fly) -> ``engine`` (Dask, resume, progress) -> ``runner`` (one flight:
plant, diagnoser schemes, autopilot ``baselines`` -> small summary) -> ``calibrate``
(Weibull thresholds, Section VIII) / ``evaluate`` (false alarms, Table III, delays, isolation)
-> ``report`` and ``plots``.  ``cli`` adds the ``calibrate`` and ``evaluate`` commands.
"""
