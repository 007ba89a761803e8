"""One list of names, airspeed_fdi.signals, binds everything a user sees: the Diagnoser's
arguments and record, the FMU's variables (modelDescription table and the slave itself), and
the CSV columns of the log replay, the monitor and the co-simulation."""

import csv
import inspect
import sys
from pathlib import Path

import numpy as np
import pytest

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.cosim.master import CoSimResult
from airspeed_fdi.diagnoser import Diagnoser
from airspeed_fdi.fmi.variables import diagnoser_io, diagnoser_variables
from airspeed_fdi.logs.replay import ReplayResult, summarize, write_result
from airspeed_fdi.monitor.session import REPLAY_COLUMNS
from airspeed_fdi.signals import (
    DIAGNOSER_INPUTS,
    DIAGNOSER_OUTPUTS,
    INPUT_NAMES,
    OUTPUT_NAMES,
)
from airspeed_fdi.synthetic import synthetic_flight

ROOT = Path(__file__).resolve().parents[1]
DT = 0.1


@pytest.fixture(scope="module")
def flight():
    tel = synthetic_flight(duration=20.0, seed=1)
    return tel, Diagnoser(DiagnoserConfig(settle_time=5.0)).run(tel, DT)


def test_diagnoser_arguments_are_the_input_names():
    for method in (Diagnoser.step, Diagnoser.step_values):
        params = list(inspect.signature(method).parameters)
        assert params == ["self", *INPUT_NAMES, "dt"]


def test_record_and_run_carry_the_output_names(flight):
    tel, out = flight
    rec = Diagnoser().step(**{n: tel[n][0] for n in INPUT_NAMES}, dt=DT)
    assert tuple(rec) == OUTPUT_NAMES
    assert tuple(k for k in out if k != "time") == OUTPUT_NAMES
    values = Diagnoser().step_values(**{n: tel[n][0] for n in INPUT_NAMES}, dt=DT)
    assert len(values) == len(OUTPUT_NAMES)


def test_fmu_variables_are_the_signals_with_their_kinds_and_units():
    io = diagnoser_io()
    inputs = [v for v in io if v.causality == "input"]
    outputs = [v for v in io if v.causality == "output"]
    assert tuple(v.name for v in inputs) == INPUT_NAMES
    assert tuple(v.name for v in outputs) == OUTPUT_NAMES
    for v, s in zip(inputs + outputs, DIAGNOSER_INPUTS + DIAGNOSER_OUTPUTS, strict=True):
        assert v.kind == s.kind
    names = [v.name for v in diagnoser_variables()]
    assert len(names) == len(set(names))  # no parameter shadows a signal


def test_slave_binds_inputs_and_outputs_by_name(flight):
    """The slave (FMI-free) fed its inputs by attribute name gives the library's record,
    output by attribute name, for every output."""
    sys.path.insert(0, str(ROOT / "fmu_src"))
    try:
        import airspeed_diagnoser_slave
    finally:
        sys.path.remove(str(ROOT / "fmu_src"))
    tel, out = flight
    slave = airspeed_diagnoser_slave.AirspeedDiagnoser(instance_name="names")
    slave.settle_time = 5.0
    slave.exit_initialization_mode()
    registered = {v.name for v in slave.vars.values()}
    assert set(INPUT_NAMES) <= registered and set(OUTPUT_NAMES) <= registered
    for k in range(tel["time"].size):
        for name in INPUT_NAMES:
            value = tel[name][k]
            setattr(slave, name, bool(value) if name == "gps_valid" else float(value))
        slave.do_step(k * DT, DT)
        for name in OUTPUT_NAMES:
            assert getattr(slave, name) == out[name][k], f"{name} at sample {k}"


def test_replay_csv_columns_are_the_signal_names(flight, tmp_path):
    tel, out = flight
    inputs = {k: tel[k] for k in ("time", *INPUT_NAMES, "throttle")}
    config = DiagnoserConfig()
    result = ReplayResult(inputs=inputs, fault_f=np.zeros(tel["time"].size), outputs=out,
                          summary=summarize(tel["time"], out, config), config=config)
    paths = write_result(result, tmp_path, plot=False)
    with paths["csv"].open() as fh:
        header = next(row for row in csv.reader(fh) if row and not row[0].startswith("#"))
    assert tuple(header) == REPLAY_COLUMNS
    assert tuple(header[-len(OUTPUT_NAMES):]) == OUTPUT_NAMES


def test_cosim_csv_columns_are_the_fmu_output_names(flight, tmp_path):
    """A co-simulation's CSV has one column per FMU output, named as the signal."""
    tel, out = flight
    result = CoSimResult(time=tel["time"], outputs={"diagnoser": {n: out[n]
                                                                  for n in OUTPUT_NAMES}},
                         step_size=DT)
    with result.to_csv(tmp_path / "cosim.csv").open() as fh:
        assert tuple(next(csv.reader(fh))) == ("time", *OUTPUT_NAMES)
