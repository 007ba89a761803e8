"""Replay: summary of a diagnoser result, library replay of a log with an injected fault,
result files, and the FMU path (the built FMU gives the library's records)."""

import json

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.logs import read_log
from airspeed_fdi.logs.fmu import FmuUnavailable, input_table
from airspeed_fdi.logs.inject import FaultSpec
from airspeed_fdi.logs.replay import ReplayError, replay, summarize, summary_text, write_result
from airspeed_fdi.logs.writers import write_dataflash
from airspeed_fdi.signals import OUTPUT_NAMES, TELEMETRY_NAMES
from airspeed_fdi.synthetic import synthetic_flight

CONFIG = DiagnoserConfig()


def _outputs(n, **columns):
    out = {name: np.zeros(n) for name in OUTPUT_NAMES}
    for name in ("alarm", "adaptation_hold", "normal_restored"):
        out[name] = np.zeros(n, dtype=bool)
    out["input_ok"] = np.ones(n, dtype=bool)
    out["fault_code"] = np.zeros(n, dtype=int)
    out.update(columns)
    return out


def test_summary_of_a_constructed_result():
    t = np.arange(100) * 0.5
    alarm = np.zeros(100, bool)
    alarm[10:14] = True  # a false alarm at 5 s
    alarm[70:] = True  # the detection at 35 s
    code = np.where(alarm, 1, 0)
    code[10:14] = 2
    g1 = np.where(t >= 33.0, 5000.0, 1.0)
    g2 = np.where(t >= 34.0, 500.0, 1.0)
    hold = t >= 32.5
    out = _outputs(100, alarm=alarm, fault_code=code, g1=g1, g2=g2, adaptation_hold=hold)
    s = summarize(t, out, CONFIG, FaultSpec("step", 30.0, amplitude=8.0))
    assert [a["time_s"] for a in s["alarms"]] == [5.0, 35.0]
    assert [a["fault"] for a in s["alarms"]] == ["GPS/wind", "pitot"]
    assert s["false_alarms_before_onset"] == 1
    f = s["fault"]
    assert f["detected"] and f["delay_s"] == 5.0 and f["isolated_as"] == "pitot"
    assert not f["alarm_active_at_onset"]
    assert f["first_crossing_delay_s"] == {"g1": 3.0, "g2": 4.0, "g3": None}
    assert f["hold_delay_s"] == 2.5
    assert s["peak_before_onset"]["g1"] == 1.0
    text = summary_text(s)
    assert "detected 5.0 s after onset, isolated as pitot (code 1)" in text
    assert "false alarms before onset: 1" in text


def test_summary_without_an_injected_fault_does_not_call_its_alarms_false():
    """A log that may hold a fault of its own: its alarms are listed, not called false
    alarms "before onset" (there is no onset); v2 says its g_i are normalised."""
    t = np.arange(100) * 0.5
    alarm = t >= 20.0
    out = _outputs(100, alarm=alarm, fault_code=alarm.astype(int))
    text = summary_text(summarize(t, out, CONFIG))
    assert "before onset" not in text
    assert "alarms (no fault injected: false alarms if the log is fault free): 1" in text
    assert "peak statistics of the log" in text
    v2 = summary_text(summarize(t, out, CONFIG.replace(detection="v2", gamma1=1.0,
                                                       gamma2=1.0, gamma3=1.0)))
    assert "detection v2: g1/2/3 are each channel's statistic over its threshold" in v2
    assert "thresholds gamma1/2/3" not in v2


def test_an_alarm_latched_before_the_onset_is_not_a_detection():
    t = np.arange(50.0)
    alarm = t >= 10.0
    s = summarize(t, _outputs(50, alarm=alarm, fault_code=alarm.astype(int)), CONFIG,
                  FaultSpec("step", 20.0, amplitude=5.0))
    assert s["fault"]["alarm_active_at_onset"]
    assert not s["fault"]["detected"] and s["fault"]["delay_s"] is None
    assert "still on at the onset" in summary_text(s)


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory):
    tr = synthetic_flight(duration=420.0, seed=21)
    path = write_dataflash(tmp_path_factory.mktemp("rp") / "flight.bin",
                           {k: tr[k] for k in TELEMETRY_NAMES})
    return read_log(path)


def test_replay_detects_an_injected_step_and_writes_the_results(flight_log, tmp_path):
    fault = FaultSpec("step", 300.0, amplitude=10.0)
    res = replay(flight_log, CONFIG, fault)
    f = res.summary["fault"]
    assert f["detected"] and 0.0 <= f["delay_s"] < 10.0
    assert f["isolated_as"] == "pitot"
    np.testing.assert_allclose(res.inputs["v_pitot"] - flight_log.telemetry["v_pitot"],
                               res.fault_f)
    assert res.summary["engine"] == "library"
    paths = write_result(res, tmp_path, "flight_step")
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert header[:2] == ["time", "v_pitot"] and "fault_f" in header
    assert set(OUTPUT_NAMES) <= set(header)
    assert json.loads(paths["json"].read_text())["fault"]["isolated_as"] == "pitot"
    assert paths["png"].stat().st_size > 10_000
    assert "injected: step +10 m/s at 300 s" in paths["txt"].read_text()


def test_missing_signals_and_late_onsets_are_replay_errors(flight_log):
    tel = dict(flight_log.telemetry, n_prop=np.full(len(flight_log), np.nan))
    broken = type(flight_log)(tel, flight_log.report)
    with pytest.raises(ReplayError, match=r"cannot replay: no usable n_prop \(no rpm, and no "
                                          r"throttle to derive it from\)"):
        replay(broken, CONFIG)
    with pytest.raises(ReplayError, match="fault onset 9999 s is after the end of the log"):
        replay(flight_log, CONFIG, FaultSpec("step", 9999.0, amplitude=5.0))


def test_via_fmu_without_an_fmu_is_a_clear_error(flight_log, tmp_path):
    with pytest.raises(FmuUnavailable, match=r"nothing\.fmu: no diagnoser FMU there; build it "
                                             r"with `python build_fmu.py`"):
        replay(flight_log, CONFIG, via_fmu=True, fmu_path=tmp_path / "nothing.fmu")


def test_fmu_input_table_has_fmpy_layout(flight_log):
    u = input_table(flight_log.telemetry, flight_log.dt)
    assert u.dtype.names[0] == "time" and u.dtype["gps_valid"] == np.bool_
    assert len(u) == len(flight_log)
    np.testing.assert_array_equal(u["time"], np.arange(len(u)) * 0.1)


def test_fmu_replay_gives_the_library_records(flight_log, diagnoser_fmu, tmp_path):
    """Exactly: fmpy steps from t0 + k dt to t0 + (k + 1) dt, and the diagnoser FMU rounds
    that communication step to 12 digits, so it equals the library fed a constant dt."""
    from airspeed_fdi.diagnoser import Diagnoser
    from airspeed_fdi.logs.inject import inject
    from airspeed_fdi.signals import INPUT_NAMES

    short = flight_log.window(None, 330.0)
    fault = FaultSpec("step", 300.0, amplitude=10.0)
    fmu = replay(short, CONFIG, fault, via_fmu=True, fmu_path=diagnoser_fmu,
                 input_csv=tmp_path / "in.csv")
    tel, _ = inject(short.telemetry, fault)
    diagnoser = Diagnoser(CONFIG)
    records = [diagnoser.step(*(tel[name][k] for name in INPUT_NAMES),
                              dt=short.dt) for k in range(len(short))]
    for name in OUTPUT_NAMES:
        want = np.array([r[name] for r in records])
        np.testing.assert_array_equal(fmu.outputs[name], want, err_msg=name)
    assert fmu.summary["engine"] == "fmu"
    assert fmu.summary["fault"]["isolated_as"] == "pitot"
    assert (tmp_path / "in.csv").read_text().startswith("time,v_pitot,v_gps,psi_gps,")


def test_results_never_overwrite_the_log(tmp_path):
    tr = synthetic_flight(duration=30.0, seed=2)
    from airspeed_fdi.logs.table import write_table_csv

    path = write_table_csv(tmp_path / "flight.csv", {k: tr[k] for k in TELEMETRY_NAMES})
    res = replay(read_log(path), CONFIG)
    with pytest.raises(ReplayError, match="the result would overwrite the log"):
        write_result(res, tmp_path, "flight", plot=False)
