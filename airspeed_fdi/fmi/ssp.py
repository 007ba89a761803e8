"""Write an SSP 1.0 archive (SystemStructure.ssd + the FMUs under resources/).

The system structure names each component, declares its connectors with their FMI types and
units, and lists the connections, so a second master (fmpy's SSP simulator, libcosim) can
run the same composed system as :mod:`airspeed_fdi.cosim`.  Only connected inputs are
declared as connectors: fmpy's SSP reader requires every declared input to be connected.
"""

from __future__ import annotations

import datetime
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from airspeed_fdi import __version__
from airspeed_fdi.fmi.model_description import base_unit_attributes
from airspeed_fdi.fmi.variables import FmuVariable

SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
ET.register_namespace("ssc", SSC)
ET.register_namespace("ssd", SSD)
ET.register_namespace("ssv", SSV)


@dataclass(frozen=True)
class SspComponent:
    """One FMU in the system: instance ``name``, the .fmu file and its variable table;
    ``parameters`` (their ``start`` = the values) become the parameter set
    ``resources/<name>.ssv`` bound to the component."""

    name: str
    fmu: Path
    variables: tuple[FmuVariable, ...]
    parameters: tuple[FmuVariable, ...] = ()

    @property
    def parameter_set_path(self) -> str:
        return f"resources/{self.name}.ssv"


@dataclass(frozen=True)
class SspConnection:
    """``start`` output of one component feeds ``end`` input of another (by variable name)."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


def _ssd(tag: str) -> str:
    return f"{{{SSD}}}{tag}"


def _ssc(tag: str) -> str:
    return f"{{{SSC}}}{tag}"


def _connector(parent: ET.Element, v: FmuVariable) -> None:
    node = ET.SubElement(parent, _ssd("Connector"), name=v.name, kind=v.causality,
                         description=v.description)
    if v.kind == "Real":
        ET.SubElement(node, _ssc("Real"), unit=v.unit)
    else:
        ET.SubElement(node, _ssc(v.kind))


def system_structure(name: str, components: Sequence[SspComponent],
                     connections: Iterable[SspConnection], *, stop_time: float,
                     description: str = "") -> bytes:
    """SystemStructure.ssd (UTF-8 bytes) for ``components`` wired by ``connections``."""
    connections = list(connections)
    tables = {c.name: {v.name: v for v in c.variables} for c in components}
    for con in connections:
        for element, connector, kind in ((con.start_element, con.start_connector, "output"),
                                         (con.end_element, con.end_connector, "input")):
            v = tables.get(element, {}).get(connector)
            if v is None or v.causality != kind:
                raise ValueError(f"connection {con}: {element}.{connector} is not an {kind}")
    connected = {(c.end_element, c.end_connector) for c in connections}
    stamp = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    root = ET.Element(_ssd("SystemStructureDescription"), version="1.0", name=name,
                      generationTool=f"airspeed-fdi {__version__}",
                      generationDateAndTime=stamp)
    system = ET.SubElement(root, _ssd("System"), name=name, description=description)
    elements = ET.SubElement(system, _ssd("Elements"))
    units = set()
    for comp in components:
        node = ET.SubElement(elements, _ssd("Component"), name=comp.name,
                             type="application/x-fmu-sharedlibrary",
                             source=f"resources/{comp.fmu.name}")
        connectors = ET.SubElement(node, _ssd("Connectors"))
        for v in comp.variables:
            if v.causality == "output" or (comp.name, v.name) in connected:
                _connector(connectors, v)
                if v.kind == "Real":
                    units.add(v.unit)
        if comp.parameters:
            bindings = ET.SubElement(node, _ssd("ParameterBindings"))
            ET.SubElement(bindings, _ssd("ParameterBinding"),
                          type="application/x-ssp-parameter-set",
                          source=comp.parameter_set_path)
            units.update(v.unit for v in comp.parameters if v.kind == "Real")
    wires = ET.SubElement(system, _ssd("Connections"))
    for con in connections:
        ET.SubElement(wires, _ssd("Connection"), startElement=con.start_element,
                      startConnector=con.start_connector, endElement=con.end_element,
                      endConnector=con.end_connector)
    unit_root = ET.SubElement(root, _ssd("Units"))
    for unit in sorted(units):
        node = ET.SubElement(unit_root, _ssc("Unit"), name=unit)
        ET.SubElement(node, _ssc("BaseUnit"), base_unit_attributes(unit))
    ET.SubElement(root, _ssd("DefaultExperiment"), startTime="0.0", stopTime=f"{stop_time:g}")
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _ssv(tag: str) -> str:
    return f"{{{SSV}}}{tag}"


def parameter_set(name: str, parameters: Iterable[FmuVariable]) -> bytes:
    """An SSP 1.0 parameter set (.ssv, UTF-8 bytes): each parameter's ``start`` as its value,
    names as the component's variable names."""
    root = ET.Element(_ssv("ParameterSet"), version="1.0", name=name)
    values = ET.SubElement(root, _ssv("Parameters"))
    for v in parameters:
        node = ET.SubElement(values, _ssv("Parameter"), name=v.name)
        if v.kind == "Real":
            ET.SubElement(node, _ssv("Real"), value=repr(float(v.start)), unit=v.unit)
        elif v.kind == "Boolean":
            ET.SubElement(node, _ssv("Boolean"), value="true" if v.start else "false")
        else:
            ET.SubElement(node, _ssv(v.kind), value=str(v.start))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def write_ssp(path: str | Path, name: str, components: Sequence[SspComponent],
              connections: Iterable[SspConnection], *, stop_time: float,
              description: str = "") -> Path:
    """Write the .ssp archive: SystemStructure.ssd and each FMU under ``resources/``.

    SSP 1.0 has no step size of its own: a master takes it from its caller (0.1 s here).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ssd = system_structure(name, components, connections, stop_time=stop_time,
                           description=description)
    tmp = path.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        for comp in components:
            zf.write(comp.fmu, f"resources/{comp.fmu.name}")
            if comp.parameters:
                zf.writestr(comp.parameter_set_path,
                            parameter_set(f"{comp.name} parameters", comp.parameters))
    tmp.replace(path)
    return path
