"""Wind: mean wind with an altitude profile, Dryden turbulence (MIL-HDBK-1797) and 1-cos gusts.

Dryden shaping filters (MIL-HDBK-1797, time domain at airspeed V, driven by white noise of
two-sided intensity pi so that the output variance is sigma^2)::

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
    H_v(s) = sigma_v sqrt(2 L_v / (pi V)) (1 + 2 sqrt(3) (L_v/V) s) / (1 + 2 (L_v/V) s)^2
    H_w(s) = sigma_w sqrt(2 L_w / (pi V)) (1 + 2 sqrt(3) (L_w/V) s) / (1 + 2 (L_w/V) s)^2

built as ``control`` transfer functions, discretised (zero-order hold) at the internal rate
for the nominal airspeed and altitude, and run with ``scipy.signal.lfilter`` on blocks of
noise drawn ahead, the filter state carried from block to block.

Scales and intensities: below 1000 ft, L_u = 2 L_v = h / (0.177 + 0.000823 h)^1.2,
L_w = h / 2 [ft], sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
with W20 = 15 / 30 / 45 kt (light / moderate / severe); above 2000 ft L_u = 2 L_v = 2 L_w =
1750 ft and sigma from the probability-of-exceedance table at 1e-2 / 1e-3 / 1e-5; linear in
altitude between 1000 and 2000 ft.

Patchiness (optional): real turbulence comes in patches; the three components can be
multiplied by a common envelope exp(lambda z - lambda^2), z a unit Gauss-Markov process of
correlation length ``patch_length_m``. E[envelope^2] = 1, so the intensities are kept and the
spectra change only below V / patch_length; the marginal becomes heavy-tailed. The envelope
of each flight is in its truth (``turbulence_envelope``, ``in_patch``: see
:mod:`airspeed_fdi.plant.conditions`); with lambda = 0.8 the patchy "moderate" is at severe
intensity or worse ~10 % of the time (docs/conditions.md).

Mean wind: speed_ref at reference altitude, power-law profile W(h) = W_ref (h / h_ref)^p,
``direction`` = the direction TOWARDS which it blows (rad from north, as the diagnoser's psi_w).
Discrete gusts: 1-cos profiles in north-east-down axes, listed or drawn at a Poisson rate.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from airspeed_fdi.params import param

FT = 0.3048  #: metres per foot
KT = 0.514444  #: m/s per knot
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")
_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
_POE_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0)
#: MIL-HDBK-1797 / MIL-F-8785C high-altitude rms intensity [ft/s] (rows 1e-2, 1e-3, 1e-5)
_POE_FPS = {"light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7),
            "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6),
            "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0)}


@dataclass(frozen=True)
class GustSpec:
    """One discrete 1-cos gust: wind change of peak ``amplitude`` over ``duration_s``."""

    time_s: float = param(unit="s", description="start of the gust", lo=0.0)
    amplitude: float = param(unit="m/s", description="peak gust speed")
    duration_s: float = param(5.0, "s", "length of the 1-cos gust", lo=0.0, strict_lo=True)
    direction: float = param(0.0, "rad", "direction towards which the gust blows")
    vertical: float = param(0.0, "m/s", "peak downward gust component (negative = updraft)")


@dataclass(frozen=True)
class WindSpec:
    """Scenario wind: mean wind, turbulence level and discrete gusts."""

    speed: float = param(0.0, "m/s", "mean wind speed at reference_altitude", lo=0.0, hi=40.0)
    direction: float = param(0.0, "rad", "direction TOWARDS which the mean wind blows")
    reference_altitude: float = param(300.0, "m", "altitude of ``speed``", lo=1.0,
                                      strict_lo=True)
    profile_exponent: float = param(0.0, "1", "power-law exponent p of W(h); 0 = uniform",
                                    lo=0.0, hi=1.0)
    turbulence: str = param("none", "", "Dryden level", choices=TURBULENCE_LEVELS)
    turbulence_scale: float = param(1.0, "1", "multiplier on the Dryden intensities", lo=0.0)
    turbulence_intermittency: float = param(0.0, "1", "lambda of a log-normal patch envelope "
                                            "exp(lambda z - lambda^2) on the Dryden output "
                                            "(0 = stationary Gaussian Dryden)", lo=0.0, hi=2.0)
    patch_length_m: float = param(2000.0, "m", "correlation length of the patch envelope z",
                                  lo=1.0)
    gust_rate_per_hour: float = param(0.0, "1/h", "random 1-cos gusts per hour", lo=0.0)
    gust_amplitude: float = param(3.0, "m/s", "peak of random gusts (rms of a normal draw)",
                                  lo=0.0)
    gust_duration_s: float = param(5.0, "s", "length of random gusts", lo=0.0,
                                   strict_lo=True)
    gusts: tuple = param((), "", "explicit gusts: array of tables (GustSpec)")


def dryden_scales(level: str, altitude_m: float) -> tuple[float, float, float, float, float,
                                                            float]:
    """(sigma_u, sigma_v, sigma_w [m/s], L_u, L_v, L_w [m]) of MIL-HDBK-1797 at ``altitude_m``."""
    if level == "none":
        return (0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    h_ft = max(altitude_m / FT, 10.0)

    def low(h: float) -> tuple[float, ...]:
        c = 0.177 + 0.000823 * h
        lu = h / c**1.2
        sw = 0.1 * _W20_KT[level] * KT / FT  # ft/s
        su = sw / c**0.4
        return (su, su, sw, lu, lu / 2.0, h / 2.0)

    def high(h: float) -> tuple[float, ...]:
        s = float(np.interp(h, _POE_ALT_FT, _POE_FPS[level]))
        return (s, s, s, 1750.0, 875.0, 875.0)

    if h_ft <= 1000.0:
        vals = low(h_ft)
    elif h_ft >= 2000.0:
        vals = high(h_ft)
    else:
        w = (h_ft - 1000.0) / 1000.0
        vals = tuple((1 - w) * a + w * b for a, b in zip(low(1000.0), high(2000.0), strict=True))
    su, sv, sw, lu, lv, lw = vals
    return (su * FT, sv * FT, sw * FT, lu * FT, lv * FT, lw * FT)


def dryden_polynomials(sigmas: tuple[float, float, float],
                       lengths: tuple[float, float, float], airspeed: float
                       ) -> list[tuple[list[float], list[float]]]:
    """The three continuous Dryden filters H_u, H_v, H_w (MIL-HDBK-1797) as (numerator,
    denominator) coefficients in s, highest power first: H_u = sigma_u sqrt(2 L_u / (pi V))
    / (L_u/V s + 1), H_v,w = k (2 sqrt(3) T s + 1) / (2 T s + 1)^2 with T = L/V,
    k = sigma sqrt(2 L / (pi V))."""
    su, sv, sw = sigmas
    lu, lv, lw = lengths
    v = airspeed
    out = [([su * math.sqrt(2 * lu / (math.pi * v))], [lu / v, 1.0])]
    for s, ell in ((sv, lv), (sw, lw)):
        t = ell / v
        k = s * math.sqrt(2 * ell / (math.pi * v))
        out.append(([k * 2 * math.sqrt(3) * t, k], [4 * t * t, 4 * t, 1.0]))
    return out


def dryden_transfer_functions(sigmas: tuple[float, float, float],
                              lengths: tuple[float, float, float], airspeed: float) -> list:
    """The three continuous Dryden filters H_u, H_v, H_w as ``control.TransferFunction``
    (:func:`dryden_polynomials`)."""
    import control

    return [control.tf(num, den) for num, den in dryden_polynomials(sigmas, lengths, airspeed)]


def dryden_psd(omega: np.ndarray, sigma: float, length: float, airspeed: float,
               component: str) -> np.ndarray:
    """One-sided Dryden PSD [m^2/s^2 per rad/s] at angular frequency ``omega``; integrates to
    sigma^2 over 0..inf (MIL-HDBK-1797 form)."""
    t = length / airspeed
    if component == "u":
        return sigma**2 * (2 * t / math.pi) / (1 + (t * omega) ** 2)
    x = (2 * t * omega) ** 2
    return sigma**2 * (2 * t / math.pi) * (1 + 3 * x) / (1 + x) ** 2


def discretise(tfs: list, dt: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """ZOH discretisation of each filter, as (b, a) for lfilter with input variance pi/dt."""
    import control

    out = []
    for tf in tfs:
        d = control.sample_system(tf, dt, method="zoh")
        num = np.atleast_1d(np.squeeze(d.num[0][0])).astype(float)
        den = np.atleast_1d(np.squeeze(d.den[0][0])).astype(float)
        out.append((num / den[0], den / den[0]))
    return out


def _leading_zeros_stripped(coefficients: np.ndarray) -> np.ndarray:
    """``coefficients`` from the first non-zero one on (all zero: ``[0.0]``), as
    python-control's TransferFunction stores a polynomial."""
    nonzero = np.flatnonzero(coefficients)
    return coefficients[nonzero[0]:] if nonzero.size else np.zeros(1)


def dryden_zoh(sigmas: tuple[float, float, float], lengths: tuple[float, float, float],
               airspeed: float, dt: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """``discretise(dryden_transfer_functions(...), dt)`` without python-control: the same
    ``scipy.signal.cont2discrete`` call on the same polynomials, leading zeros stripped as
    control's TransferFunction does, so the coefficients are the same bit for bit (tested).
    Importing control (and the matplotlib it imports) took 0.5 s of an FMU's
    initialisation; scipy.signal is imported already."""
    from scipy.signal import cont2discrete

    out = []
    for num, den in dryden_polynomials(sigmas, lengths, airspeed):
        numd, dend, _ = cont2discrete(
            (_leading_zeros_stripped(np.array(num, dtype=float)),
             _leading_zeros_stripped(np.array(den, dtype=float))), dt, method="zoh")
        num_d = _leading_zeros_stripped(np.asarray(numd[0, :], dtype=float))
        den_d = _leading_zeros_stripped(np.asarray(dend, dtype=float))
        out.append((num_d / den_d[0], den_d / den_d[0]))
    return out


@functools.lru_cache(maxsize=64)
def dryden_filters(sigmas: tuple[float, float, float], lengths: tuple[float, float, float],
                   airspeed: float, dt: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """The discretised Dryden filters (b, a) of (u, v, w), read-only, remembered per process
    (the matrix exponentials of the ZOH discretisation cost more than an hour of flight)."""
    filters = dryden_zoh(sigmas, lengths, airspeed, dt)
    for pair in filters:
        for arr in pair:
            arr.setflags(write=False)
    return tuple(filters)


class Turbulence:
    """Dryden turbulence in path axes, generated in blocks at the internal step ``dt``.

    Picklable: the filters are arrays, the noise source a ``numpy.random.Generator``.
    """

    def __init__(self, level: str, scale: float, altitude_m: float, airspeed: float,
                 dt: float, rng: np.random.Generator, intermittency: float = 0.0,
                 patch_length_m: float = 2000.0) -> None:
        s = dryden_scales(level, altitude_m)
        self.intermittency = intermittency
        self.patch_phi = math.exp(-dt * airspeed / patch_length_m)
        self.patch_z = float(rng.standard_normal())
        self.sigmas = tuple(scale * x for x in s[:3])
        self.lengths = s[3:]
        self.dt = dt
        self.rng = rng
        self.active = level != "none" and scale > 0.0
        if self.active:
            self.filters = dryden_filters(self.sigmas, self.lengths, airspeed, dt)
            # start in the stationary state: filter a long prefix (discarded)
            self.zi = [np.zeros(max(len(a), len(b)) - 1) for b, a in self.filters]
            self.block(int(30 * max(self.lengths) / airspeed / dt) + 1)

    def block(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The next ``n`` samples of (u_g, v_g, w_g) [m/s]."""
        u, v, w, _ = self.block_with_envelope(n)
        return u, v, w

    def block_with_envelope(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray]:
        """The next ``n`` samples of (u_g, v_g, w_g) [m/s] and of the patch envelope [1].

        The envelope is the factor exp(lambda z - lambda^2) on the nominal Dryden intensities
        (ones without patches or without turbulence); the draws are those of :meth:`block`.
        """
        if not self.active:
            z = np.zeros(n)
            return z, z, z, np.ones(n)
        noise = self.rng.standard_normal((3, n)) * math.sqrt(math.pi / self.dt)
        out = []
        for i, (b, a) in enumerate(self.filters):
            y, self.zi[i] = lfilter(b, a, noise[i], zi=self.zi[i])
            out.append(y)
        if self.intermittency > 0.0:
            phi = self.patch_phi
            drive = self.rng.standard_normal(n) * math.sqrt(1.0 - phi * phi)
            z, zf = lfilter([1.0], [1.0, -phi], drive, zi=[phi * self.patch_z])
            self.patch_z = float(z[-1])
            lam = self.intermittency
            env = np.exp(lam * z - lam * lam)
            out = [y * env for y in out]
        else:
            env = np.ones(n)
        return out[0], out[1], out[2], env


def mean_wind(spec: WindSpec, h: float) -> tuple[float, float, float, float]:
    """(W_N, W_E, dW_N/dh, dW_E/dh) of the mean wind at altitude ``h`` [m]."""
    if spec.profile_exponent > 0.0:
        hh = max(h, 1.0)
        ratio = hh / spec.reference_altitude
        w = spec.speed * ratio**spec.profile_exponent
        dw = spec.profile_exponent * w / hh
    else:
        w, dw = spec.speed, 0.0
    c, s = math.cos(spec.direction), math.sin(spec.direction)
    return (w * c, w * s, dw * c, dw * s)


def gust_list(spec: WindSpec, duration_s: float, rng: np.random.Generator) -> np.ndarray:
    """All gusts of a flight as rows (t0, duration, peak north, peak east, peak down)."""
    rows = [(g.time_s, g.duration_s, g.amplitude * math.cos(g.direction),
             g.amplitude * math.sin(g.direction), g.vertical) for g in spec.gusts]
    if spec.gust_rate_per_hour > 0.0:
        count = rng.poisson(spec.gust_rate_per_hour * duration_s / 3600.0)
        times = np.sort(rng.uniform(0.0, duration_s, count))
        amps = rng.standard_normal(count) * spec.gust_amplitude
        dirs = rng.uniform(0.0, 2 * math.pi, count)
        vert = rng.standard_normal(count) * 0.3 * spec.gust_amplitude
        rows += [(t, spec.gust_duration_s, a * math.cos(d), a * math.sin(d), w)
                 for t, a, d, w in zip(times, amps, dirs, vert, strict=True)]
    return np.array(rows, dtype=float).reshape(-1, 5)


def gust_block(gusts: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gust wind (north, east, down) [m/s] at times ``t``: sum of 0.5 A (1 - cos(2 pi tau/T))."""
    gn = np.zeros_like(t)
    ge = np.zeros_like(t)
    gd = np.zeros_like(t)
    for t0, dur, an, ae, ad in gusts:
        inside = (t >= t0) & (t <= t0 + dur)
        if inside.any():
            shape = 0.5 * (1.0 - np.cos(2.0 * math.pi * (t[inside] - t0) / dur))
            gn[inside] += an * shape
            ge[inside] += ae * shape
            gd[inside] += ad * shape
    return gn, ge, gd
