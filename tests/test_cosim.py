"""The fixed-step master and the ``airspeed-fdi cosim`` command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from airspeed_fdi.check import read_csv
from airspeed_fdi.cli import main
from airspeed_fdi.cosim.fmu import FmuError
from airspeed_fdi.cosim.master import Connection, Master
from airspeed_fdi.cosim.summary import summarize
from airspeed_fdi.cosim.system import FMU_FILES, system_master

SCENARIO = ROOT / "models" / "scenarios" / "pitot_clog.toml"
SHORT = ["--set", "flight.duration_s=240", "--set", "fault.onset_s=170"]


def test_connection_table_is_checked_against_the_fmus(fmu_dir):
    fmus = {name: fmu_dir / file for name, file in FMU_FILES.items()}
    with pytest.raises(ValueError, match="no FMU instance 'engine'"):
        Master(fmus, [Connection("engine.n", "diagnoser.n_prop")], 0.1)
    with pytest.raises(ValueError, match="diagnoser.v_pitot is an input, not an output"):
        Master(fmus, [Connection("diagnoser.v_pitot", "airframe.speed_hold_enable")], 0.1)
    with pytest.raises(ValueError, match="has no variable 'airspeed'"):
        Master(fmus, [Connection("airframe.airspeed", "diagnoser.v_pitot")], 0.1)
    with pytest.raises(ValueError, match="only a Boolean can be negated"):
        Master(fmus, [Connection("airframe.v_pitot", "diagnoser.v_pitot", negate=True)], 0.1)


def test_master_stops_cleanly_on_an_fmu_error_with_its_log(fmu_dir):
    master = system_master(fmu_dir, step_size=0.05)  # the airframe samples at 0.1 s
    with pytest.raises(FmuError, match=r"(?s)airframe: fmi2DoStep failed with status error"
                                       r".*communication step 0.05 s") as info:
        master.run(1.0)
    assert info.value.instance == "airframe" and info.value.status == 3  # fmi2Error


def test_master_result_rows_and_csv(fmu_dir, tmp_path):
    result = system_master(fmu_dir).run(20.0)
    cols = result.columns()
    assert cols["time"].size == 201 and cols["alarm"].dtype == np.bool_
    assert {"v_pitot", "r1", "fault_code", "v_air_true"} <= set(cols)
    back = read_csv(result.to_csv(tmp_path / "r.csv"))
    for name, values in cols.items():
        assert np.array_equal(back[name], values.astype(float)), name
    assert result.timing["steps"] > 0.0


def test_cosim_command_writes_csv_png_and_summary(fmu_dir, tmp_path, capsys):
    out = tmp_path / "clog"
    code = main(["cosim", str(SCENARIO), "--out", str(out), "--fmus", str(fmu_dir), *SHORT])
    text = capsys.readouterr().out
    assert code == 0, text
    for name in ("cosim.csv", "cosim.png", "summary.txt", "summary.json"):
        assert (out / name).is_file(), name
    assert (out / "cosim.png").stat().st_size > 50_000
    cols = read_csv(out / "cosim.csv")
    assert cols["time"].size == 2401
    summary = summarize(cols)
    assert summary.fault_onset == pytest.approx(170.0)
    assert "fault onset (truth)    170.0 s" in text
    assert (out / "summary.txt").read_text().splitlines()[1:] == \
        [line for line in text.splitlines() if line.startswith("  ")]


def test_feedback_releases_the_speed_hold_on_alarm(fmu_dir, tmp_path, capsys):
    out = tmp_path / "fb"
    assert main(["cosim", str(SCENARIO), "--out", str(out), "--fmus", str(fmu_dir),
                 "--feedback", *SHORT]) == 0
    capsys.readouterr()
    cols = read_csv(out / "cosim.csv")
    alarm = np.flatnonzero(cols["alarm"])
    assert alarm.size, "no alarm: the feedback was not exercised"
    # the alarm at row k releases the hold for the step k -> k+1; from row k+2 the
    # autopilot's throttle is the fixed fail-safe value
    assert np.ptp(cols["throttle"][alarm[0] + 2:]) == 0.0
    assert np.ptp(cols["throttle"][:alarm[0]]) > 0.0


@pytest.mark.parametrize("args, message", [
    (["no/such.toml"], "no/such.toml: no such scenario file"),
    ([str(SCENARIO), "--set", "fault.colour=red"], "unknown field 'colour'"),
    ([str(SCENARIO), "--diagnoser", str(ROOT / "models" / "diagnoser_banshee.toml"),
      "--param", "gamma1=-3"], "gamma1: must be >= 1"),
    ([str(SCENARIO), "--fmus", "/nonexistent", "--param", "gamma1=2"],
     "/nonexistent/AirspeedDiagnoser.fmu: no such FMU"),
    ([str(SCENARIO), "--fmus", "/nonexistent"], "run `python build_fmu.py`"),
])
def test_cosim_user_errors_exit_2_with_one_line(tmp_path, capsys, args, message):
    code = main(["cosim", *args, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_the_fmu_start_config_is_the_configuration_it_was_built_with(diagnoser_fmu):
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.cosim.scenario import fmu_start_config

    shipped = DiagnoserConfig.from_toml(ROOT / "models" / "diagnoser_banshee.toml")
    assert fmu_start_config(diagnoser_fmu) == shipped and shipped.detection == "v2"


def test_cosim_sets_every_parameter_of_the_configuration_asked_for(fmu_dir, tmp_path,
                                                                   capsys):
    """The FMU starts as diagnoser v2; --diagnoser with the paper's own preset (which equals
    the library's defaults) must still run the paper's scheme, and --param alone changes
    only that parameter of the FMU's start values."""
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.cosim.scenario import load_setup

    paper = DiagnoserConfig.from_toml(ROOT / "models" / "presets" / "paper.toml")
    assert load_setup(SCENARIO, config=paper).diagnoser == paper.to_dict()
    assert load_setup(SCENARIO).diagnoser == {}
    runs = {}
    for name, extra in (("paper", ["--diagnoser", str(ROOT / "models" / "presets"
                                                      / "paper.toml")]),
                        ("v2", ["--param", "hold_fraction=0.7"])):
        out = tmp_path / name
        assert main(["cosim", str(SCENARIO), "--out", str(out), "--fmus", str(fmu_dir),
                     *SHORT, *extra]) == 0, capsys.readouterr().out
        runs[name] = read_csv(out / "cosim.csv")
    capsys.readouterr()
    # the paper's g_i are likelihood ratios (>= 1 once settled), v2's statistic over its
    # threshold (fault free: well below 1 before the onset)
    before = (runs["v2"]["time"] > 155.0) & (runs["v2"]["time"] < 170.0)
    assert runs["paper"]["g1"][before].min() >= 1.0
    assert runs["v2"]["g1"][before].max() < 1.0


def _columns(alarm_spans, onset=50.0, loss=None, n=1001):
    t = 0.1 * np.arange(n)
    alarm = np.zeros(n, bool)
    for a, b in alarm_spans:
        alarm[(t >= a) & (t < b)] = True
    return {"time": t, "alarm": alarm, "fault_code": np.where(alarm, 1, 0),
            "fault_active": t >= onset if onset is not None else np.zeros(n, bool),
            "loss_of_control": t >= loss if loss is not None else np.zeros(n, bool)}


def test_summary_separates_false_alarms_from_the_detection():
    s = summarize(_columns([(10.0, 12.0), (53.0, 100.1)], loss=80.0))
    assert (s.first_alarm, s.false_alarms) == (10.0, 1)
    assert s.detection == pytest.approx(53.0) and s.detection_delay == pytest.approx(3.0)
    assert s.fault_code_at_detection == 1 and s.time_left == pytest.approx(27.0)
    on = summarize(_columns([(45.0, 100.1)]))
    assert on.detection is None and on.alarm_on_at_onset == pytest.approx(45.0)
    quiet = summarize(_columns([], onset=None))
    assert (quiet.fault_onset, quiet.first_alarm, quiet.false_alarms) == (None, None, 0)


def test_writer_only_changed_skips_an_unchanged_type_only(passthrough_fmu):
    """``writer(..., only_changed=True)`` (the master's) sets a type again only when one of
    its values changed: an input changed behind its back stays, a changed value is set;
    the plain writer always sets.  The passthrough copies v_pitot -> r1, gps_valid ->
    input_ok."""
    from airspeed_fdi.cosim.fmu import Fmu
    from airspeed_fdi.signals import INPUT_NAMES

    with Fmu(passthrough_fmu) as fmu:
        fmu.initialize()
        names = list(INPUT_NAMES)
        values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, True]
        assert names[0] == "v_pitot" and names[-1] == "gps_valid"
        changed, always = fmu.writer(names, only_changed=True), fmu.writer(names)
        step, read = fmu.stepper(), fmu.reader(["r1", "input_ok"])
        changed(values)
        step(0.0, 0.1)
        assert read() == [1.0, 1]
        fmu.set({"v_pitot": 9.0, "gps_valid": False})  # behind the writer's back
        changed(values)  # nothing changed for this writer: no call
        step(0.1, 0.1)
        assert read() == [9.0, 0]
        changed([1.5, *values[1:]])  # a Real changed: the Reals are set, not the Boolean
        step(0.2, 0.1)
        assert read() == [1.5, 0]
        always(values)
        step(0.3, 0.1)
        assert read() == [1.0, 1]


def test_fmu_extracts_what_this_process_reads(airframe_fmu, diagnoser_fmu):
    """Fmu leaves out the FMU's bundled airspeed_fdi package and numba seed (this process
    imported airspeed_fdi: the slave uses that one) and extracts everything else: the
    binaries, the slave, its support module, the aircraft models, the diagnoser's start
    values."""
    import zipfile

    from airspeed_fdi.cosim.fmu import Fmu

    for path, needed in ((airframe_fmu, "resources/models"),
                         (diagnoser_fmu, "resources/airspeed_fdi_diagnoser_defaults.toml")):
        with zipfile.ZipFile(path) as zf:
            names = [n for n in zf.namelist() if not n.endswith("/")]
        with Fmu(path) as fmu:
            folder = Path(fmu._unzip_dir)
            got = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
            fmu.initialize()  # and it runs from that
        skipped = {n for n in names if n.startswith(("resources/airspeed_fdi/",
                                                     "resources/numba_seed/"))}
        assert skipped and got == set(names) - skipped
        assert any(n.startswith(needed) for n in got)
        assert "resources/slavemodule.txt" in got and "modelDescription.xml" in got
