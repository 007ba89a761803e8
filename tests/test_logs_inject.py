"""Faults injected into logged pitot data: (45) step, (46) ramp, clog; spec parsing."""

import math

import numpy as np
import pytest

from airspeed_fdi.logs.inject import FaultSpec, fault_signal, inject, parse_fault

T = np.arange(0, 100, 0.1)


@pytest.mark.parametrize("text,spec", [
    ("step:8@600", FaultSpec("step", 600.0, amplitude=8.0)),
    ("step:-6.5@12.5", FaultSpec("step", 12.5, amplitude=-6.5)),
    ("ramp:5,0.35@600", FaultSpec("ramp", 600.0, amplitude=5.0, slope=0.35)),
    (" ramp : 7.5 , 0.5 @ 30 ", FaultSpec("ramp", 30.0, amplitude=7.5, slope=0.5)),
    ("clog@600", FaultSpec("clog", 600.0, tau_s=10.0)),
    ("clog:20@600", FaultSpec("clog", 600.0, tau_s=20.0)),
])
def test_parse_fault(text, spec):
    assert parse_fault(text) == spec


@pytest.mark.parametrize("text,message", [
    ("step@600", "expected step:A@T"), ("step:8", "expected step:A@T"),
    ("ramp:5@600", "expected step:A@T"), ("drift:1@2", "expected step:A@T"),
    ("step:x@600", "expected step:A@T"), ("ramp:5,0@600", "slope s_r must be > 0"),
    ("step:8@-1", "onset must be >= 0"), ("step:nan@5", "amplitude must be finite"),
])
def test_bad_fault_specs_are_explained(text, message):
    with pytest.raises(ValueError, match=message):
        parse_fault(text)


def test_step_is_45():
    f = fault_signal(FaultSpec("step", 40.0, amplitude=8.0), T, np.zeros_like(T))
    np.testing.assert_array_equal(f, np.where(T >= 40.0, 8.0, 0.0))


def test_ramp_is_46_counted_from_the_onset():
    f = fault_signal(FaultSpec("ramp", 40.0, amplitude=5.0, slope=0.5), T, np.zeros_like(T))
    expected = np.clip(0.5 * (T - 40.0), 0.0, 5.0)  # reaches A_r at T_f + A_r / s_r = 50 s
    np.testing.assert_allclose(f, expected, atol=1e-12)
    assert f[T < 40.0].max() == 0.0 and f[np.isclose(T, 50.0)][0] == pytest.approx(5.0)


def test_negative_ramp_falls_at_the_same_rate():
    f = fault_signal(FaultSpec("ramp", 10.0, amplitude=-2.0, slope=0.4), T, np.zeros_like(T))
    np.testing.assert_allclose(f, -np.clip(0.4 * (T - 10.0), 0.0, 2.0), atol=1e-12)


def test_clog_freezes_the_reading_with_its_time_constant():
    v = 20.0 + np.sin(T)  # the logged reading keeps moving
    spec = FaultSpec("clog", 30.0, tau_s=5.0)
    out, f = inject({"time": T, "v_pitot": v}, spec)
    v0 = v[np.flatnonzero(T >= 30.0)[0]]
    after = T >= 30.0
    expected = v0 + (v - v0) * np.exp(-(T - 30.0) / 5.0)
    np.testing.assert_allclose(out["v_pitot"][after], expected[after], atol=1e-12)
    np.testing.assert_array_equal(out["v_pitot"][~after], v[~after])
    assert abs(out["v_pitot"][-1] - v0) < 1e-5 * math.e  # frozen after 14 time constants
    np.testing.assert_allclose(out["v_pitot"] - v, f, atol=1e-12)


def test_injection_keeps_the_logged_noise_and_the_gaps():
    rng = np.random.default_rng(7)
    v = 18.0 + rng.normal(0, 0.5, T.size)
    v[100:105] = np.nan  # a gap in the log stays a gap
    tel = {"time": T, "v_pitot": v, "theta": np.zeros_like(T)}
    out, f = inject(tel, FaultSpec("step", 50.0, amplitude=8.0))
    after = T >= 50.0
    np.testing.assert_allclose(out["v_pitot"][after] - v[after], 8.0)
    assert np.isnan(out["v_pitot"][100:105]).all()
    assert out["theta"] is tel["theta"]  # other signals untouched
    assert tel["v_pitot"] is v and not np.shares_memory(out["v_pitot"], v)


def test_labels_and_slugs():
    assert FaultSpec("ramp", 600.0, amplitude=5.0, slope=0.35).slug == "ramp+5x0.35@600"
    assert FaultSpec("step", 600.0, amplitude=-8.0).label == "step -8 m/s at 600 s"
    assert FaultSpec("clog", 5.0, tau_s=3.0).slug == "clog3@5"
