"""The native C core against the library's Diagnoser (detection = "v2"), whole pipeline:
every output on the reference flights and on random traces (hypothesis, ci profile).

Tolerances: reals rel 1e-9, abs 1e-9 (in the output's unit; the C code follows the
library's operation order, so the differences are round-off of libm calls and of the
GLR sums); discrete outputs (alarm, fault code, holds, decisions, input_ok) exactly.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import ROOT, V2_SENSITIVE_THRESHOLDS
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(ROOT / "fmu_src"))
from native import core as nc  # noqa: E402

from airspeed_fdi import Diagnoser  # noqa: E402
from airspeed_fdi.check import read_csv  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.signals import INPUT_NAMES, OUTPUT_NAMES  # noqa: E402
from airspeed_fdi.v2_channels import v2_detector_names  # noqa: E402

#: the v2 preset at its sensitive thresholds, so that every faulty reference flight alarms
CONFIG = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml").replace(
    **V2_SENSITIVE_THRESHOLDS)
REL = ABS = 1e-9
DT = 0.1
FLIGHTS = ("fault_free", "pitot_step", "gps_bias", "pitot_clog", "thrust_loss")


def assert_outputs_equal(got: dict, want: dict[str, np.ndarray], what: str = "") -> None:
    """Every output of ``got`` (name -> values) equal to ``want``: reals within REL/ABS,
    discrete outputs exactly (by value)."""
    for name in OUTPUT_NAMES:
        values = np.asarray(got[name])
        msg = f"{what}: {name}" if what else name
        if want[name].dtype.kind == "f":
            np.testing.assert_allclose(values, want[name], rtol=REL, atol=ABS, err_msg=msg)
        else:
            np.testing.assert_array_equal(values, want[name], err_msg=msg)


@pytest.fixture(scope="module")
def core(tmp_path_factory: pytest.TempPathFactory) -> nc.NativeCore:
    try:
        return nc.NativeCore(nc.compile_core(tmp_path_factory.mktemp("native_eq")))
    except RuntimeError as exc:
        pytest.skip(str(exc))


def compare(core: nc.NativeCore, config: DiagnoserConfig, tel: dict[str, np.ndarray],
            what: str, engine: str = "auto") -> dict[str, np.ndarray]:
    want = Diagnoser(config, engine=engine).run(tel, DT)
    native = nc.NativeDiagnoser(core, nc.core_values(core, config))
    n = len(tel["v_pitot"])
    rows = [native.step(*(float(tel[k][i]) for k in INPUT_NAMES[:-1]),
                        bool(tel["gps_valid"][i]), DT) for i in range(n)]
    assert_outputs_equal({name: [r[name] for r in rows] for name in OUTPUT_NAMES}, want,
                         what)
    return want


@pytest.mark.parametrize("engine", ["auto", "reference"])
@pytest.mark.parametrize("flight", FLIGHTS)
def test_reference_flights(core: nc.NativeCore, flight: str, engine: str) -> None:
    """Against both library engines (the numba kernel when available, and the objects)."""
    assert CONFIG.detection == "v2"
    data = read_csv(ROOT / "tests" / "reference" / f"{flight}_in.csv")
    tel = {k: np.asarray(data[k]) for k in INPUT_NAMES}
    want = compare(core, CONFIG, tel, flight, engine)
    assert want["alarm"].any() == (flight != "fault_free")
    # the whole trace in one C call gives the same record as sample by sample
    trace = nc.NativeDiagnoser(core, nc.core_values(core, CONFIG)).run(tel, DT)
    assert_outputs_equal(trace, want)


#: the persistent jump's threshold low enough that it leads R2 at the pitot step by far
#: (and above its fault-free level on these flights, < 3 nats)
JUMP_LEADING = 10.0


def read_flight(flight: str) -> dict[str, np.ndarray]:
    data = read_csv(ROOT / "tests" / "reference" / f"{flight}_in.csv")
    return {k: np.asarray(data[k]) for k in INPUT_NAMES}


@pytest.mark.parametrize("engine", ["auto", "reference"])
def test_pitot_step_with_the_persistent_jump_leading(core: nc.NativeCore, engine: str) -> None:
    """r2.jump fires and is R2's strongest detector at the step: g2, fault_size_r2 (its
    size) and the roll-back at the alarm (its onset) come from it, in C as in Python."""
    config = CONFIG.replace(threshold_r2_jump=JUMP_LEADING)
    tel = read_flight("pitot_step")
    want = compare(core, config, tel, "pitot_step, jump leading", engine)
    out, stats = Diagnoser(config, engine=engine).run_with_statistics(tel, DT)
    np.testing.assert_array_equal(out["g2"], want["g2"])
    jump = stats["r2.jump"] / JUMP_LEADING
    led = np.flatnonzero((jump >= 1.0) & (out["g2"] == jump))
    # the jump is seen once p samples hold it, until the step enters the reference window
    assert led.size >= 1, "the jump must fire and lead R2"
    first = int(np.argmax(want["alarm"]))
    assert first == led[0] and want["fault_code"][first] == 1  # it raises the pitot alarm
    late = Diagnoser(config.replace(threshold_r2_jump=1e9), engine=engine).run(tel, DT)
    assert np.argmax(late["alarm"]) > first + 10  # without it the alarm comes later


#: R3's GPS-speed jump threshold at which it leads R3 at the GPS bias (~680 nats there;
#: < 8 nats on the fault-free flight), fixed here whatever the preset's calibration
GPS_JUMP_LEADING = 300.0


@pytest.mark.parametrize("gap, engine", [
    (None, "auto"), (None, "reference"), ((1990, 1997), "auto"), ((1996, 2000), "auto"),
    ((1996, 2000), "reference")])
def test_gps_bias_with_the_gps_jump(core: nc.NativeCore, gap: tuple[int, int] | None,
                                    engine: str) -> None:
    """r3.gps_jump (the GPS ground speed's persistent jump) leads R3 at the GPS bias
    (sample 2000) and raises the alarm; a GPS gap resets it (V2Channels.gps_lost): one
    that ends the reference span (n = 3 samples) before the bias leaves it seen, one up to
    the onset hides it; in C as in Python."""
    config = CONFIG.replace(threshold_r3_gps_jump=GPS_JUMP_LEADING)
    tel = read_flight("gps_bias")
    if gap:
        tel["gps_valid"] = tel["gps_valid"].copy()
        tel["gps_valid"][gap[0]:gap[1]] = False
    want = compare(core, config, tel, f"gps_bias, gps jump leading, gap {gap}", engine)
    out, stats = Diagnoser(config, engine=engine).run_with_statistics(tel, DT)
    jump = stats["r3.gps_jump"] / GPS_JUMP_LEADING
    led = np.flatnonzero((jump >= 1.0) & (out["g3"] == jump))
    first = int(np.argmax(want["alarm"]))
    if gap is None or gap[1] + 3 <= 2000:  # the reference window refilled before the bias
        assert led.size >= 1 and first == led[0] and want["fault_code"][first] == 2
    else:  # the window forgot the level before the bias
        assert led.size == 0 and np.nanmax(jump[1900:2100]) < 0.1 and first > 2010


@pytest.mark.parametrize("flight, field, value", [
    ("pitot_step", "threshold_r2_jump", JUMP_LEADING),
    ("gps_bias", "threshold_r3_gps_jump", GPS_JUMP_LEADING)])
def test_jump_threshold_retuned_mid_flight(core: nc.NativeCore, flight: str, field: str,
                                           value: float) -> None:
    """The jumps' thresholds are tunable: lowered 10 s before the fault, in the library
    (Diagnoser.set_thresholds) and in the core (adf_retune, as the FMUs do), the same record
    from then on, and not the record without the change."""
    tel = read_flight(flight)
    k = 1900
    head = {name: col[:k] for name, col in tel.items()}
    tail = {name: col[k:] for name, col in tel.items()}
    py = Diagnoser(CONFIG)
    py.run(head, DT)
    py.set_thresholds(CONFIG.replace(**{field: value}))
    want = py.run(tail, DT)
    native = nc.NativeDiagnoser(core, nc.core_values(core, CONFIG))
    for i in range(k):
        native.step(*(float(tel[name][i]) for name in INPUT_NAMES[:-1]),
                    bool(tel["gps_valid"][i]), DT)
    with pytest.raises(ValueError, match=f"DiagnoserConfig.{field}: must be > 0"):
        native.retune({field: 0.0})
    native.retune({field: value})
    assert_outputs_equal(native.run(tail, DT), want)
    untuned = Diagnoser(CONFIG).run(tel, DT)
    g = "g2" if field == "threshold_r2_jump" else "g3"
    assert not np.array_equal(want[g], untuned[g][k:])


@pytest.mark.parametrize("turn", [3.141592653589793, 0.0])
def test_gps_fault_return_waits_for_half_a_turn_as_the_library(core: nc.NativeCore,
                                                                turn: float) -> None:
    """v2_gps_return_turn_rad: the shipped thresholds, a GPS bias that comes and goes."""
    from conftest import gps_fault_episode

    config = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml").replace(
        v2_gps_return_turn_rad=turn)
    want = compare(core, config, gps_fault_episode(), f"gps return {turn}")
    assert want["normal_restored"].any() and want["alarm"].any()


@pytest.mark.parametrize("field, value", [
    ("v2_jump_persist_s", 6.5), ("v2_jump_persist_s", 0.04), ("v2_jump_reference_s", 6.46),
    ("v2_jump_reference_s", 0.0), ("threshold_r2_jump", -1.0),
    ("threshold_r3_gps_jump", 0.0)])
def test_persistent_jump_fields_refused_as_by_the_library(core: nc.NativeCore, field: str,
                                                         value: float) -> None:
    """Spans outside 1..64 samples and non-positive values: the library's message naming
    the field (the span's word for word; the bounds' as the core writes them, "> 0")."""
    with pytest.raises(ValueError) as want:
        Diagnoser(CONFIG.replace(**{field: value}))
    values = {**nc.core_values(core, CONFIG), field: value}
    with pytest.raises(ValueError, match=f"^DiagnoserConfig.{field}: must be ") as got:
        nc.NativeDiagnoser(core, values)
    if "samples" in str(want.value):
        assert str(got.value) == str(want.value)
    else:
        assert str(want.value).startswith(str(got.value).split(", got")[0])
    ok = {**values, field: 1e-3 if field.startswith("threshold") else 6.4}  # 64 samples
    nc.NativeDiagnoser(core, ok)
    Diagnoser(CONFIG.replace(**{field: ok[field]}))


#: the preset as calibrated: Huber c 3, its hold level and the turn gate on
PRESET = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")


@pytest.mark.parametrize("flight", FLIGHTS)
def test_reference_flights_at_the_preset_with_the_turn_gate(core: nc.NativeCore,
                                                            flight: str) -> None:
    """The calibrated preset (the turn gate closes in every turn of these circuits)."""
    assert PRESET.v2_turn_gate_rad < 1.0
    data = read_csv(ROOT / "tests" / "reference" / f"{flight}_in.csv")
    compare(core, PRESET, {k: np.asarray(data[k]) for k in INPUT_NAMES}, flight)


def random_flight(seed: int) -> dict[str, np.ndarray]:
    """A noisy 90 s flight with a random fault (pitot step or ramp, GPS step from 30-70 s),
    GPS gaps (3 %) and five non-finite pitot samples."""
    rng = np.random.default_rng(seed)
    n = 900
    t = np.arange(n) * DT
    v = 25.0 + np.cumsum(rng.normal(0.0, 0.05, n))
    tel = {"v_pitot": v + rng.normal(0.0, 0.5, n), "v_gps": v - 3.0 + rng.normal(0.0, 0.4, n),
           "psi_gps": 0.01 * t + rng.normal(0.0, 0.02, n), "theta": rng.normal(0.0, 0.03, n),
           "n_prop": 70.0 + 0.8 * (v - 25.0) + rng.normal(0.0, 1.0, n),
           "alpha": rng.normal(0.05, 0.01, n), "h_p": 300.0 + rng.normal(0.0, 2.0, n),
           "gps_valid": rng.random(n) > 0.03}
    onset = int(rng.integers(300, 700))
    kind = rng.integers(0, 3)
    if kind == 0:
        tel["v_pitot"][onset:] += rng.uniform(2.0, 8.0)
    elif kind == 1:
        tel["v_pitot"][onset:] += 0.05 * np.arange(n - onset)
    else:
        tel["v_gps"][onset:] += rng.uniform(2.0, 8.0)
    bad = rng.integers(0, n, 5)
    tel["v_pitot"][bad] = np.nan
    return tel


@settings(max_examples=15)
@given(st.integers(0, 2**32 - 1), st.sampled_from(("any", "two_of_three", "paper")))
def test_random_traces(core: nc.NativeCore, seed: int, rule: str) -> None:
    """Noisy flights with a random fault, GPS gaps and bad samples, settling at 20 s."""
    config = CONFIG.replace(settle_time=20.0, alarm_rule=rule)
    compare(core, config, random_flight(seed), f"seed {seed}")


@settings(max_examples=10)
@given(st.integers(0, 2**32 - 1), st.sampled_from((2e-6, 2e-5, 2e-4, 2e-3)))
def test_random_traces_with_the_drift(core: nc.NativeCore, seed: int, sigma: float) -> None:
    """The random flights with a short adaptation drift (3 + 5 s, average 1 s: its window
    full at 28 s) whose sigma ranges from raising the alarm as the window fills, with the
    resets of Theta_uu and u_hat (2e-6 .. 2e-4 on most seeds), to never leading R2 (2e-3):
    against the objects through GPS gaps and bad samples."""
    config = CONFIG.replace(settle_time=20.0, v2_drift_horizon_s=3.0,
                            v2_drift_reference_s=5.0, v2_drift_average_s=1.0,
                            v2_drift_sigma=sigma, threshold_r2_theta_drift=20.0)
    compare(core, config, random_flight(seed), f"seed {seed}, drift sigma {sigma}",
            engine="reference")


# ---------------------------------------------------------------- the adaptation drift
#: the drift's provisional calibration of docs/v2-design.md 9.3 (as the library's tests)
DRIFT = {"v2_drift_horizon_s": 60.0, "v2_drift_reference_s": 60.0,
         "v2_drift_average_s": 10.0, "v2_drift_sigma": 0.874e-3,
         "threshold_r2_theta_drift": 24.4}
DRIFT_PRESET = PRESET.replace(**DRIFT)
#: the drift's window (horizon + reference) in samples: statistic 0 until it is full
DRIFT_SPAN = 1200


def drift_flight(name: str) -> dict[str, np.ndarray]:
    """The drift's flights: the fault-free reference flight (300 s: its window fills at
    150 s + 120 s), and the closed-loop slow faults of tests/test_detectors_adaptation_drift
    (light turbulence, design seeds): a 30 % thrust loss reached in 60 s from 300 s, a 4 m/s
    pitot ramp at 0.35 m/s^2 from 300 s ("ramp_no_fix": without a GPS fix at the drift's
    alarm, so u_hat keeps its value there)."""
    if name == "fault_free":
        return read_flight("fault_free")
    from airspeed_fdi.campaign.backend import make_flight
    from airspeed_fdi.campaign.tasks import FlightTask

    if name == "thrust_loss":
        task = FlightTask(kind="thrust_loss", seed=7572, duration_s=450.0, turbulence="light",
                          magnitude=0.3, rate=0.005, onset_s=300.0, settle_s=150.0)
    else:
        task = FlightTask(kind="ramp", seed=7524, duration_s=372.0, turbulence="light",
                          magnitude=4.0, rate=0.35, onset_s=300.0, settle_s=150.0)
    tel = {k: np.asarray(v) for k, v in make_flight(task).telemetry.items()
           if k in INPUT_NAMES}
    tel.setdefault("gps_valid", np.ones(len(tel["v_pitot"]), bool))
    if name == "ramp_no_fix":
        tel["gps_valid"] = tel["gps_valid"].copy()
        tel["gps_valid"][RAMP_ALARM] = False
    return tel


#: the sample at which the drift raises the ramp's alarm (checked in the test below)
RAMP_ALARM = 3299


@pytest.fixture(scope="module")
def drift_runs(core: nc.NativeCore) -> dict[str, tuple[dict, dict, dict, list]]:
    """Per flight, computed once: (telemetry, the objects' record, their statistics, the
    core's records and statistics per sample)."""
    runs = {}
    for name in ("fault_free", "thrust_loss", "ramp", "ramp_no_fix"):
        tel = drift_flight(name)
        want, stats = Diagnoser(DRIFT_PRESET, engine="reference").run_with_statistics(tel, DT)
        native = nc.NativeDiagnoser(core, nc.core_values(core, DRIFT_PRESET))
        rows, table = [], []
        for i in range(len(tel["v_pitot"])):
            rows.append(native.step(*(float(tel[k][i]) for k in INPUT_NAMES[:-1]),
                                    bool(tel["gps_valid"][i]), DT))
            table.append(native.statistics())
        runs[name] = (tel, want, stats, rows, np.array(table))
    return runs


@pytest.mark.parametrize("flight", ["fault_free", "thrust_loss", "ramp", "ramp_no_fix"])
def test_drift_flights_equal_the_objects(core: nc.NativeCore, drift_runs: dict,
                                         flight: str) -> None:
    """The preset with the drift on: every output of the core (step by step and the whole
    trace in one call) equal to the objects' within the tolerances, discrete outputs
    exactly; every detector's statistic as run_with_statistics gives it (the drift's to the
    bit: the core sums Theta_uu in numpy's order)."""
    tel, want, stats, rows, table = drift_runs[flight]
    trace = nc.NativeDiagnoser(core, nc.core_values(core, DRIFT_PRESET)).run(tel, DT)
    assert_outputs_equal({name: [r[name] for r in rows] for name in OUTPUT_NAMES}, want,
                         f"{flight} (step)")
    assert_outputs_equal(trace, want, f"{flight} (trace)")
    assert list(stats) == list(v2_detector_names(DRIFT_PRESET))
    assert len(stats) == 12 and list(stats)[-1] == "r2.theta_drift"
    fed = ~np.isnan(stats["r2.theta_drift"])
    for k, name in enumerate(stats):
        np.testing.assert_allclose(table[fed, k], stats[name][fed], rtol=REL, atol=ABS,
                                   err_msg=f"{flight}: {name}")
    np.testing.assert_array_equal(table[fed, -1], stats["r2.theta_drift"][fed])
    drift = stats["r2.theta_drift"][fed]
    assert np.all(drift[:DRIFT_SPAN - 1] == 0.0) and np.all(drift[DRIFT_SPAN - 1:] > 0.0)


def test_drift_fault_free_stays_quiet(drift_runs: dict) -> None:
    _, want, stats, _, _ = drift_runs["fault_free"]
    drift = stats["r2.theta_drift"]
    assert np.count_nonzero(drift > 0.0) >= 200  # the window filled 30 s before the end
    assert not want["alarm"].any() and np.nanmax(drift) < DRIFT["threshold_r2_theta_drift"]


@pytest.mark.parametrize("flight", ["thrust_loss", "ramp", "ramp_no_fix"])
def test_drift_alarms_and_resets_the_observer_as_the_objects(drift_runs: dict,
                                                              flight: str) -> None:
    """The slow faults: the drift leads R2 at the alarm (g2 is its statistic), Theta_uu is
    put back to its reference mean (the samples 120-60 s before), u_hat to the rolled-back
    EKF's airspeed with a GPS fix (kept without one), and the fault isolated (thrust loss:
    propulsion, ramp: pitot); the core's record is the objects' (test above)."""
    tel, want, stats, rows, _ = drift_runs[flight]
    k = int(np.argmax(want["alarm"]))
    assert want["alarm"][k] and not want["alarm"][:k].any()
    if flight != "thrust_loss":
        assert k == RAMP_ALARM
    drift = stats["r2.theta_drift"][k] / DRIFT["threshold_r2_theta_drift"]
    assert drift >= 1.0 and want["g2"][k] == drift
    theta = want["theta_uu"]
    assert theta[k] == pytest.approx(theta[k - 1199:k - 599].mean(), rel=1e-12)
    assert abs(theta[k] - theta[k - 1]) > 2e-3  # the absorbed part taken back
    assert rows[k]["theta_uu"] == pytest.approx(theta[k - 1199:k - 599].mean(), rel=1e-12)
    jump = abs(want["u_hat"][k] - want["u_hat"][k - 1])
    if flight == "ramp_no_fix":
        assert not tel["gps_valid"][k]
        assert jump < 0.1, "without a fix u_hat keeps the observer's own step"
    else:
        assert jump > 0.5, "u_hat must be reset to the rolled-back EKF's airspeed"
    assert want["fault_code"][k + 100] == (3 if flight == "thrust_loss" else 1)


def test_drift_threshold_retuned_mid_flight(core: nc.NativeCore, drift_runs: dict) -> None:
    """threshold_r2_theta_drift is tunable: off (1e9) until 300 s, then lowered to the
    calibration, in the library (set_thresholds) and in the core (adf_retune): the same
    record, the ramp's drift alarm included."""
    tel = drift_runs["ramp"][0]
    k = 3000
    head = {name: col[:k] for name, col in tel.items()}
    tail = {name: col[k:] for name, col in tel.items()}
    off = DRIFT_PRESET.replace(threshold_r2_theta_drift=1e9)
    py = Diagnoser(off, engine="reference")
    py.run(head, DT)
    py.set_thresholds(DRIFT_PRESET)
    want = py.run(tail, DT)
    native = nc.NativeDiagnoser(core, nc.core_values(core, off))
    native.run(head, DT)
    with pytest.raises(ValueError, match="DiagnoserConfig.threshold_r2_theta_drift: must "
                                         "be > 0"):
        native.retune({"threshold_r2_theta_drift": 0.0})
    native.retune({"threshold_r2_theta_drift": DRIFT["threshold_r2_theta_drift"]})
    assert_outputs_equal(native.run(tail, DT), want)
    assert want["alarm"][RAMP_ALARM - k] and not want["alarm"][:RAMP_ALARM - k].any()


def test_drift_off_keeps_eleven_statistics(core: nc.NativeCore) -> None:
    """v2_drift_horizon_s = 0: no drift, the v2 detectors' 11 statistics."""
    native = nc.NativeDiagnoser(core, nc.core_values(core, PRESET))
    native.step(25.0, 22.0, 0.1, 0.0, 70.0, 0.05, 300.0, True, DT)
    assert len(native.statistics()) == 11
    native = nc.NativeDiagnoser(core, nc.core_values(core, DRIFT_PRESET))
    assert len(native.statistics()) == 12


@pytest.mark.parametrize("field, value", [
    ("v2_drift_average_s", 90.0), ("v2_drift_horizon_s", 0.04),
    ("v2_drift_reference_s", 0.04), ("v2_drift_average_s", 0.04),
    ("v2_drift_reference_s", 0.0), ("v2_drift_sigma", 0.0), ("v2_drift_horizon_s", -1.0),
    ("threshold_r2_theta_drift", -1.0)])
def test_drift_fields_refused_as_by_the_library(core: nc.NativeCore, field: str,
                                                value: float) -> None:
    """The drift's spans (under one sample, an average longer than the horizon) word for
    word as the library; non-positive values by the bounds, "> 0" / ">= 0"."""
    with pytest.raises(ValueError) as want:
        Diagnoser(DRIFT_PRESET.replace(**{field: value}))
    values = {**nc.core_values(core, DRIFT_PRESET), field: value}
    with pytest.raises(ValueError, match=f"^DiagnoserConfig.{field}: must be ") as got:
        nc.NativeDiagnoser(core, values)
    if "sample" in str(want.value) or "<=" in str(want.value):
        assert str(got.value) == str(want.value)
    else:
        assert str(want.value).startswith(str(got.value).split(", got")[0])


def test_drift_span_beyond_the_state_refused(core: nc.NativeCore) -> None:
    """The core's ring holds 4096 samples of Theta_uu (horizon + reference): a longer span,
    which the library runs, is refused naming both fields; 4096 samples are taken."""
    big = {"v2_drift_horizon_s": 300.0, "v2_drift_reference_s": 109.7}
    Diagnoser(DRIFT_PRESET.replace(**big))
    values = {**nc.core_values(core, DRIFT_PRESET), **big}
    with pytest.raises(ValueError, match=r"^DiagnoserConfig.v2_drift_horizon_s / "
                                         r"v2_drift_reference_s: 3000 \+ 1097 samples .* "
                                         r"at most 4096 samples"):
        nc.NativeDiagnoser(core, values)
    nc.NativeDiagnoser(core, {**values, "v2_drift_reference_s": 109.6})
