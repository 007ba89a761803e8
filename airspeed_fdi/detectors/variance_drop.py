"""GLR for a drop of the variance of a signal: a clogging pitot stops seeing the gusts.

A blocked pitot line traps its pressure: the reading no longer follows the gusts that the
GPS and the thrust model still see, so the high-frequency power of the pitot reading
falls to the sensor's noise floor.  With d_t the tested samples (first differences of the
reading when ``difference`` is true: the gust-driven high-frequency content, free of the
slow airspeed level), zero mean and reference power P_ref = sigma_ref^2 under H0, the GLR
of "power P_1 < P_ref since L samples" with P_1 unknown is the chi-square closed form

    rho(L) = sum_{k<L} d_{t-k}^2 / (L P_ref),
    l(L)   = L/2 (rho - 1 - ln rho)   for rho < 1 (else 0),

maximised over L in [min_samples, window], counted in tested samples (Basseville &
Nikiforov 1993, Section 2.2 for the variance change of a Gaussian sequence).  The reference
P_ref is an exponentially weighted mean of d^2 with time constant ``reference_tau``, fed
only with samples that leave the window (so the onset cannot lower it) and frozen while
the statistic is at or above ``freeze_llr`` (the hold of the paper's gamma/2 rule,
generalised).  ``estimate`` is
rho at the best window (the surviving fraction of the power), ``onset`` its length - 1.

``reference = "external"``: the reference is a second signal y that sees the same gusts
(the GPS ground speed: a clogged pitot stops seeing them, the GPS does not), passed by
:meth:`VarianceDrop.set_reference` before each :meth:`VarianceDrop.update` and processed the
same way (block means, differences).  Over the same L tested samples, with sums of squares
S_x and S_y and the fault-free ratio g, the GLR of "var x = rho g^2 var y" against rho = 1,
both variances unknown (the two-sample F test), is

    rho(L) = S_x / (g^2 S_y),   l(L) = L ln((1 + rho) / (2 sqrt(rho)))   for rho < 1,

so a turbulence patch, which raises both powers, cancels; leaving a patch is no drop.
``reference_clip`` c > 0 clips each squared reference difference at c^2 times the mean of
the window's before it enters, so that one jump of the reference (a GPS velocity step, which
would inflate S_y and fake a drop of the pitot) adds at most c^2 times the level.

``block`` > 1 tests the means of consecutive blocks of inputs instead of single samples:
the sensor's white noise (sigma_n per sample) averages down to sigma_n / sqrt(block) while
gusts, whose power lies below V / L (~0.1 Hz for the MIL-HDBK-1797 L = 533 m at 50 m/s),
pass; at 10 Hz the first differences of single samples are dominated by the noise and do
not drop when the line clogs (measured in docs/v2-design.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airspeed_fdi.detectors._common import finite_sample, validate
from airspeed_fdi.params import param


@dataclass(frozen=True)
class VarianceDropParams:
    """Parameters of :class:`VarianceDrop`."""

    window: int = param(300, "samples", "longest window tested (largest onset age + 1)", lo=3)
    min_samples: int = param(20, "samples", "shortest window tested", lo=3)
    sigma_ref: float = param(1.0, "unit of d", "initial reference std of the tested samples "
                             "(fault-free data)", lo=0.0, strict_lo=True)
    reference_tau: float = param(3000.0, "samples", "time constant of the reference power",
                                 lo=1.0)
    freeze_llr: float = param(10.0, "nats", "reference frozen while statistic >= this",
                              lo=0.0)
    difference: bool = param(True, "", "test first differences of the input (true) or the "
                             "input itself")
    block: int = param(1, "samples", "input samples averaged into one tested sample (the "
                       "band where gusts dominate the sensor's white noise)", lo=1)
    reference: str = param("self", "", "self: the signal's own slow power; external: the "
                           "power of a reference signal over the same window (set_reference)",
                           choices=("self", "external"))
    reference_gain: float = param(1.0, "-", "external: fault-free ratio g of the std of the "
                                  "tested samples to the reference's", lo=0.0, strict_lo=True)
    reference_clip: float = param(
        0.0, "-", "external: each squared reference difference clipped at clip^2 times the "
        "mean of the window's (one jump of the reference, e.g. a GPS step, cannot fake a "
        "drop); 0 = off", lo=0.0)

    def __post_init__(self) -> None:
        validate(self)
        if self.min_samples > self.window:
            raise ValueError(f"VarianceDropParams.min_samples: must be <= window "
                             f"({self.window}), got {self.min_samples}")


@dataclass
class VarianceDrop:
    """Streaming variance-drop GLR (module docstring)."""

    params: VarianceDropParams = field(default_factory=VarianceDropParams)
    name: str = "variance_drop"
    statistic: float = field(init=False, default=0.0)
    estimate: float = field(init=False, default=1.0)
    onset: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self._lengths = np.arange(1.0, self.params.window + 1.0)
        self.reset()

    def reset(self) -> None:
        """Forget the window and return the reference to ``sigma_ref``."""
        p = self.params
        self._sq = np.zeros(p.window)  # d^2, newest first
        self._count = 0
        self._last: float | None = None
        self._acc, self._n_acc = 0.0, 0  # running sum and count of the current block
        self._ref_sq = np.zeros(p.window)  # reference d^2 over the same samples, newest first
        self._ref_acc, self._ref_last = 0.0, None
        self._ref_pending: float | None = None  # set_reference value for the next update
        self.reference_power = p.sigma_ref * p.sigma_ref
        self.statistic, self.estimate, self.onset = 0.0, 1.0, 0

    def set_reference(self, y: float) -> None:
        """Reference sample for the next :meth:`update` (``reference = "external"``)."""
        if self.params.reference != "external":
            raise ValueError(f"{self.name}: set_reference needs reference = 'external'")
        self._ref_pending = finite_sample(y, self.name + " reference")

    def update(self, x: float) -> float:
        """Add one sample of the monitored signal; returns the statistic (nats)."""
        x = finite_sample(x, self.name)
        p = self.params
        external = p.reference == "external"
        if external and self._ref_pending is None:
            raise ValueError(f"{self.name}: reference = 'external' needs set_reference(y) "
                             f"before each update")
        y, self._ref_pending = self._ref_pending, None
        if p.block > 1:  # one tested sample per block of p.block inputs (their mean)
            self._acc += x
            self._ref_acc += y if external else 0.0
            self._n_acc += 1
            if self._n_acc < p.block:
                return self.statistic
            x, self._acc, self._n_acc = self._acc / p.block, 0.0, 0
            y, self._ref_acc = (self._ref_acc / p.block if external else None), 0.0
        if p.difference:
            last, self._last = self._last, x
            last_y, self._ref_last = self._ref_last, y
            if last is None:
                return self.statistic
            d = x - last
            dy = y - last_y if external else 0.0
        else:
            d = x
            dy = y if external else 0.0
        if external:
            return self._update_external(d, dy)
        if self._count == p.window and self.statistic < p.freeze_llr:
            leaving = self._sq[-1]
            self.reference_power += (leaving - self.reference_power) / p.reference_tau
        self._sq[1:] = self._sq[:-1]
        self._sq[0] = d * d
        self._count = min(self._count + 1, p.window)
        n = self._count
        if n < p.min_samples:
            return self.statistic
        lengths = self._lengths[:n]
        rho = np.cumsum(self._sq[:n]) / (lengths * self.reference_power)
        rho = np.maximum(rho, 1e-300)
        llr = np.where(rho < 1.0, 0.5 * lengths * (rho - 1.0 - np.log(rho)), 0.0)
        return self._take_max(llr, rho)

    def _update_external(self, d: float, dy: float) -> float:
        p = self.params
        dy2 = dy * dy
        n = self._count
        if p.reference_clip > 0.0 and n >= p.min_samples:
            # the window's sum in sequence (np.cumsum, not the pairwise np.sum)
            level = float(np.cumsum(self._ref_sq[:n])[-1]) / n
            dy2 = min(dy2, p.reference_clip * p.reference_clip * level)
        self._sq[1:] = self._sq[:-1]
        self._sq[0] = d * d
        self._ref_sq[1:] = self._ref_sq[:-1]
        self._ref_sq[0] = dy2
        self._count = min(self._count + 1, p.window)
        n = self._count
        if n < p.min_samples:
            return self.statistic
        lengths = self._lengths[:n]
        sy = np.maximum(np.cumsum(self._ref_sq[:n]) * p.reference_gain ** 2, 1e-300)
        rho = np.maximum(np.cumsum(self._sq[:n]) / sy, 1e-300)
        llr = np.where(rho < 1.0, lengths * np.log((1.0 + rho) / (2.0 * np.sqrt(rho))), 0.0)
        return self._take_max(llr, rho)

    def _take_max(self, llr: np.ndarray, rho: np.ndarray) -> float:
        """Maximise the LLR over the onset (the first min_samples - 1 lengths excluded): set
        statistic, onset and the variance-ratio estimate; returns the statistic."""
        llr[: self.params.min_samples - 1] = 0.0
        a = int(np.argmax(llr))
        self.statistic = float(llr[a])
        self.onset = a
        self.estimate = float(rho[a]) if self.statistic > 0.0 else 1.0
        return self.statistic

    @property
    def reference_std(self) -> float:
        """Current reference std sqrt(P_ref) of the tested samples (unit of d)."""
        return math.sqrt(self.reference_power)
