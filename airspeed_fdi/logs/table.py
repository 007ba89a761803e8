"""The telemetry table every reader produces, the report of what fed it, and its assembly.

A reader turns a log into :class:`Stream` s (one irregular time series per telemetry signal,
already in SI units, each naming the topic/field it came from).  :func:`build_table`
resamples them causally onto a uniform grid (:func:`resample_zoh`), applies the hold limits
(a GPS gap clears ``gps_valid``, any other gap leaves NaN, which the diagnoser skips), checks
physical plausibility in one place (:data:`PLAUSIBLE`) and writes a :class:`ReadReport`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from airspeed_fdi.logs.resample import clean_timestamps, find_gaps, resample_zoh
from airspeed_fdi.logs.units import wrap_pi
from airspeed_fdi.signals import BY_NAME, TELEMETRY_NAMES

DEFAULT_RATE_HZ = 10.0

#: default hold limit per signal [s]: a value older than this is not used
HOLD_LIMIT_S: dict[str, float] = {
    "v_pitot": 0.5, "v_gps": 1.0, "psi_gps": 1.0, "theta": 0.5, "n_prop": 1.0,
    "alpha": 1.0, "h_p": 2.0, "throttle": 1.0, "gps_valid": 1.0,
}
#: a hold limit is never shorter than this many median source periods
HOLD_PERIODS = 2.5

#: credible range of each signal (SI).  Samples outside are dropped with a warning; when
#: most samples are outside, the unit is wrong and reading stops with an error.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "v_pitot": (-20.0, 150.0), "v_gps": (0.0, 150.0), "psi_gps": (-2 * math.pi, 2 * math.pi),
    "theta": (-math.pi / 2, math.pi / 2), "alpha": (-math.pi / 2, math.pi / 2),
    "n_prop": (0.0, 2000.0), "h_p": (-1000.0, 20000.0), "throttle": (-0.05, 1.05),
}
#: hints printed when a signal's unit looks wrong
UNIT_HINT: dict[str, str] = {
    "v_pitot": "cm/s, km/h or knots instead of m/s?", "v_gps": "cm/s, km/h or knots?",
    "psi_gps": "degrees instead of rad?", "theta": "degrees instead of rad?",
    "alpha": "degrees instead of rad?", "n_prop": "rpm instead of rev/s?",
    "h_p": "ft or cm instead of m?", "throttle": "percent instead of 0..1?",
}
GPS_SIGNALS = ("v_gps", "psi_gps")
#: largest table a log may give (2 million rows: 55 h at 10 Hz, 160 MB); a longer time
#: span means corrupt timestamps, and is an error rather than an out-of-memory crash
MAX_TABLE_ROWS = 2_000_000


class LogError(ValueError):
    """A log that cannot be used; the message names the problem and the place in the file.

    ``partial`` holds what could be read (a :class:`LogTelemetry`) when anything could.
    """

    def __init__(self, message: str, partial: LogTelemetry | None = None) -> None:
        super().__init__(message)
        self.partial = partial


@dataclass
class Stream:
    """One signal as logged: times [s, log clock], values (SI) and where they came from."""

    t: np.ndarray
    x: np.ndarray
    source: str  #: e.g. ``"ARSP.Airspeed"`` or ``"airspeed.true_airspeed_m_s"``
    note: str = ""  #: e.g. ``"EAS converted to TAS"``
    #: False: the unit is assumed (a CSV column without a declared unit), so a unit that
    #: does not fit the other signals is an error rather than a warning
    declared_unit: bool = True


@dataclass
class RawLog:
    """What a reader found: streams by telemetry name plus warnings about the file."""

    format: str
    streams: dict[str, Stream] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    topics: dict[str, int] = field(default_factory=dict)  #: message/topic -> count found


@dataclass
class SignalInfo:
    """How one telemetry column was filled."""

    source: str | None  #: topic.field, or None when not in the log
    n_samples: int = 0  #: source samples used
    rate_hz: float = 0.0  #: median source rate
    hold_limit_s: float = 0.0
    gaps: list[tuple[float, float]] = field(default_factory=list)  #: (start, length) [s]
    n_bad_time: int = 0  #: samples dropped for non-increasing timestamps
    n_implausible: int = 0  #: samples dropped as physically impossible
    note: str = ""


@dataclass
class ReadReport:
    """What a reader found: which topic fed which signal, rates, gaps, warnings, fallbacks."""

    path: str
    format: str
    rate_hz: float
    n_rows: int = 0
    duration_s: float = 0.0
    t0_log_s: float = 0.0  #: log-clock time of the table's time 0
    signals: dict[str, SignalInfo] = field(default_factory=dict)
    topics: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    alpha_logged: bool = False  #: False: alpha is 0 throughout
    nprop_fallback: dict[str, Any] | None = None  #: the throttle map, when n_prop is derived

    @property
    def nprop_from_throttle(self) -> bool:
        return self.nprop_fallback is not None

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        d = asdict(self)
        d["nprop_from_throttle"] = self.nprop_from_throttle
        return d

    def text(self) -> str:
        """A human-readable summary: one line per signal, then flags and warnings."""
        lines = [f"{self.path}: {self.format}, {self.n_rows} rows at {self.rate_hz:g} Hz "
                 f"({self.duration_s:.1f} s)"]
        for name in TELEMETRY_NAMES[1:]:
            info = self.signals.get(name)
            if info is None:
                continue
            if info.source is None:
                lines.append(f"  {name:<9} -- not in log {info.note}".rstrip())
                continue
            gaps = sum(g[1] for g in info.gaps)
            extra = f", {len(info.gaps)} gap(s) {gaps:.1f} s" if info.gaps else ""
            note = f" [{info.note}]" if info.note else ""
            lines.append(f"  {name:<9} <- {info.source} ({info.n_samples} samples, "
                         f"{info.rate_hz:.3g} Hz{extra}){note}")
        if not self.alpha_logged:
            lines.append("  flag: alpha not logged, set to 0")
        if self.nprop_fallback is not None:
            fb = self.nprop_fallback
            lines.append(f"  flag: n_prop derived from throttle ({fb['model']}, fitted on "
                         f"{fb['fit_start_s']:.0f}-{fb['fit_stop_s']:.0f} s)")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


@dataclass
class LogTelemetry:
    """A uniformly sampled telemetry table (names of ``TELEMETRY_NAMES``) and its report."""

    telemetry: dict[str, np.ndarray]
    report: ReadReport

    @property
    def dt(self) -> float:
        """Sample time [s]."""
        return 1.0 / self.report.rate_hz

    def __len__(self) -> int:
        return len(self.telemetry["time"])

    def window(self, start: float | None = None, stop: float | None = None) -> LogTelemetry:
        """Rows with ``start <= time < stop`` [s] (time is not re-zeroed)."""
        t = self.telemetry["time"]
        keep = np.ones(t.shape, dtype=bool)
        if start is not None:
            keep &= t >= start - 1e-9
        if stop is not None:
            keep &= t < stop - 1e-9
        tel = {k: v[keep] for k, v in self.telemetry.items()}
        return LogTelemetry(tel, self.report)

    def to_csv(self, path: str | Path, comment: str | None = None,
               only_logged: bool = False) -> Path:
        """Write the table as CSV: header ``time,v_pitot,...``, booleans as 0/1, optional
        ``#`` comment lines first (readable by :func:`airspeed_fdi.logs.read_log`).

        ``only_logged`` leaves out the columns the log did not have (alpha set to 0, an
        absent throttle), so that reading the CSV back flags them again.
        """
        cols = self.telemetry
        if only_logged:
            skip = {n for n, info in self.report.signals.items()
                    if info.source is None and n != "gps_valid"}
            if not self.report.alpha_logged:
                skip.add("alpha")
            cols = {k: v for k, v in cols.items() if k not in skip}
        return write_table_csv(path, cols, comment)


def write_table_csv(path: str | Path, columns: dict[str, np.ndarray],
                    comment: str | None = None) -> Path:
    """Write equal-length columns to CSV (time first, floats with 9 significant digits)."""
    path = Path(path)
    names = list(columns)
    if "time" in names:
        names.remove("time")
        names.insert(0, "time")
    cols = []
    for name in names:
        col = np.asarray(columns[name])
        if col.dtype == bool:
            cols.append(col.astype(int).astype(str))
        elif np.issubdtype(col.dtype, np.integer):
            cols.append(col.astype(str))
        else:
            cols.append(np.char.mod("%.9g", col.astype(float)))
    with TableCsvWriter(path, names, comment) as writer:
        writer.write_cells(zip(*cols, strict=True))
    return path


def csv_cell(value: Any) -> str:
    """One value as :func:`write_table_csv` writes it: booleans 0/1, integers as they are,
    floats with 9 significant digits."""
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, int | np.integer):
        return str(int(value))
    return f"{float(value):.9g}"  # as np.char.mod("%.9g", ...)


class TableCsvWriter:
    """A CSV table written row by row (the format of :func:`write_table_csv`), for results
    that arrive live: the header and ``#`` comments at once, then :meth:`write_row`."""

    def __init__(self, path: str | Path, names: list[str], comment: str | None = None) -> None:
        self.path = Path(path)
        self.names = list(names)
        self._file = self.path.open("w", newline="")
        if comment:
            for line in comment.splitlines():
                self._file.write(f"# {line}\n")
        self._writer = csv.writer(self._file)
        self._writer.writerow(self.names)

    def write_cells(self, rows: Any) -> None:
        """Rows of already formatted cells."""
        self._writer.writerows(rows)

    def write_row(self, values: Any) -> None:
        """One row of values in the order of ``names`` (formatted by :func:`csv_cell`)."""
        self._writer.writerow([csv_cell(v) for v in values])

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TableCsvWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _median_rate(t: np.ndarray) -> float:
    if t.size < 2:
        return 0.0
    d = np.median(np.diff(t))
    return float(1.0 / d) if d > 0 else 0.0


def _fmt_time(t: float) -> str:
    return f"t={t:.2f} s"


def check_plausible(name: str, stream: Stream, t0: float, warnings: list[str],
                    partial: LogTelemetry | None = None, path: str | Path = ""
                    ) -> tuple[Stream, int]:
    """Drop physically impossible samples of ``stream`` (warning); LogError when most are.

    Returns the cleaned stream and the number of samples dropped.
    """
    lo, hi = PLAUSIBLE.get(name, (-np.inf, np.inf))
    x = stream.x
    finite = np.isfinite(x)
    bad = finite & ((x < lo) | (x > hi))
    n_bad = int(np.count_nonzero(bad))
    n_fin = int(np.count_nonzero(finite))
    if n_bad == 0:
        return stream, 0
    first = int(np.flatnonzero(bad)[0])
    median = float(np.median(x[finite]))
    where = f"{stream.source}, first at sample {first} ({_fmt_time(stream.t[first] - t0)})"
    if n_bad > 0.5 * n_fin:
        unit = BY_NAME[name].unit if name in BY_NAME else ""
        prefix = f"{path}: " if path else ""
        raise LogError(
            f"{prefix}{name} from {where}: {n_bad} of {n_fin} values outside the credible range "
            f"[{lo:g}, {hi:g}] {unit} (median {median:.4g}); wrong unit? "
            f"{UNIT_HINT.get(name, '')}".rstrip(), partial)
    warnings.append(f"{name} from {where}: {n_bad} value(s) outside [{lo:g}, {hi:g}] "
                    f"dropped")
    x = np.where(bad, np.nan, x)
    return Stream(stream.t, x, stream.source, stream.note), n_bad


def build_table(raw: RawLog, path: str | Path, rate_hz: float = DEFAULT_RATE_HZ,
                hold_limits: dict[str, float] | None = None) -> LogTelemetry:
    """Resample a reader's streams onto a uniform ``rate_hz`` grid (zero-order hold, causal).

    Time 0 is the first airspeed sample (or the first sample of any signal when there is
    no airspeed); the table ends at the last airspeed sample.  Raises :class:`LogError`
    (with ``partial``) when there is no airspeed at all or a signal's unit is wrong.
    """
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise ValueError(f"rate_hz: must be a positive number of Hz, got {rate_hz!r}")
    limits = dict(HOLD_LIMIT_S)
    limits.update(hold_limits or {})
    warnings = list(raw.warnings)
    report = ReadReport(path=str(path), format=raw.format, rate_hz=float(rate_hz),
                        topics=dict(raw.topics), warnings=warnings)
    streams: dict[str, Stream] = {}
    infos: dict[str, SignalInfo] = {}
    for name, s in raw.streams.items():
        t = np.asarray(s.t, dtype=float)
        x = np.asarray(s.x, dtype=float)
        keep, issue = clean_timestamps(t)
        info = SignalInfo(source=s.source, note=s.note)
        if issue is not None:
            info.n_bad_time = issue.n_dropped
            kind = (f"{issue.n_duplicates} duplicated, "
                    f"{issue.n_dropped - issue.n_duplicates} non-increasing")
            warnings.append(f"{name} from {s.source}: {issue.n_dropped} sample(s) with bad "
                            f"timestamps dropped ({kind}; first at sample {issue.first_index}, "
                            f"log time {issue.first_time_s:.3f} s)")
        streams[name] = Stream(t[keep], x[keep], s.source, s.note, s.declared_unit)
        infos[name] = info

    pitot = streams.get("v_pitot")
    have_pitot = pitot is not None and np.any(np.isfinite(pitot.x))
    base = [pitot] if have_pitot else [s for s in streams.values() if s.t.size]
    if not base:
        raise LogError(f"{path}: no usable samples of any telemetry signal found "
                       f"(topics seen: {', '.join(raw.topics) or 'none'})")
    t0 = min(float(s.t[0]) for s in base)
    t_end = max(float(s.t[-1]) for s in base)
    span = (t_end - t0) * rate_hz
    if not (math.isfinite(span) and span < MAX_TABLE_ROWS):
        which = "v_pitot" if have_pitot else "the signals"
        raise LogError(f"{path}: {which} span {t_end - t0:.6g} s of log time "
                       f"({t0:.6g} to {t_end:.6g} s), more than {MAX_TABLE_ROWS} rows at "
                       f"{rate_hz:g} Hz: corrupt timestamps, or lower the rate")
    n = int(math.floor(span + 1e-9)) + 1
    time = np.round(np.arange(n) / rate_hz, 9)
    grid = t0 + time
    report.t0_log_s, report.n_rows = t0, n
    report.duration_s = float(time[-1]) if n else 0.0

    tel: dict[str, np.ndarray] = {"time": time}
    # Partial result, for errors raised below (whatever could be read is kept).
    partial = LogTelemetry(tel, report)
    gps_fresh = np.ones(n, dtype=bool)
    for name in TELEMETRY_NAMES[1:]:
        s = streams.get(name)
        if s is None or s.t.size == 0:
            if name in infos:  # the topic or column exists but holds no value
                infos[name].source, infos[name].note = None, f"({infos[name].source} empty)"
            infos.setdefault(name, SignalInfo(source=None))
            continue
        info = infos[name]
        if name == "psi_gps":
            s = Stream(s.t, wrap_pi(s.x), s.source, s.note)
        if name != "gps_valid":
            s, info.n_implausible = check_plausible(name, s, t0, warnings, partial, path)
        rate = _median_rate(s.t)
        limit = max(limits.get(name, 1.0), HOLD_PERIODS / rate if rate > 0 else 0.0)
        info.n_samples, info.rate_hz, info.hold_limit_s = int(s.t.size), rate, limit
        info.gaps = [(round(a - t0, 3), round(d, 3)) for a, d in
                     find_gaps(s.t, limit, float(grid[0]), float(grid[-1]))]
        if name in GPS_SIGNALS:
            x, age = resample_zoh(s.t, s.x, grid)  # GPS: hold the last fix, flag it stale
            gps_fresh &= age <= limit
            x = np.where(np.isfinite(x), x, 0.0) if np.isfinite(x).any() else x
        else:
            x, _ = resample_zoh(s.t, s.x, grid, max_age=limit)
        tel[name] = x
        streams[name] = s

    for name in GPS_SIGNALS:
        if name not in tel:
            tel[name] = np.full(n, np.nan)
            gps_fresh[:] = False
    valid = tel.pop("gps_valid", None)
    fix_ok = np.ones(n, dtype=bool) if valid is None else np.nan_to_num(valid) > 0.5
    tel["gps_valid"] = gps_fresh & fix_ok & np.isfinite(tel["v_gps"]) & \
        np.isfinite(tel["psi_gps"])
    if valid is None:
        infos["gps_valid"] = SignalInfo(source=None, note="(from GPS freshness)")
    report.alpha_logged = "alpha" in tel
    if "alpha" not in tel:
        tel["alpha"] = np.zeros(n)
        infos["alpha"].note = "(set to 0, flagged)"
    for name in TELEMETRY_NAMES:
        if name not in tel:
            tel[name] = np.full(n, np.nan)
    telemetry = {name: tel[name] for name in TELEMETRY_NAMES}
    report.signals = {name: infos[name] for name in TELEMETRY_NAMES[1:] if name in infos}
    for name, info in report.signals.items():
        long_gaps = [g for g in info.gaps if g[1] > 0]
        if long_gaps and name != "gps_valid":
            total = sum(g[1] for g in long_gaps)
            what = "gps_valid false" if name in GPS_SIGNALS else "samples invalid (NaN)"
            start = long_gaps[0][0]
            warnings.append(f"{name} from {info.source}: {len(long_gaps)} gap(s) longer than "
                            f"{info.hold_limit_s:.2g} s, {total:.1f} s in all (first at "
                            f"{_fmt_time(start)}): {what}")
    out = LogTelemetry(telemetry, report)
    if have_pitot:
        check_airspeed_unit(telemetry, streams["v_pitot"], path, warnings, out)
    if not have_pitot:
        raise LogError(f"{path}: no airspeed found ({_airspeed_hint(raw.format)}); "
                       f"the other signals were read", out)
    return out


#: airspeed / GPS ground speed (median over the flight) outside this band means the
#: airspeed is not in m/s (wind moves the median about 1; knots give 1.94 in calm air)
AIRSPEED_RATIO_BAND = (0.6, 1.45)
#: speed units a wrong airspeed may be in, by their factor to m/s
SPEED_UNITS = {"knots": 1 / 0.514444, "km/h": 3.6, "mph": 2.23694, "ft/s": 3.28084,
               "cm/s": 100.0}
MIN_GROUND_SPEED = 3.0  #: [m/s] ground speeds below are not compared (taxi, hover)


def check_airspeed_unit(tel: dict[str, np.ndarray], pitot: Stream, path: str | Path,
                        warnings: list[str], partial: LogTelemetry | None = None) -> None:
    """Compare the airspeed with the GPS ground speed: a median ratio outside
    AIRSPEED_RATIO_BAND means a wrong unit (knots, km/h ...).  LogError naming the signal
    when the unit was assumed (CSV without a declared unit), a warning otherwise."""
    v, g = tel["v_pitot"], tel["v_gps"]
    ok = np.isfinite(v) & np.isfinite(g) & (g > MIN_GROUND_SPEED) & tel["gps_valid"]
    if np.count_nonzero(ok) < 20:
        return
    ratio = float(np.median(v[ok] / g[ok]))
    lo, hi = AIRSPEED_RATIO_BAND
    if lo <= ratio <= hi:
        return
    unit = min(SPEED_UNITS, key=lambda u: abs(math.log(ratio / SPEED_UNITS[u])))
    guess = (f"in {unit} (x{SPEED_UNITS[unit]:.3g})?" if ratio > hi
             else "in another unit?")
    text = (f"v_pitot from {pitot.source}: the airspeed is {ratio:.3g} times the GPS ground "
            f"speed (median of {int(np.count_nonzero(ok))} samples), not m/s; {guess}")
    if pitot.declared_unit:
        warnings.append(text)
        return
    raise LogError(f"{path}: {text} Declare the column's unit, e.g. --column "
                   f"v_pitot=COLUMN:{unit} (or :m/s to keep it)", partial)


def _airspeed_hint(fmt: str) -> str:
    return {
        "ulog": "looked for topics airspeed, airspeed_validated",
        "dataflash": "looked for messages ARSP, ARSP2",
        "tlog": "looked for VFR_HUD.airspeed",
        "csv": "no column mapped to v_pitot",
    }.get(fmt, "no v_pitot signal")
