"""The Cyclone2 example end to end: fit + calibrate --logs + replay on the real-flight trace
(tests/data/cyclone2_telemetry.csv); the outcome docs/logs.md reports, from the library's
defaults (the paper's scheme) and from the shipped diagnoser v2 (``--base``)."""

import importlib.util
from pathlib import Path

import pytest

from airspeed_fdi.config import DiagnoserConfig

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "replay_cyclone2.py"


V2_BASE = Path(__file__).resolve().parents[1] / "models" / "diagnoser_banshee.toml"


def _example(out, *extra):
    spec = importlib.util.spec_from_file_location("replay_cyclone2", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--out", str(out), *extra]) == 0
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return _example(tmp_path_factory.mktemp("cyclone2"))


@pytest.fixture(scope="module")
def run_v2(tmp_path_factory):
    return _example(tmp_path_factory.mktemp("cyclone2_v2"), "--base", str(V2_BASE))


def _results(run):
    return {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]]
            for r in (run / "results.md").read_text().splitlines()[2:]}


def test_fit_keeps_the_data_sheet_and_fits_the_rest(run):
    cfg = DiagnoserConfig.from_toml(run / "cyclone2.toml")
    assert (cfg.mass, cfg.wing_area, cfg.k_t0, cfg.settle_time) == (1.0, 0.2, 0.2998, 15.0)
    assert -0.6 < cfg.k_t1 < -0.1 and 0.01 < cfg.ekf_r < 0.3
    text = (run / "cyclone2.toml").read_text()
    assert "k_t1: not identified by these flights" in text or "k_t1 = " in text
    cal = DiagnoserConfig.from_toml(run / "calibration" / "thresholds.toml")
    assert cal.replace(gamma1=1, gamma2=1, gamma3=1) == cfg.replace(gamma1=1, gamma2=1,
                                                                    gamma3=1)
    assert "takes 300 fault-free hours" in (run / "calibration" / "calibration.md").read_text()


def _assert_quiet_and_steps_found_as_pitot(rows) -> None:
    """The replays' table: the fault-free flight raises no alarm, every +-5 / +-8 m/s step
    is found within 3 s as pitot, with no alarm before its onset."""
    assert rows["fault free"][0] == "0 alarm(s)"
    for case in ("step +5 m/s at 35 s", "step -5 m/s at 35 s", "step +8 m/s at 35 s",
                 "step -8 m/s at 35 s", "step +5 m/s at 65 s"):
        delay, isolated, before = rows[case]
        assert float(delay) < 3.0 and isolated == "pitot" and before == "0", case


def test_fault_free_quiet_and_steps_found_as_pitot(run):
    _assert_quiet_and_steps_found_as_pitot(_results(run))


def test_v2_base_gets_the_cyclone2_noise_and_thresholds(run_v2):
    """From the shipped v2 design: the fit sets the Cyclone2's own v2 noise model, the
    calibration all 11 thresholds (one flight: point estimates, warned as too few blocks),
    and the replays keep the fault-free flight quiet and find the steps as pitot."""
    from airspeed_fdi.identify.simcheck import thresholds

    base = DiagnoserConfig.from_toml(V2_BASE)
    cfg = DiagnoserConfig.from_toml(run_v2 / "cyclone2.toml")
    assert cfg.detection == "v2" and (cfg.mass, cfg.settle_time) == (1.0, 15.0)
    for k in ("r1_sigma", "r2_sigma", "r3_sigma", "v2_gust_p_ref", "clog_ratio"):
        assert getattr(cfg, k) != getattr(base, k), k
    assert "diagnoser v2 noise (fit_v2_noise)" in (run_v2 / "cyclone2.toml").read_text()
    cal = DiagnoserConfig.from_toml(run_v2 / "calibration" / "thresholds.toml")
    th, th_cfg = thresholds(cal), thresholds(cfg)
    assert len(th) == 12 and all(th[k] != th_cfg[k] for k in th if k != "hold_fraction")
    md = (run_v2 / "calibration" / "calibration.md").read_text()
    assert "v2 thresholds for 0.01 false alarms/h" in md and "only 7 10-s block maxima" in md
    _assert_quiet_and_steps_found_as_pitot(_results(run_v2))


@pytest.mark.slow
@pytest.mark.parametrize("which", ["run", "run_v2"])
def test_the_generic_fmu_with_the_calibrated_values_alarms_as_the_library(which, request,
                                                                          diagnoser_fmu):
    """The calibrated TOML's [diagnoser] values are the FMU's parameter names: set as start
    values (what ``replay --via-fmu`` does), the diagnoser FMU gives the library's alarm
    (the paper's scheme and diagnoser v2 alike)."""
    from airspeed_fdi.logs import read_log
    from airspeed_fdi.logs.inject import parse_fault
    from airspeed_fdi.logs.replay import replay

    run = request.getfixturevalue(which)

    cfg = DiagnoserConfig.from_toml(run / "calibration" / "thresholds.toml")
    log = read_log(Path(__file__).parent / "data" / "cyclone2_telemetry.csv",
                   config=cfg).window(None, 85.0)
    fault = parse_fault("step:5@35")
    lib = replay(log, cfg, fault).summary
    fmu = replay(log, cfg, fault, via_fmu=True, fmu_path=diagnoser_fmu).summary
    assert fmu["engine"] == "fmu"
    assert fmu["alarms"] == lib["alarms"] and lib["fault"]["detected"]
