"""Complete a pythonfmu modelDescription.xml to the richness of the FMI Reference FMUs.

pythonfmu writes names, causality, variability, initial, start and descriptions, but no
units, no min/max and no UnitDefinitions (FMI_NOTES trap 6).
:func:`complete_model_description` adds them from the variable tables of
:mod:`airspeed_fdi.fmi.variables`, sets the DefaultExperiment and capability flags, and
refuses a description whose variables do not match the table.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping

from airspeed_fdi.fmi.variables import FmuVariable

#: the SI base units of an FMI 2.0 BaseUnit element
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: other unit symbols: (base-unit exponents, factor to the SI value)
DERIVED_UNITS: dict[str, tuple[dict[str, int], float]] = {
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "Hz": ({"s": -1}, 1.0),
    "min": ({"s": 1}, 60.0),
    "h": ({"s": 1}, 3600.0),
}
#: display units offered for a unit: (name, factor) with display = factor * value
DISPLAY_UNITS: dict[str, tuple[tuple[str, float], ...]] = {
    "rad": (("deg", 180.0 / math.pi),),
    "m/s": (("km/h", 3.6), ("kn", 3600.0 / 1852.0)),
    "1/s": (("1/min", 60.0),),
    "rad/s": (("deg/s", 180.0 / math.pi),),
}
# the order of fmiModelDescription's children in the FMI 2.0 schema
_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
          "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
          "ModelStructure")
_TOKEN = re.compile(r"([A-Za-z]+)(-?\d*)")


class ModelDescriptionError(ValueError):
    """The generated modelDescription.xml does not match the variable table."""


def base_unit(unit: str) -> tuple[dict[str, int], float]:
    """SI base-unit exponents and factor of a unit such as ``m/s``, ``m2/s2``, ``1/h``, ``N.m``.

    ``1/h`` is ``({"s": -1}, 1/3600)``: a value in the unit times the factor is SI.  Raises
    ValueError for a symbol that is neither a base unit nor in :data:`DERIVED_UNITS`.
    """
    numerator, _, denominator = unit.partition("/")
    exps = dict.fromkeys(BASE_UNITS, 0)
    factor = 1.0
    for sign, part in ((1, numerator), (-1, denominator)):
        for token in part.split("."):
            if token in ("", "1"):
                continue
            match = _TOKEN.fullmatch(token)
            if match is None:
                raise ValueError(f"unit {unit!r}: cannot parse {token!r}")
            symbol, power = match.group(1), int(match.group(2) or 1)
            if symbol in BASE_UNITS:
                exps[symbol] += sign * power
            elif symbol in DERIVED_UNITS:
                base, scale = DERIVED_UNITS[symbol]
                for b, e in base.items():
                    exps[b] += sign * power * e
                factor *= scale ** (sign * power)
            else:
                raise ValueError(f"unit {unit!r}: unknown symbol {symbol!r}")
    return {k: v for k, v in exps.items() if v}, factor


def base_unit_attributes(unit: str) -> dict[str, str]:
    """The attributes of the FMI/SSP ``BaseUnit`` element of ``unit``."""
    exps, factor = base_unit(unit)
    attrs = {k: str(v) for k, v in exps.items()}
    if factor != 1.0:
        attrs["factor"] = _number(factor)
    return attrs


def _number(value: float | int) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


def unit_definitions(units: Iterable[str]) -> ET.Element:
    """A ``UnitDefinitions`` element for ``units`` (sorted, each with its BaseUnit)."""
    node = ET.Element("UnitDefinitions")
    for name in sorted(set(units)):
        unit = ET.SubElement(node, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", base_unit_attributes(name))
        for display, factor in DISPLAY_UNITS.get(name, ()):
            ET.SubElement(unit, "DisplayUnit", name=display, factor=_number(factor))
    return node


def _replace_child(root: ET.Element, node: ET.Element) -> None:
    """Insert ``node`` into ``root`` at its schema position, replacing a same-named child."""
    old = root.find(node.tag)
    if old is not None:
        root.remove(old)
    rank = _ORDER.index(node.tag)
    position = len(root)
    for i, child in enumerate(root):
        if child.tag in _ORDER and _ORDER.index(child.tag) > rank:
            position = i
            break
    root.insert(position, node)


def _complete_variable(sv: ET.Element, v: FmuVariable) -> None:
    causality = sv.get("causality")
    if causality != v.causality:
        raise ModelDescriptionError(f"{v.name}: causality {causality!r} in the XML, "
                                    f"{v.causality!r} in the table")
    if v.description:
        sv.set("description", v.description)
    child = sv[0]
    if child.tag != v.kind:
        raise ModelDescriptionError(f"{v.name}: type {child.tag} in the XML, {v.kind} in "
                                    f"the table")
    if v.kind == "Real":
        child.set("unit", v.unit)
        if child.get("start") is not None:  # pythonfmu writes 16 digits: write all 17
            child.set("start", _number(float(v.start)))
    if v.kind in ("Real", "Integer"):
        cast = float if v.kind == "Real" else int
        if v.min is not None:
            child.set("min", _number(cast(v.min)))
        if v.max is not None:
            child.set("max", _number(cast(v.max)))


def complete_model_description(xml: bytes, variables: Iterable[FmuVariable], *,
                               default_experiment: Mapping[str, float],
                               cosimulation: Mapping[str, bool] | None = None,
                               attributes: Mapping[str, str] | None = None) -> bytes:
    """The completed modelDescription.xml (UTF-8 bytes).

    Args:
        xml: modelDescription.xml as pythonfmu wrote it.
        variables: the FMU's variable table; must name exactly the XML's variables.
        default_experiment: ``startTime``, ``stopTime``, ``stepSize`` [s] (``tolerance``).
        cosimulation: CoSimulation capability flags to set, e.g.
            ``{"canHandleVariableCommunicationStepSize": False}``.
        attributes: extra fmiModelDescription attributes (``generationTool``, ...).

    Raises:
        ModelDescriptionError: a variable is missing from either side, or its causality or
            type differs between the XML and the table.
    """
    root = ET.fromstring(xml)
    table = {v.name: v for v in variables}
    model_variables = root.find("ModelVariables")
    if model_variables is None:
        raise ModelDescriptionError("no ModelVariables element")
    seen = set()
    for sv in model_variables.findall("ScalarVariable"):
        name = sv.get("name")
        if name not in table:
            raise ModelDescriptionError(f"{name}: in the XML but not in the variable table")
        _complete_variable(sv, table[name])
        seen.add(name)
    missing = sorted(set(table) - seen)
    if missing:
        raise ModelDescriptionError(f"not registered by the slave: {', '.join(missing)}")

    units = [v.unit for v in table.values() if v.kind == "Real"]
    _replace_child(root, unit_definitions(units))
    _replace_child(root, ET.Element("DefaultExperiment",
                                    {k: _number(float(x)) for k, x in
                                     default_experiment.items()}))
    cs = root.find("CoSimulation")
    for key, value in (cosimulation or {}).items():
        cs.set(key, "true" if value else "false")
    for key, value in (attributes or {}).items():
        root.set(key, value)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
