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

#: the v2 preset at its sensitive thresholds, so that every faulty reference flight alarms
CONFIG = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml").replace(
    **V2_SENSITIVE_THRESHOLDS)
REL = ABS = 1e-9
DT = 0.1
FLIGHTS = ("fault_free", "pitot_step", "gps_bias", "pitot_clog", "thrust_loss")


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
    for name in OUTPUT_NAMES:
        got = np.array([r[name] for r in rows])
        if want[name].dtype.kind == "f":
            np.testing.assert_allclose(got, want[name], rtol=REL, atol=ABS,
                                       err_msg=f"{what}: {name}")
        else:
            np.testing.assert_array_equal(got.astype(want[name].dtype), want[name],
                                          err_msg=f"{what}: {name}")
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
    for name in OUTPUT_NAMES:
        if want[name].dtype.kind == "f":
            np.testing.assert_allclose(trace[name], want[name], rtol=REL, atol=ABS)
        else:
            np.testing.assert_array_equal(trace[name], want[name])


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
    got = native.run(tail, DT)
    for name in OUTPUT_NAMES:
        if want[name].dtype.kind == "f":
            np.testing.assert_allclose(got[name], want[name], rtol=REL, atol=ABS,
                                       err_msg=name)
        else:
            np.testing.assert_array_equal(got[name], want[name], err_msg=name)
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


@settings(max_examples=15)
@given(st.integers(0, 2**32 - 1), st.sampled_from(("any", "two_of_three", "paper")))
def test_random_traces(core: nc.NativeCore, seed: int, rule: str) -> None:
    """Noisy flights with a random fault, GPS gaps and bad samples, settling at 20 s."""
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
    config = CONFIG.replace(settle_time=20.0, alarm_rule=rule)
    compare(core, config, tel, f"seed {seed}")
