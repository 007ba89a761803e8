"""Propeller speed for a live stream without rpm: the throttle map of
:mod:`airspeed_fdi.logs.nprop_fallback`, given or fitted on line.

When no RPM / ESC_TELEMETRY_1_TO_4 message has been seen, rows wait here (the diagnoser does
not run yet) until the fit window ``(start, stop)`` [s, table time] has passed, plus
:data:`MARGIN_S` for the centred smoothing of the fit, then
:func:`airspeed_fdi.logs.nprop_fallback.fit_throttle_map` fits the map on the rows so far
(the same function and window as ``airspeed-fdi replay --nprop-fit START:STOP``, so both
give the same map) and the waiting rows go on with ``n_prop = map(throttle)``.  A map given
up front (``ThrottleMap``) is used at once.  Once rpm is measured, measured values are used
wherever they are valid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs.nprop_fallback import ThrottleMap, fit_throttle_map

#: rows past the window's end kept for the fit's centred smoothing (1 s) and gradient [s]
MARGIN_S = 1.5
DEFAULT_WINDOW_S = (0.0, 120.0)  #: default fit window: the first two minutes of the stream


class LiveNprop:
    """Fills ``n_prop`` of rows without measured rpm; see the module docstring."""

    def __init__(self, config: DiagnoserConfig, window: tuple[float, float] | None = None,
                 fmap: ThrottleMap | None = None) -> None:
        self.config = config
        self.window = window or DEFAULT_WINDOW_S
        self.map = fmap
        self.state = "map" if fmap is not None else "waiting"  #: waiting, measured, map, none
        self.message = ""  #: what was decided (for the view and the summary)
        self._rows: list[dict[str, Any]] = []

    def feed(self, row: dict[str, Any], measured: bool) -> list[dict[str, Any]]:
        """Take one row (``measured``: an rpm message has been seen); return the rows ready
        for the diagnoser, in order."""
        if self.state == "waiting":
            if measured:
                self.state, self.message = "measured", "n_prop measured (rpm)"
                self._rows.append(row)
                out, self._rows = self._rows, []
                return out
            self._rows.append(row)
            if row["time"] < self.window[1] + MARGIN_S:
                return []
            self._fit()
            out, self._rows = [self._fill(r) for r in self._rows], []
            return out
        return [self._fill(row)]

    def flush(self) -> list[dict[str, Any]]:
        """At the end of the stream: fit on what there is (if still waiting), release rows."""
        if self.state == "waiting" and self._rows:
            self._fit()
        out, self._rows = [self._fill(r) for r in self._rows], []
        return out

    @property
    def waiting_rows(self) -> int:
        return len(self._rows)

    def _fit(self) -> None:
        tel = {k: np.array([r[k] for r in self._rows], dtype=float)
               for k in ("time", "v_pitot", "theta", "h_p", "throttle")}
        try:
            self.map = fit_throttle_map(tel, self.config, self.window)
        except ValueError as exc:
            self.state, self.message = "none", f"{exc}: n_prop missing, R2 cannot run"
            return
        self.state = "map"
        self.message = f"n_prop from throttle: {self.map.describe()['model']}"

    def _fill(self, row: dict[str, Any]) -> dict[str, Any]:
        if self.state == "map" and not math.isfinite(row["n_prop"]):
            d = row["throttle"]
            row["n_prop"] = float(self.map(d)) if math.isfinite(d) else math.nan
            if math.isfinite(row["n_prop"]) and "n_prop" in row["_stale"]:
                row["_stale"] = [s for s in row["_stale"] if s != "n_prop"]
        return row
