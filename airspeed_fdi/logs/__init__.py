"""Flight logs in, telemetry table out: PX4 ULog, ArduPilot DataFlash, MAVLink tlog, CSV.

``read_log(path)`` detects the format, reads the signals the diagnoser needs (see each
reader's table of topics), resamples them causally onto a uniform grid and reports which
topic fed which signal, the rates, the gaps and anything wrong with the file::

    from airspeed_fdi.logs import read_log
    log = read_log("flight.tlog")           # LogTelemetry
    log.telemetry["v_pitot"]                # numpy arrays, names of TELEMETRY_NAMES
    print(log.report.text())

Every read is bounded in size and time (:class:`ReadLimits`): a hostile file gives one
LogError naming it, never a hang.  ``inject`` adds the paper's faults (45)/(46) to the
logged pitot signal, ``replay`` runs the diagnoser (or its FMU) on a table;
``airspeed-fdi replay LOG`` does both from the shell.
"""

from __future__ import annotations

from airspeed_fdi.logs.bounds import ReadLimits
from airspeed_fdi.logs.reader import detect_format, read_log
from airspeed_fdi.logs.resample import clean_timestamps, resample_zoh
from airspeed_fdi.logs.table import LogError, LogTelemetry, ReadReport

__all__ = ["LogError", "LogTelemetry", "ReadLimits", "ReadReport", "clean_timestamps",
           "detect_format", "read_log", "resample_zoh"]
