"""n_prop from throttle when the log has no propeller speed (airspeed_fdi.logs.nprop_fallback)."""

import numpy as np
import pytest

from airspeed_fdi.atmosphere import isa_density
from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.nprop_fallback import (
    default_window,
    fit_throttle_map,
    required_shaft_speed,
)
from airspeed_fdi.logs.writers import write_ulog
from airspeed_fdi.propeller import PropellerModel
from airspeed_fdi.signals import TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

CONFIG = DiagnoserConfig()


def test_required_shaft_speed_balances_thrust_against_drag_and_gravity():
    u, du, theta, h = 50.0, 0.3, 0.05, 500.0
    n = required_shaft_speed(np.array([u]), np.array([du]), np.array([theta]),
                             np.array([h]), CONFIG)[0]
    rho = isa_density(h)
    prop = PropellerModel(CONFIG.prop_diameter, CONFIG.k_t0, CONFIG.k_t1)
    thrust = prop.thrust(n, u, rho)
    drag = 0.5 * rho * CONFIG.wing_area * u * u * CONFIG.theta_uu0  # (29), negative
    # (18): m du/dt = -m g sin(theta) + F_Ax + F_T
    assert CONFIG.mass * du == pytest.approx(
        -CONFIG.mass * 9.80665 * np.sin(theta) + drag + thrust, rel=1e-10)


def test_no_solution_is_nan():
    # a steep dive needs negative thrust: no positive shaft speed delivers it
    n = required_shaft_speed(np.array([50.0]), np.array([0.0]), np.array([-0.9]),
                             np.array([0.0]), CONFIG)
    assert np.isnan(n[0])


@pytest.fixture(scope="module")
def flight():
    tr = synthetic_flight(duration=600.0, seed=11)
    return {k: tr[k] for k in TELEMETRY_NAMES}


def test_fitted_map_reproduces_the_shaft_speed(flight):
    """The synthetic flight's n_prop satisfies the same force balance and its throttle is
    n / n_max: the map fitted on the first 300 s predicts n on the last 300 s."""
    fmap = fit_throttle_map(flight, CONFIG, (0.0, 300.0))
    assert fmap.n_samples > 2900
    late = flight["time"] >= 300.0
    err = fmap(flight["throttle"][late]) - flight["n_prop"][late]
    assert np.sqrt(np.mean(err ** 2)) < 0.01 * np.mean(flight["n_prop"])
    assert fmap.describe()["model"].startswith("n = ")


def test_too_few_samples_names_the_window(flight):
    with pytest.raises(ValueError, match=r"only \d+ usable samples .* window 0-2 s"):
        fit_throttle_map(flight, CONFIG, (0.0, 2.0))


def test_default_window_is_the_first_third_at_most_600_s():
    assert default_window(np.arange(0, 900.1, 0.1))[1] == pytest.approx(300.0, abs=1e-6)
    assert default_window(np.arange(0, 3600.0, 0.1))[1] == pytest.approx(600.0, abs=1e-6)


def test_log_without_rpm_gets_the_flagged_fallback(flight, tmp_path):
    tel = {k: v for k, v in flight.items() if k != "n_prop"}
    log = read_log(write_ulog(tmp_path / "norpm.ulg", tel), fit_window=(0.0, 300.0))
    report = log.report
    assert report.nprop_from_throttle
    assert report.nprop_fallback["fit_stop_s"] == 300.0
    assert report.signals["n_prop"].source == "throttle map (actuator_controls_0.control[3])"
    assert "flag: n_prop derived from throttle" in report.text()
    assert any("no propeller speed in the log" in w for w in report.warnings)
    err = log.telemetry["n_prop"] - flight["n_prop"]
    assert np.sqrt(np.mean(err ** 2)) < 0.01 * np.mean(flight["n_prop"])


def test_no_rpm_and_no_throttle_is_warned(flight, tmp_path):
    tel = {k: v for k, v in flight.items() if k not in ("n_prop", "throttle")}
    log = read_log(write_ulog(tmp_path / "bare.ulg", tel))
    assert not log.report.nprop_from_throttle
    assert np.isnan(log.telemetry["n_prop"]).all()
    assert any("no propeller speed and no throttle" in w for w in log.report.warnings)


def test_fallback_can_be_switched_off(flight, tmp_path):
    tel = {k: v for k, v in flight.items() if k != "n_prop"}
    log = read_log(write_ulog(tmp_path / "norpm.ulg", tel), nprop_fallback=False)
    assert not log.report.nprop_from_throttle
    assert np.isnan(log.telemetry["n_prop"]).all()
