"""The Cyclone2 example end to end: fit + calibrate --logs + replay on the real-flight trace
(tests/data/cyclone2_telemetry.csv); the outcome docs/logs.md reports."""

import importlib.util
from pathlib import Path

import pytest

from airspeed_fdi.config import DiagnoserConfig

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "replay_cyclone2.py"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("replay_cyclone2", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path_factory.mktemp("cyclone2")
    assert mod.main(["--out", str(out)]) == 0
    return out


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


def test_fault_free_quiet_and_steps_found_as_pitot(run):
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]]
            for r in (run / "results.md").read_text().splitlines()[2:]}
    assert rows["fault free"][0] == "0 alarm(s)"
    for case in ("step +5 m/s at 35 s", "step -5 m/s at 35 s", "step +8 m/s at 35 s",
                 "step -8 m/s at 35 s", "step +5 m/s at 65 s"):
        delay, isolated, before = rows[case]
        assert float(delay) < 3.0 and isolated == "pitot" and before == "0", case


@pytest.mark.slow
def test_the_generic_fmu_with_the_calibrated_values_alarms_as_the_library(run, diagnoser_fmu):
    """The calibrated TOML's [diagnoser] values are the FMU's parameter names: set as start
    values (what ``replay --via-fmu`` does), the diagnoser FMU gives the library's alarm."""
    from airspeed_fdi.logs import read_log
    from airspeed_fdi.logs.inject import parse_fault
    from airspeed_fdi.logs.replay import replay

    cfg = DiagnoserConfig.from_toml(run / "calibration" / "thresholds.toml")
    log = read_log(Path(__file__).parent / "data" / "cyclone2_telemetry.csv",
                   config=cfg).window(None, 85.0)
    fault = parse_fault("step:5@35")
    lib = replay(log, cfg, fault).summary
    fmu = replay(log, cfg, fault, via_fmu=True, fmu_path=diagnoser_fmu).summary
    assert fmu["engine"] == "fmu"
    assert fmu["alarms"] == lib["alarms"] and lib["fault"]["detected"]
