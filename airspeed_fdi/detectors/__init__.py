"""Change detectors for one residual stream, one sample at a time (diagnoser v2 research).

Every detector follows one contract, so that a residual channel can hold any of them:

* ``name: str`` and a frozen parameter dataclass ``params`` (units in the field metadata);
* ``update(x) -> float``: one sample in the residual's unit, returns ``statistic``; a
  non-finite ``x`` raises ValueError and leaves the state untouched;
* ``statistic: float``: a log-likelihood ratio (natural log) of "changed" against "no
  change"; thresholds compare against it.  Under H0 with white Gaussian input and a known
  onset it is chi2(1)/2 distributed (mean 1/2); maximised over onsets it is larger;
* ``reset()``; optional ``estimate`` (fault size, unit of x) and ``onset`` (samples since the
  estimated onset, 0 = this sample);
* plain floats and small numpy arrays: the objects pickle and deep-copy with their state.

Modules: :mod:`.step_glr` (additive step, unknown size and onset, through AR whitening),
:mod:`.ramp_glr` (additive ramp), :mod:`.persistent_jump` (a step's onset that
neither a gust nor a noise spike makes), :mod:`.variance_drop` (a clogging pitot stops seeing the
gusts), :mod:`.gust_intensity` (on-line gust intensity, a floating-threshold factor),
:mod:`.adaptation_drift` (an estimator's adapted parameter against its frozen past: the slow
faults the estimators absorb; fed a parameter, not a residual, so it is not in
:data:`DETECTORS`, the residual channels' registry).
"""

from airspeed_fdi.detectors.adaptation_drift import AdaptationDrift, AdaptationDriftParams
from airspeed_fdi.detectors.gust_intensity import GustIntensity, GustIntensityParams
from airspeed_fdi.detectors.matched_glr import (
    MatchedGLR,
    MatchedGLRParams,
    kalman_innovation_signature,
    whiten_signature,
)
from airspeed_fdi.detectors.persistent_jump import PersistentJump, PersistentJumpParams
from airspeed_fdi.detectors.ramp_glr import RampGLR, ramp_signature
from airspeed_fdi.detectors.step_glr import StepGLR, step_signature
from airspeed_fdi.detectors.variance_drop import VarianceDrop, VarianceDropParams

#: detector name -> class (the registry a channel configuration refers to)
DETECTORS = {cls.name: cls for cls in (StepGLR, RampGLR, VarianceDrop, GustIntensity,
                                       PersistentJump)}

__all__ = [
    "AdaptationDrift", "AdaptationDriftParams", "DETECTORS", "GustIntensity",
    "GustIntensityParams", "MatchedGLR", "MatchedGLRParams",
    "PersistentJump", "PersistentJumpParams", "RampGLR", "StepGLR", "VarianceDrop",
    "VarianceDropParams", "kalman_innovation_signature", "ramp_signature", "step_signature",
    "whiten_signature",
]
