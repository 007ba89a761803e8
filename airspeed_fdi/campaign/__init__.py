"""Campaigns: many independent simulated flights, run on Dask, to design and judge the diagnosis.

``tasks`` (what to fly) -> ``engine`` (Dask batches, resume, progress; ``store``: one
columnar file per batch) -> ``runner`` (one flight:
plant, diagnoser schemes, autopilot ``baselines`` -> small summary) -> ``calibrate``
(Weibull thresholds, Section VIII) / ``evaluate`` (false alarms, Table III, delays, isolation)
-> ``report`` and ``plots``.  ``cli`` adds the ``calibrate`` and ``evaluate`` commands.
"""
