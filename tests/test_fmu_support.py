"""The slaves' get/set fast paths (fmu_src/airspeed_fdi_fmu_support.py) without an FMU.

A probe slave registers the diagnoser's variables (parameters, inputs, outputs) as the
AirspeedDiagnoser slave does; its get_*/set_* are what pythonfmu calls per FMI call.  The
cached itemgetter paths must give what the general path gives, and every case the general
path handles (a value reference unknown or of another type, a parameter after
initialisation, a name the class itself defines) must behave as before: the same values,
the same refusal message.  The support module is loaded under a private name so that no
FMU loaded later in this process picks it up (FMI_NOTES trap 2).
"""

from __future__ import annotations

import importlib.util
import math

import pytest
from conftest import ROOT

from airspeed_fdi.config import DiagnoserConfig
from airspeed_fdi.fmi.variables import diagnoser_variables

pythonfmu = pytest.importorskip("pythonfmu")


def _support():  # noqa: ANN202 - the module
    spec = importlib.util.spec_from_file_location(
        "airspeed_fdi_fmu_support_under_test", ROOT / "fmu_src" / "airspeed_fdi_fmu_support.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SUPPORT = _support()


class Probe(SUPPORT.GuardedSlave, pythonfmu.Fmi2Slave):
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        SUPPORT.register_variables(self, diagnoser_variables(DiagnoserConfig()))

    def advance(self, current_time: float, step_size: float) -> None:
        self.r1 = self.v_pitot


def _probe() -> Probe:
    return Probe(instance_name="probe", resources=None)


def _refs(slave: Probe, kind: str, causality: str) -> list[int]:
    return [vr for vr, v in slave.vars.items()
            if slave._variable_kinds[v.name] == kind and v.causality.name == causality]


def _messages(slave: Probe) -> list[str]:
    return [m.msg for m in slave.log_queue]


def test_fast_get_equals_the_attributes_for_every_list_shape() -> None:
    slave = _probe()
    reals = _refs(slave, "Real", "output")
    for i, vr in enumerate(reals):
        setattr(slave, slave._names_by_type["Real"][vr], 0.5 + i)
    names = slave._names_by_type["Real"]
    for vrs in (reals, reals[:1], list(reversed(reals)), reals + reals[:2], []):
        for _ in range(2):  # built, then from the cache
            assert slave.get_real(vrs) == [float(getattr(slave, names[vr])) for vr in vrs]
    flags = _refs(slave, "Boolean", "output")
    slave.alarm = 1  # converted as before: bool()
    got = slave.get_boolean(flags)
    assert got == [bool(getattr(slave, slave._names_by_type["Boolean"][vr])) for vr in flags]
    assert all(type(v) is bool for v in got)
    ints = _refs(slave, "Integer", "output")
    assert slave.get_integer(ints) == [int(slave.fault_code)]
    # a parameter with a dotted name is read from the instance, not as a nested attribute
    dotted = [vr for vr, v in slave.vars.items() if "." in v.name]
    for vr in dotted:
        kind = slave._variable_kinds[slave.vars[vr].name]
        getter = {"Real": slave.get_real, "Integer": slave.get_integer,
                  "Boolean": slave.get_boolean, "String": slave.get_string}[kind]
        assert getter([vr]) == [getattr(slave, slave.vars[vr].name)]
    assert slave.failure is None and not _messages(slave)


def test_get_of_a_value_that_cannot_convert_takes_the_general_path() -> None:
    slave = _probe()
    reals = _refs(slave, "Real", "output")
    assert slave.get_real(reals)  # the fast getter is cached now
    slave.r1 = None  # float(None) fails: pythonfmu's own method names the failure
    assert slave.get_real(reals) == [0.0] * len(reals)
    assert slave.failure.startswith("fmi2GetReal: TypeError")
    assert any("fmi2GetReal" in m for m in _messages(slave))


def test_get_with_a_value_reference_of_another_type_is_refused_as_before() -> None:
    slave = _probe()
    flag = _refs(slave, "Boolean", "output")[0]
    assert slave.get_real([flag]) == [0.0]
    assert f"valueReference={flag} is not of type Real" in slave.failure


def test_fast_set_before_and_after_initialisation() -> None:
    slave = _probe()
    inputs = _refs(slave, "Real", "input")
    values = [10.0 + i for i in range(len(inputs))]
    slave.set_real(inputs, values)
    assert [getattr(slave, slave._names_by_type["Real"][vr]) for vr in inputs] == values
    gamma = next(vr for vr, v in slave.vars.items() if v.name == "gamma1")
    slave.set_real([gamma], [7.0])  # a parameter before initialisation: set
    assert slave.gamma1 == 7.0
    slave.initialized = True
    slave.set_real(inputs, [v + 1 for v in values])  # the inputs: the fast path
    assert slave.v_pitot == values[0] + 1
    slave.set_real([gamma], [8.0])  # tunable, but the probe has no tune(): refused
    assert slave.gamma1 == 7.0 and "no tunable parameters" in _messages(slave)[-1]
    window = next(vr for vr, v in slave.vars.items() if v.name == "glrt_window")
    slave.set_integer([window], [99])  # fixed: refused with the former message
    assert slave.glrt_window != 99
    assert "parameter 'glrt_window' is fixed" in _messages(slave)[-1]
    mixed = inputs[:1] + [gamma]
    slave.set_real(mixed, [1.0, 9.0])  # an input and a parameter in one call: general
    assert slave.gamma1 == 7.0


def test_set_of_an_unknown_value_reference_is_refused_as_before() -> None:
    slave = _probe()
    slave.set_real([10**6], [1.0])
    assert slave.failure is not None and "fmi2SetReal" in slave.failure


def test_a_name_the_class_defines_is_never_read_from_the_instance_dict() -> None:
    class WithProperty(Probe):
        @property
        def r1(self) -> float:  # computed: the instance dict holds a stale value
            return 42.0

        @r1.setter
        def r1(self, value: float) -> None:
            self.__dict__["r1"] = value

    slave = WithProperty(instance_name="probe", resources=None)
    vr = next(vr for vr, v in slave.vars.items() if v.name == "r1")
    slave.__dict__["r1"] = math.pi
    assert slave.get_real([vr]) == [42.0]
    assert slave.get_real([vr, vr]) == [42.0, 42.0]


def test_the_caches_are_bounded() -> None:
    slave = _probe()
    reals = _refs(slave, "Real", "output")
    for i in range(SUPPORT.GuardedSlave._CACHE_LIMIT + 10):
        slave.get_real([reals[i % len(reals)]] * (1 + i // len(reals)))
    assert len(slave._get_cache["Real"]) <= SUPPORT.GuardedSlave._CACHE_LIMIT
