"""The native core's matched-GLR loops (adf_core.c ``glr_ages``, the running sums of a
signature without a known tail, and ``tail_ages``, the prefix-sum form of the affine (step,
ramp) and geometric (innovation signature) tails): their scalar, SSE2 and run-time AVX2 and
AVX-512 versions (compiled with ``-DADF_SIMD=0/1/2/3``; 3 is the shipped one) give the same
numbers bit for bit, and the sums stay right across their relocation (every ADF_GLR_RING -
window samples, which the reference flights never reach) and the prefix sums' restarts.

Tolerances: between the versions none (equal bits: each lane does the scalar sums, and a
maximum does not depend on the order of comparison); against the library as
tests/test_native_core.py (rel 1e-11 on the statistic and the estimate, onsets equal).
"""

from __future__ import annotations

import ctypes as C
import sys

import numpy as np
import pytest
from conftest import ROOT, V2_SENSITIVE_THRESHOLDS
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import build as nb  # noqa: E402
from native import core as nc  # noqa: E402

from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.detectors import (  # noqa: E402
    MatchedGLRParams,
    RampGLR,
    StepGLR,
    kalman_innovation_signature,
    whiten_signature,
)

#: ADF_SIMD: scalar, SSE2, SSE2 + AVX2, SSE2 + AVX2 + AVX-512F (the last two chosen by the
#: CPU at run time: on a CPU without AVX-512F level 3 runs level 2's code)
LEVELS = (0, 1, 2, 3)
AR = (0.4, 0.3)


@pytest.fixture(scope="module")
def cores(tmp_path_factory: pytest.TempPathFactory) -> dict[int, nc.NativeCore]:
    out = {}
    for level in LEVELS:
        try:
            lib = nc.compile_core(tmp_path_factory.mktemp(f"simd{level}"),
                                  defines={"ADF_SIMD": level})
        except RuntimeError as exc:
            pytest.skip(str(exc))
        out[level] = nc.NativeCore(lib)
    return out


def test_flags_are_the_fmus() -> None:
    """The ctypes core is compiled as the shipped binaries are (no -march, no FMA)."""
    assert nc.OPT_FLAGS == nb.OPT_FLAGS
    assert not any(f.startswith("-march") or f == "-ffast-math" for f in nb.OPT_FLAGS)


def signature(shape: int, window: int) -> np.ndarray | None:
    """Shape 2: the whitened innovation signature of K = 0.18 (geometric tail), 3: an
    explicit signature without a known tail (1 / (k + 1), whitened); else None."""
    if shape == 2:
        return whiten_signature(kalman_innovation_signature(0.18, window), AR)
    if shape == 3:
        return whiten_signature(1.0 / (1.0 + np.arange(window, dtype=float)), AR)
    return None


def glr_trace(core: nc.NativeCore, window: int, shape: int, robust: int,
              xs: np.ndarray) -> np.ndarray:
    """(statistic, estimate, onset) after every sample of a fresh GLR (shape 0 step, 1
    ramp, 2 and 3 explicit signatures, see ``signature``)."""
    g = nc.Glr()
    arr = (C.c_double * 2)(*AR)
    sig = signature(shape, window)
    c_sig = None if sig is None else (C.c_double * window)(*sig)
    assert core.lib.adf_glr_init(C.byref(g), window, 0.3, arr, robust, 1.345, min(shape, 2),
                                 c_sig) == 0
    assert g.tail == (1 if shape < 2 else 2 if shape == 2 and window >= 4 else 0)
    out = np.empty((len(xs), 3))
    for k, x in enumerate(xs):
        out[k, 0] = core.lib.adf_glr_update(C.byref(g), float(x))
        out[k, 1:] = g.estimate, g.onset
    return out


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from((0, 1, 2, 3)), st.sampled_from((0, 1, 2)),
       st.sampled_from((3, 5, 17, 100, 301, 1999, 2048)))
def test_glr_versions_agree_bit_for_bit(cores: dict[int, nc.NativeCore], seed: int,
                                        shape: int, robust: int, window: int) -> None:
    """Windows around the vector widths and up to ADF_MAX_GLR, relocations included
    (2048: every 64 samples), a step at the middle and ties (a run of zeros)."""
    rng = np.random.default_rng(seed)
    n = 700
    xs = rng.normal(0.0, 0.3, n) + np.where(np.arange(n) > n // 2, 1.0, 0.0)
    xs[100:140] = 0.0  # equal l at several ages
    want = glr_trace(cores[0], window, shape, robust, xs)
    for level in LEVELS[1:]:
        got = glr_trace(cores[level], window, shape, robust, xs)
        np.testing.assert_array_equal(got, want, err_msg=f"ADF_SIMD={level}")


@pytest.mark.parametrize(("window", "shape"), [(2048, 0), (1500, 1), (300, 1), (2048, 2),
                                               (300, 2)])
def test_glr_across_relocations_against_the_library(cores: dict[int, nc.NativeCore],
                                                     window: int, shape: int) -> None:
    """StepGLR / RampGLR / the innovation-signature GLR over 2 600 samples: the sums move
    40, 4, 1, 40 and 1 times, the prefix sums restart 40 times (every 64 samples; the
    geometric one 130 times)."""
    rng = np.random.default_rng(window)
    n = 2600
    xs = rng.normal(0.0, 0.3, n) + np.where(np.arange(n) > 2000, 0.8, 0.0)
    sig = signature(shape, window)
    params = MatchedGLRParams(window=window, sigma=0.3, ar=AR, robust="huber",
                              signature=() if sig is None else tuple(sig))
    py = (RampGLR if shape == 1 else StepGLR)(params)
    got = glr_trace(cores[2], window, shape, 1, xs)
    for k, x in enumerate(xs):
        a = py.update(float(x))
        assert nc.is_close(got[k, 0], a, 1e-11, 1e-12), k
        assert got[k, 2] == py.onset, k
        assert nc.is_close(got[k, 1], py.estimate, 1e-11, 1e-12), k


def test_diagnoser_versions_agree_bit_for_bit(cores: dict[int, nc.NativeCore]) -> None:
    """The whole native diagnoser (adf_run_trace, the v2 preset at its sensitive
    thresholds) over a 10 min noisy flight with a pitot step, settling at 20 s (5 800 fed
    samples: the 30 s GLRs' sums move 3 times)."""
    rng = np.random.default_rng(7)
    n = 6000
    v = 25.0 + np.cumsum(rng.normal(0.0, 0.03, n))
    tel = {"v_pitot": v + rng.normal(0.0, 0.5, n), "v_gps": v - 3.0 + rng.normal(0.0, 0.4, n),
           "psi_gps": rng.normal(0.0, 0.02, n), "theta": rng.normal(0.0, 0.03, n),
           "n_prop": 70.0 + 0.8 * (v - 25.0) + rng.normal(0.0, 1.0, n),
           "alpha": rng.normal(0.05, 0.01, n), "h_p": np.full(n, 300.0),
           "gps_valid": rng.random(n) > 0.02}
    tel["v_pitot"][4500:] += 4.0
    config = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")
    config = config.replace(settle_time=20.0, **V2_SENSITIVE_THRESHOLDS)
    runs = {level: nc.NativeDiagnoser(core, nc.core_values(core, config)).run(tel, 0.1)
            for level, core in cores.items()}
    assert runs[0]["alarm"].any()
    for level in LEVELS[1:]:
        for name, want in runs[0].items():
            np.testing.assert_array_equal(runs[level][name], want,
                                          err_msg=f"ADF_SIMD={level}: {name}")
