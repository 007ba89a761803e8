"""Return-to-normal test quantities, Section IX, equations (47)-(48).

The slope of a residual over a short window is its least-squares straight-line fit (47); the
return-to-normal statistic R_4 (48) combines residual and slope in an ellipse,
``R_4 = (R / R^t)^2 + (dR / dR^t)^2 <= 1`` under H0.  A residual that crosses zero quickly
(a manoeuvre while the fault persists) has a small value but a large slope, hence a large
R_4 (Fig. 17).
"""

from __future__ import annotations

import math

import numpy as np


def ls_slope(t: object, r: object) -> float:
    """Least-squares slope (47) of ``r`` against ``t`` (unit of r per unit of t, e.g. m/s^2).

    (47) ``dR = (N sum t R - sum t sum R) / (N sum t^2 - (sum t)^2)``, evaluated in the
    equivalent centred form ``sum (t - mean t)(R - mean R) / sum (t - mean t)^2`` for
    numerical safety.

    Raises:
        ValueError: lengths differ, fewer than 2 samples, non-finite values, or all times equal.
    """
    tt = np.asarray(t, dtype=float).ravel()
    rr = np.asarray(r, dtype=float).ravel()
    if tt.size != rr.size:
        raise ValueError(f"t, r: lengths differ ({tt.size} != {rr.size})")
    if tt.size < 2:
        raise ValueError("t: need at least 2 samples for a slope")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(rr))):
        raise ValueError("t, r: values must be finite")
    tc = tt - tt.mean()
    den = float(np.dot(tc, tc))
    if den == 0.0:
        raise ValueError("t: all times equal, slope undefined")
    return float(np.dot(tc, rr - rr.mean())) / den  # (47)


class SlopeEstimator:
    """Streaming least-squares slope (47) over the last ``window`` samples.

    Running sums of ``tau = t - t_ref``, ``tau^2``, ``r``, ``tau r`` give O(1) updates.
    ``t_ref`` is the oldest time in the window, re-anchored (and the sums recomputed exactly
    from the ring buffer) every ``window`` updates, so the sums stay well conditioned and
    round-off does not accumulate.

    Attributes:
        window: samples in a full window (>= 2).
        n: samples currently held.
        slope: last slope (unit of r per unit of t); 0.0 until two distinct times are held.
        level: value of the least-squares line at the newest time (unit of r): a smoothed
            residual, used with the slope in R4 (48).

    Args:
        window: N >= 2.
    """

    def __init__(self, window: int) -> None:
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 2:
            raise ValueError(f"window: must be an integer >= 2, got {window!r}")
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        """Forget all samples."""
        self._t = [0.0] * self.window
        self._r = [0.0] * self.window
        self._head = 0
        self.n = 0
        self.slope = 0.0
        self.level = 0.0
        self._t_ref = 0.0
        self._since = 0
        self._st = self._stt = self._sr = self._str = 0.0

    def _recompute(self) -> None:
        oldest = self._head if self.n == self.window else 0
        self._t_ref = self._t[oldest]
        st = stt = sr = s_tr = 0.0
        for i in range(self.n):
            tau = self._t[i] - self._t_ref
            st += tau
            stt += tau * tau
            sr += self._r[i]
            s_tr += tau * self._r[i]
        self._st, self._stt, self._sr, self._str = st, stt, sr, s_tr
        self._since = 0

    def update(self, t: float, r: float) -> float:
        """Add sample (t in s, r) and return the slope (47) over the window.

        Raises:
            ValueError: non-finite ``t`` or ``r``, or ``t`` earlier than the previous time.
        """
        t = float(t)
        r = float(r)
        if not (math.isfinite(t) and math.isfinite(r)):
            raise ValueError(f"t, r: must be finite, got t={t!r}, r={r!r}")
        if self.n and t < self._t[(self._head - 1) % self.window]:
            raise ValueError(f"t: time went backwards ({t!r} after "
                             f"{self._t[(self._head - 1) % self.window]!r})")
        if self.n == self.window:  # drop the oldest sample from the sums
            tau_old = self._t[self._head] - self._t_ref
            r_old = self._r[self._head]
            self._st -= tau_old
            self._stt -= tau_old * tau_old
            self._sr -= r_old
            self._str -= tau_old * r_old
        else:
            self.n += 1
        self._t[self._head] = t
        self._r[self._head] = r
        self._head = (self._head + 1) % self.window
        self._since += 1
        if self.n == 1 or self._since >= self.window:
            self._recompute()
        else:
            tau = t - self._t_ref
            self._st += tau
            self._stt += tau * tau
            self._sr += r
            self._str += tau * r
        n = self.n
        den = n * self._stt - self._st * self._st  # (47) denominator, times shifted by t_ref
        if n < 2 or not den > 1e-12 * n * self._stt:
            self.slope = 0.0
        else:
            self.slope = (n * self._str - self._st * self._sr) / den  # (47)
        # the fitted line at the newest time: mean(r) + slope (tau_now - mean(tau))
        self.level = (self._sr + self.slope * (n * (t - self._t_ref) - self._st)) / n
        return self.slope


def r4(r: float, r_dot: float, r_axis: float, rdot_axis: float) -> float:
    """Return-to-normal statistic (48): ``(r / r_axis)^2 + (r_dot / rdot_axis)^2``.

    Args:
        r: residual (e.g. m/s).
        r_dot: its slope from (47) (e.g. m/s^2).
        r_axis: ellipse half-axis on the residual, R^t (> 0, unit of r).
        rdot_axis: ellipse half-axis on the slope, dR^t (> 0, unit of r_dot).

    Returns:
        R_4 (dimensionless); H0 (normal) holds for R_4 <= 1.
    """
    for name, v in (("r_axis", r_axis), ("rdot_axis", rdot_axis)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
    q, q_dot = r / r_axis, r_dot / rdot_axis
    return q * q + q_dot * q_dot  # (48)
