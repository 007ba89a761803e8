"""Campaigns: many independent simulated flights, run on Dask, to design and judge the diagnosis.

``tasks`` (what to fly) -> ``engine`` (Dask batches, resume, progress; ``store``: one
columnar file per batch) -> ``runner`` (one flight:
plant, diagnoser schemes, autopilot ``baselines`` -> small summary) -> ``calibrate``
(Weibull thresholds, Section VIII; ``tailfit``: GPD/Gumbel tail of block maxima, the v2
thresholds) / ``evaluate`` (false alarms, Table III, delays, isolation; ``levels`` and
``roc``: per turbulence level and fault family, ROC and the shipped operating point)
-> ``report`` and ``plots``.  ``cli`` adds the ``calibrate`` and ``evaluate`` commands.
"""
