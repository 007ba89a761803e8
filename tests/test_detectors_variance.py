"""Tests of the variance-drop GLR and the gust-intensity estimate (airspeed_fdi.detectors)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from airspeed_fdi.detectors import (
    GustIntensity,
    GustIntensityParams,
    VarianceDrop,
    VarianceDropParams,
)


def _gusty(rng: np.random.Generator, n: int, sigma: float = 1.0) -> np.ndarray:
    """A pitot-like reading: 50 m/s plus a first-order gust process (AR(1), phi 0.9)."""
    g = np.zeros(n)
    for k in range(1, n):
        g[k] = 0.9 * g[k - 1] + sigma * rng.normal()
    return 50.0 + g


def test_variance_drop_hand_computed() -> None:
    det = VarianceDrop(VarianceDropParams(window=5, min_samples=3, sigma_ref=1.0,
                                          difference=False))
    for _ in range(5):
        det.update(0.5)
    rho = 0.25  # every sample 0.5^2 against P_ref = 1
    assert det.statistic == pytest.approx(2.5 * (rho - 1.0 - math.log(rho)), rel=1e-14)
    assert det.onset == 4
    assert det.estimate == pytest.approx(rho, rel=1e-14)


def test_variance_drop_too_few_samples_and_increase() -> None:
    det = VarianceDrop(VarianceDropParams(window=10, min_samples=4, sigma_ref=1.0,
                                          difference=False))
    for _ in range(3):
        assert det.update(0.0) == 0.0  # fewer than min_samples
    det.reset()
    for _ in range(10):
        det.update(3.0)  # a variance increase is not a drop
    assert det.statistic == 0.0
    assert det.estimate == 1.0


def test_variance_drop_h0_distribution() -> None:
    """One window length L = 200 on N(0, 1): zero half the time, else ~ chi2(1)/2."""
    rng = np.random.default_rng(21)
    vals = []
    for _ in range(1000):
        det = VarianceDrop(VarianceDropParams(window=200, min_samples=200, sigma_ref=1.0,
                                              difference=False))
        for x in rng.normal(size=200):
            det.update(x)
        vals.append(det.statistic)
    vals = np.array(vals)
    assert 0.42 < np.mean(vals == 0.0) < 0.60
    assert np.mean(vals[vals > 0]) == pytest.approx(0.5, abs=0.12)


def test_clog_signature_detected_and_reference_frozen() -> None:
    """A reading that freezes (trapped pressure, sensor noise only) after 2000 samples."""
    rng = np.random.default_rng(22)
    x = _gusty(rng, 3000)
    x[2000:] = x[2000] + 0.05 * rng.normal(size=1000)
    p = VarianceDropParams(window=300, min_samples=50, sigma_ref=1.0, reference_tau=1000.0,
                           freeze_llr=10.0)
    det = VarianceDrop(p)
    stat = np.array([det.update(v) for v in x])
    h0_max = stat[400:2000].max()
    assert h0_max < 15.0
    assert stat[2050] > 3 * h0_max  # 5 s after the clog at 10 Hz
    assert stat[-1] > 100.0  # still alarming: the reference did not learn the clog
    assert det.reference_std == pytest.approx(1.0, rel=0.2)
    assert det.estimate < 0.02


def test_variance_drop_block_means() -> None:
    """block = 4: one tested sample (the mean of 4 inputs) per 4 inputs."""
    det = VarianceDrop(VarianceDropParams(window=5, min_samples=3, sigma_ref=1.0,
                                          difference=False, block=4))
    for _ in range(19):
        det.update(0.5)
    assert det.statistic == pytest.approx(2.0 * (0.25 - 1.0 - math.log(0.25)), rel=1e-14)
    det.update(0.5)  # completes the 5th block
    assert det.statistic == pytest.approx(2.5 * (0.25 - 1.0 - math.log(0.25)), rel=1e-14)


def _gust_noise(rng: np.random.Generator, n: int) -> np.ndarray:
    """Slow gusts (AR(1), 10-s time constant at 10 Hz, std 0.7) under white noise 0.3."""
    g = np.zeros(n)
    for k in range(1, n):
        g[k] = 0.99 * g[k - 1] + 0.1 * rng.normal()
    return 50.0 + g + 0.3 * rng.normal(size=n)


def test_block_means_see_the_clog_under_white_noise() -> None:
    """Single 0.1-s differences are noise-dominated and barely drop; 1-s means do."""
    rng = np.random.default_rng(24)
    n, onset = 8000, 6000
    x = _gust_noise(rng, n)
    x[onset:] = x[onset] + 0.3 * rng.normal(size=n - onset)  # clogged: noise only
    ratio = {}
    for block in (1, 10):
        ref = x[:onset][: onset // block * block].reshape(-1, block).mean(axis=1)
        det = VarianceDrop(VarianceDropParams(
            window=600 // block, min_samples=100 // block, block=block,
            sigma_ref=float(np.std(np.diff(ref))), reference_tau=1e6))
        s = np.array([det.update(v) for v in x])
        ratio[block] = s[onset + 600] / s[1000:onset].max()
    assert ratio[10] > 3.0  # 60 s after the clog, three times the fault-free maximum
    assert ratio[1] < ratio[10] / 2.0


def test_external_reference_closed_form_and_patch() -> None:
    """F form l = L ln((1 + rho) / (2 sqrt rho)); a patch in both signals is no drop."""
    det = VarianceDrop(VarianceDropParams(window=4, min_samples=3, difference=False,
                                          reference="external", reference_gain=2.0))
    for _ in range(4):
        det.set_reference(1.0)
        det.update(1.0)  # rho = 1 / (4 * 1)
    rho = 0.25
    assert det.statistic == pytest.approx(4 * math.log((1 + rho) / (2 * math.sqrt(rho))),
                                          rel=1e-14)
    rng = np.random.default_rng(25)
    n, onset = 8000, 6000
    gust = _gust_noise(rng, n) - 50.0
    gust[3000:4000] *= 3.0  # a patch seen by both
    pitot = 50.0 + gust + 0.05 * rng.normal(size=n)
    pitot[onset:] = pitot[onset] + 0.05 * rng.normal(size=n - onset)
    gps = 20.0 + gust + 0.05 * rng.normal(size=n)
    det = VarianceDrop(VarianceDropParams(window=120, min_samples=10, block=10,
                                          reference="external"))
    s = []
    for xp, xg in zip(pitot, gps, strict=True):
        det.set_reference(xg)
        s.append(det.update(xp))
    s = np.array(s)
    assert s[6600] > 5 * s[1000:onset].max()


def test_external_reference_needed() -> None:
    det = VarianceDrop(VarianceDropParams(reference="external"))
    with pytest.raises(ValueError, match="needs set_reference"):
        det.update(1.0)
    with pytest.raises(ValueError, match="variance_drop reference: sample must be"):
        det.set_reference(math.nan)
    with pytest.raises(ValueError, match="set_reference needs reference = 'external'"):
        VarianceDrop().set_reference(1.0)


def test_variance_drop_pickle_and_bad_input() -> None:
    det = VarianceDrop(VarianceDropParams(window=20, min_samples=5))
    rng = np.random.default_rng(2)
    for v in rng.normal(size=30):
        det.update(v)
    clone, copied = pickle.loads(pickle.dumps(det)), copy.deepcopy(det)
    more = rng.normal(size=5)
    a = [det.update(v) for v in more]
    assert a == [clone.update(v) for v in more] == [copied.update(v) for v in more]
    before = (det.statistic, det.reference_power, det._sq.copy())
    with pytest.raises(ValueError, match="variance_drop: sample must be a finite number"):
        det.update(math.nan)
    assert (det.statistic, det.reference_power) == before[:2]
    np.testing.assert_array_equal(det._sq, before[2])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"window": 2}, "window: must be >= 3"),
    ({"min_samples": 2}, "min_samples: must be >= 3"),
    ({"window": 10, "min_samples": 20}, "min_samples: must be <= window"),
    ({"sigma_ref": -1.0}, "sigma_ref: must be > 0"),
    ({"reference_tau": 0.5}, "reference_tau: must be >= 1"),
    ({"block": 0}, "block: must be >= 1"),
])
def test_variance_drop_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=f"VarianceDropParams.{match}"):
        VarianceDropParams(**kwargs)


def test_gust_intensity_hand_computed() -> None:
    det = GustIntensity(GustIntensityParams(tau=10.0, sigma_ref=1.0, clip=3.0))
    det.update(0.0)  # first sample: no difference yet
    assert det.statistic == 0.0 and det.power == 1.0
    det.update(2.0)  # d = 2, d^2 = 4 < 9 P: P = 1 + (4 - 1) / 10
    assert det.power == pytest.approx(1.3, rel=1e-14)
    assert det.factor == pytest.approx(1.3, rel=1e-14)
    assert det.statistic == pytest.approx(0.5 * 19.0 * (0.3 - math.log(1.3)), rel=1e-13)
    assert det.estimate == pytest.approx(math.sqrt(1.3), rel=1e-14)


def test_gust_intensity_tracks_level_and_resists_a_step() -> None:
    rng = np.random.default_rng(23)
    p = GustIntensityParams(tau=50.0, sigma_ref=1.0, clip=3.0, difference=False)
    det = GustIntensity(p)
    for v in rng.normal(0.0, 1.0, 2000):
        det.update(v)
    assert det.factor == pytest.approx(1.0, abs=0.5)
    calm = det.power
    det.update(1000.0)  # one fault jump: at most (c^2 - 1) P / tau more
    assert det.power <= calm * (1.0 + 8.0 / 50.0) + 1e-12
    for v in rng.normal(0.0, 3.0, 1000):  # a patch three times as strong
        det.update(v)
    assert det.factor == pytest.approx(9.0, rel=0.35)
    assert det.statistic > 100.0


def test_gust_intensity_pickle_and_bad_input() -> None:
    det = GustIntensity()
    for v in (50.0, 50.5, 49.7):
        det.update(v)
    clone = pickle.loads(pickle.dumps(det))
    assert clone.update(50.1) == copy.deepcopy(det).update(50.1) == det.update(50.1)
    state = det.__dict__.copy()
    with pytest.raises(ValueError, match="gust_intensity: sample must be a finite number"):
        det.update(math.inf)
    assert det.__dict__ == state
    with pytest.raises(ValueError, match="GustIntensityParams.clip: must be >= 1"):
        GustIntensityParams(clip=0.5)
    with pytest.raises(ValueError, match="GustIntensityParams.sigma_ref: must be > 0"):
        GustIntensityParams(sigma_ref=0.0)
