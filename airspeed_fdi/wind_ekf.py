"""Wind EKF, Section V, (5)-(17): wind speed, wind direction and pitot scale from GPS + pitot.

State ``x = [v_w, psi_w, a]``: wind speed in m/s, direction in rad *towards which* the wind
blows (wrapped to (-pi, pi]), and the dimensionless pitot scale a of (6).  Random-walk model
(7), measurement (9) ``h(x) = a sqrt(v_w^2 + v_gps^2 - 2 v_gps v_w cos(psi_w - psi_gps))``,
analytic Jacobian (10), standard EKF (11)-(16) with the covariance update in Joseph form.  The
innovation (13) is the residual R1 (17).

Two implementations of the same math live here:

* pure numpy reference functions (``measurement``, ``measurement_jacobian``,
  ``fuse_airspeed``, ``joseph_update``, ``wind_ekf_step``), written for reading and testing;
* :class:`WindEKF`, whose ``update`` is the hot path of the diagnoser, written out in plain
  Python floats and ``math`` (P kept as its 6 upper-triangle entries), about 10x faster than
  3x3 numpy.  The tests check that both agree to 1e-12.

Conventions shared by both:

* Square-root guard: where the air-relative speed under the root of (9) falls below
  ``V_REL_FLOOR_M_S`` (1 mm/s; happens only when ground speed and wind nearly cancel, e.g. at
  start-up with v_w = v_gps = 0) it is floored there, so h and H stay finite.  H is then the
  formula (10) evaluated with the floored root (not the exact derivative of the floored h).
* Sign: (9) is unchanged by (v_w, psi_w) -> (-v_w, psi_w + pi).  If an update drives v_w
  negative, the state is mapped back to v_w >= 0 (and the covariance by the same Jacobian
  diag(-1, 1, 1)), so the reported wind speed is a speed and the direction stays meaningful.

Tuning note (measured with the tests' circle flight and ``airspeed_fdi.synthetic``): the EKF
can lock onto a spurious wind (e.g. 19 m/s instead of 6.8 m/s, with the pitot scale absorbing
the difference) when the scale is given room early.  With R = 0.25 m^2/s^2 and
p0_a = 1e-3 this happened in 8 of 30 seeded circle flights and in 1 of 20 square patterns;
with R = 1.0 and p0_a = 1e-4 in none of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

V_REL_FLOOR_M_S = 1e-3  #: floor on the square root of (9), m/s
_V_REL_FLOOR2 = V_REL_FLOOR_M_S * V_REL_FLOOR_M_S
PI = math.pi
TAU = 2.0 * math.pi
INDEX_WIND_SPEED, INDEX_WIND_DIR, INDEX_PITOT_SCALE = 0, 1, 2


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle in rad to (-pi, pi]."""
    w = math.remainder(angle_rad, TAU)
    return w + TAU if w <= -PI else w


# ------------------------------------------------------------------ pure reference functions
def _relative_speed(x: npt.ArrayLike, v_gps: float, psi_gps: float) -> tuple[float, float, float]:
    v_w, psi_w = float(x[0]), float(x[1])
    d = psi_w - psi_gps
    r2 = v_w * v_w + v_gps * v_gps - 2.0 * v_gps * v_w * math.cos(d)  # (5)
    root = math.sqrt(r2) if r2 > _V_REL_FLOOR2 else V_REL_FLOOR_M_S
    return root, math.cos(d), math.sin(d)


def measurement(x: npt.ArrayLike, v_gps: float, psi_gps: float) -> float:
    """Predicted pitot airspeed (9), m/s; ground speed ``v_gps`` m/s, course ``psi_gps`` rad."""
    root, _, _ = _relative_speed(x, v_gps, psi_gps)
    return float(x[2]) * root  # (9) h = a sqrt(v_w^2 + v_gps^2 - 2 v_gps v_w cos(.))


def measurement_jacobian(x: npt.ArrayLike, v_gps: float, psi_gps: float) -> np.ndarray:
    """Jacobian (10) dh/dx of the measurement (9), shape (3,): [1, m/s per rad, m/s]."""
    root, c, s = _relative_speed(x, v_gps, psi_gps)
    v_w, a = float(x[0]), float(x[2])
    return np.array([a * (2.0 * v_w - 2.0 * v_gps * c) / (2.0 * root),  # (10)
                     a * (2.0 * v_w * v_gps * s) / (2.0 * root),
                     root])


def fuse_airspeed(x: npt.ArrayLike, P: npt.ArrayLike, z: float, r: float, v_gps: float,
                  psi_gps: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Measurement update quantities (13)-(14) for one pitot reading ``z`` (m/s).

    ``x`` (3,) and ``P`` (3, 3) are the predicted state and covariance, ``r`` the measurement
    variance (m^2/s^2).  Returns ``(H, K, S, innov)``: Jacobian (3,), gain (3,),
    innovation variance S = H P H' + R and innovation (13) z - h(x).
    """
    x = np.asarray(x, float)
    P = np.asarray(P, float)
    H = measurement_jacobian(x, v_gps, psi_gps)
    innov = z - measurement(x, v_gps, psi_gps)  # (13) y = z - h(x_k|k-1)
    S = float(H @ P @ H) + r  # S = H P H' + R
    K = P @ H / S  # (14) K = P H' (H P H' + R)^-1
    return H, K, S, innov


def joseph_update(P: npt.ArrayLike, H: npt.ArrayLike, K: npt.ArrayLike, r: float) -> np.ndarray:
    """Covariance update (16) in Joseph form: (I - K H) P (I - K H)' + K R K'."""
    A = np.eye(3) - np.outer(K, H)
    return A @ np.asarray(P, float) @ A.T + r * np.outer(K, K)


def wind_ekf_step(x: npt.ArrayLike, P: npt.ArrayLike, q: npt.ArrayLike, r: float, z: float,
                  v_gps: float, psi_gps: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """One full EKF step (11)-(16) as :meth:`WindEKF.update` does it; numpy reference.

    ``q`` is the diagonal of Q (3,).  Returns ``(x_new, P_new, innov, S)``.
    """
    x = np.array(x, float)  # (11) x_k|k-1 = x_k-1|k-1
    P = np.asarray(P, float) + np.diag(np.asarray(q, float))  # (12) P_k|k-1 = P + Q
    H, K, S, innov = fuse_airspeed(x, P, z, r, v_gps, psi_gps)
    x = x + K * innov  # (15)
    P = joseph_update(P, H, K, r)  # (16), Joseph form
    if x[0] < 0.0:  # same h for (-v_w, psi_w + pi)
        x[0] = -x[0]
        x[1] += PI
        D = np.diag([-1.0, 1.0, 1.0])
        P = D @ P @ D
    x[1] = wrap_angle(x[1])
    return x, P, innov, S


# ------------------------------------------------------------------ the filter
def _triple(name: str, values: Sequence[float]) -> tuple[float, float, float]:
    try:
        t = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected three numbers, got {values!r}") from exc
    if len(t) != 3:
        raise ValueError(f"{name}: expected three numbers, got {len(t)}")
    if not all(math.isfinite(v) for v in t):
        raise ValueError(f"{name}: must be finite, got {values!r}")
    return t  # type: ignore[return-value]


class WindEKF:
    """EKF (5)-(17) for wind speed v_w (m/s), wind direction psi_w (rad) and pitot scale a.

    ``q``: per-sample random-walk variances (m^2/s^2, rad^2, 1) of (7); ``r``: pitot noise
    variance R in m^2/s^2; ``x0``: initial [v_w, psi_w, a]; ``p0``: initial variances.

    After each :meth:`update`: ``innovation`` (R1, m/s), ``innovation_var`` (S, m^2/s^2),
    ``v_gps2air`` (the airspeed h(x) predicted from GPS and wind, m/s) and
    ``last_update_skipped``.  ``v_w``, ``psi_w``, ``a`` are plain float attributes (cheap to
    read every sample); ``x`` and ``P`` are properties returning fresh arrays (and settable).
    Every attribute is a plain float/bool, so the filter pickles and deep-copies.
    """

    def __init__(self, q: Sequence[float] = (1e-4, 1e-5, 1e-8), r: float = 0.25,
                 x0: Sequence[float] = (0.0, 0.0, 1.0),
                 p0: Sequence[float] = (25.0, 3.0, 1e-3)) -> None:
        self.q_vw, self.q_psiw, self.q_a = _triple("q", q)
        if min(self.q_vw, self.q_psiw, self.q_a) < 0.0:
            raise ValueError(f"q: variances must be >= 0, got {q!r}")
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) \
                or r <= 0.0:
            raise ValueError(f"r: measurement variance must be finite and > 0, got {r!r}")
        self.r = float(r)
        v_w, psi_w, a = _triple("x0", x0)
        if v_w < 0.0:
            raise ValueError(f"x0: wind speed x0[0] must be >= 0 m/s, got {v_w!r}")
        if a <= 0.0:
            raise ValueError(f"x0: pitot scale x0[2] must be > 0, got {a!r}")
        self.v_w, self.psi_w, self.a = v_w, wrap_angle(psi_w), a
        p = _triple("p0", p0)
        if min(p) < 0.0:
            raise ValueError(f"p0: variances must be >= 0, got {p0!r}")
        # P as its upper triangle: p00 p01 p02 / p11 p12 / p22
        self._p00, self._p11, self._p22 = p
        self._p01 = self._p02 = self._p12 = 0.0
        self.innovation = 0.0
        self.innovation_var = float("nan")
        self.v_gps2air = float("nan")
        self.last_update_skipped = False
        self.gated = False  # last innovation was outside the gate (update skipped)

    # ------------------------------------------------------------ array views
    @property
    def x(self) -> np.ndarray:
        """State [v_w (m/s), psi_w (rad), a (1)] as a new float64 array (3,)."""
        return np.array([self.v_w, self.psi_w, self.a])

    @x.setter
    def x(self, value: npt.ArrayLike) -> None:
        v_w, psi_w, a = _triple("x", np.asarray(value, float).ravel())
        self.v_w, self.psi_w, self.a = v_w, wrap_angle(psi_w), a

    @property
    def P(self) -> np.ndarray:
        """State covariance as a new symmetric float64 array (3, 3)."""
        return np.array([[self._p00, self._p01, self._p02],
                         [self._p01, self._p11, self._p12],
                         [self._p02, self._p12, self._p22]])

    @P.setter
    def P(self, value: npt.ArrayLike) -> None:
        m = np.asarray(value, float)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise ValueError(f"P: expected a finite 3x3 array, got shape {m.shape}")
        if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12) or np.any(np.diag(m) < 0.0):
            raise ValueError("P: must be symmetric with a non-negative diagonal")
        m = 0.5 * (m + m.T)
        self._p00, self._p01, self._p02 = float(m[0, 0]), float(m[0, 1]), float(m[0, 2])
        self._p11, self._p12, self._p22 = float(m[1, 1]), float(m[1, 2]), float(m[2, 2])

    @property
    def Q(self) -> np.ndarray:
        """Process-noise covariance of (7)/(12), diagonal (3, 3), per sample."""
        return np.diag([self.q_vw, self.q_psiw, self.q_a])

    # ------------------------------------------------------------ hot path
    def update(self, v_pitot: float, v_gps: float, psi_gps: float, hold: bool = False,
               gps_valid: bool = True, gate: float = 0.0) -> float:
        """One EKF step; returns the residual R1 (17) = v_pitot - h(x_k|k-1) in m/s.

        ``v_pitot`` and ``v_gps`` in m/s, ``psi_gps`` (course over ground) in rad.
        ``hold=True``: the residual, ``innovation_var`` and ``v_gps2air`` are computed but the
        state and covariance are not touched (no time update either).
        ``gps_valid=False``: no measurement update; returns 0.0, sets ``innovation`` to 0.0 and
        ``last_update_skipped`` True, leaves ``v_gps2air``/``innovation_var`` at their last
        values; the state is kept and (unless ``hold``) the time update (12) P += Q still runs,
        so the uncertainty grows during a GPS outage as the random-walk model (7) says.
        ``gate > 0``: innovation gate; when ``innov^2 > gate^2 S`` the measurement update is
        skipped (the time update (12) still runs) and ``gated`` is set True.
        """
        if not gps_valid:
            self.innovation = 0.0
            self.last_update_skipped = True
            if not hold:  # (12)
                self._p00 += self.q_vw
                self._p11 += self.q_psiw
                self._p22 += self.q_a
            return 0.0
        self.last_update_skipped = False
        v_w = self.v_w
        a = self.a
        d = self.psi_w - psi_gps
        c = math.cos(d)
        s = math.sin(d)
        r2 = v_w * v_w + v_gps * v_gps - 2.0 * v_gps * v_w * c  # (5)
        root = math.sqrt(r2) if r2 > _V_REL_FLOOR2 else V_REL_FLOOR_M_S
        h = a * root  # (9)
        innov = v_pitot - h  # (13), (17) R1
        if not math.isfinite(innov):
            raise ValueError(f"WindEKF.update: non-finite input (v_pitot={v_pitot!r}, "
                             f"v_gps={v_gps!r}, psi_gps={psi_gps!r})")
        h0 = a * (v_w - v_gps * c) / root  # (10)
        h1 = a * v_w * v_gps * s / root
        h2 = root
        p00, p01, p02 = self._p00, self._p01, self._p02
        p11, p12, p22 = self._p11, self._p12, self._p22
        if not hold:  # (11) x_k|k-1 = x_k-1|k-1, (12) P_k|k-1 = P_k-1|k-1 + Q
            p00 += self.q_vw
            p11 += self.q_psiw
            p22 += self.q_a
        b0 = p00 * h0 + p01 * h1 + p02 * h2  # b = P H'
        b1 = p01 * h0 + p11 * h1 + p12 * h2
        b2 = p02 * h0 + p12 * h1 + p22 * h2
        S = h0 * b0 + h1 * b1 + h2 * b2 + self.r  # S = H P H' + R
        self.innovation = innov
        self.innovation_var = S
        self.v_gps2air = h
        self.gated = gate > 0.0 and innov * innov > gate * gate * S
        if hold:
            return innov
        if self.gated:  # innovation gate: time update only
            self._p00, self._p11, self._p22 = p00, p11, p22
            return innov
        k0 = b0 / S  # (14) K = P H' (H P H' + R)^-1
        k1 = b1 / S
        k2 = b2 / S
        v_w += k0 * innov  # (15) x = x + K y
        psi_w = self.psi_w + k1 * innov
        self.a = a + k2 * innov
        # (16) Joseph form (I - K H) P (I - K H)' + K R K' = P - K b' - b K' + S K K'
        # (an identity for any gain K, with b = P H' and S = H P H' + R)
        p00 += (S * k0 - 2.0 * b0) * k0
        p11 += (S * k1 - 2.0 * b1) * k1
        p22 += (S * k2 - 2.0 * b2) * k2
        p01 += S * k0 * k1 - k0 * b1 - b0 * k1
        p02 += S * k0 * k2 - k0 * b2 - b0 * k2
        p12 += S * k1 * k2 - k1 * b2 - b1 * k2
        if v_w < 0.0:  # (-v_w, psi_w + pi) gives the same h; keep v_w >= 0
            v_w = -v_w
            psi_w += PI
            p01 = -p01
            p02 = -p02
        if psi_w > PI or psi_w <= -PI:
            psi_w = wrap_angle(psi_w)
        self.v_w = v_w
        self.psi_w = psi_w
        self._p00, self._p01, self._p02 = p00, p01, p02
        self._p11, self._p12, self._p22 = p11, p12, p22
        return innov
