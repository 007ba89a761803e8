"""Build the native diagnoser FMUs (FMI 2.0 and FMI 3.0 co-simulation) from the C core.

    python build_fmu.py --only AirspeedDiagnoserNative AirspeedDiagnoserNative3

``build_native(kind, dest, config_file)`` does everything for one FMU:

1. the variables are the pythonfmu diagnoser's (:func:`airspeed_fdi.fmi.variables.
   diagnoser_variables` with the ``--config`` start values), checked against the names
   the C sources know;
2. ``adf_model.h`` (the variable table the C code reads, value reference = index + 1) and
   the stubs of the FMI functions the FMU does not implement are generated, the latter from
   the FMI headers that the installed fmpy ships (``fmpy/c-code``);
3. the sources are compiled with the system C compiler (gcc/cc, ``-fvisibility=hidden``:
   only the FMI functions are exported);
4. modelDescription.xml is written: FMI 2.0 through the same completion
   (:func:`airspeed_fdi.fmi.model_description.complete_model_description`) as the pythonfmu
   FMUs, FMI 3.0 from the same table; both carry their C sources (FMI 2.0 ``SourceFiles``,
   FMI 3.0 ``sources/buildDescription.xml``), so that ``fmpy.build`` rebuilds them;
5. the FMU is validated with fmpy (``fmpy validate``).
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from airspeed_fdi import __version__  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.fmi import variables as tables  # noqa: E402
from airspeed_fdi.fmi.model_description import (  # noqa: E402
    _number,
    complete_model_description,
    unit_definitions,
)

#: FMU kind -> (model identifier, FMI version)
KINDS = {"AirspeedDiagnoserNative": "2.0", "AirspeedDiagnoserNative3": "3.0"}
CORE_FILES = ("adf_core.h", "adf_core.c", "adf_fmu.h", "adf_fmu.c")
WRAPPER = {"2.0": "adf_fmi2.c", "3.0": "adf_fmi3.c"}
STEP_SIZE = 0.1  #: [s] DefaultExperiment step (the telemetry sample time)
STOP_TIME = 300.1  #: [s] as the pythonfmu diagnoser (its reference flights)
STRLEN = 4096  #: bytes a String parameter may hold (extra_detectors JSON)
DESCRIPTION = ("Airspeed-sensor fault diagnosis for small UAVs (Hansen & Blanke), native C "
               "core: wind EKF, adaptive thrust observer, v2 matched Huber GLRs with "
               "floating thresholds, clog channel, ray isolation and return to normal")


class NativeBuildError(RuntimeError):
    """Generating, compiling or validating a native FMU failed."""


# ----------------------------------------------------------------------------- variables
_CORE_FIELD = re.compile(r'\bF\((\w+)\)|FN\("(\w+)"|\{"(\w+)", offsetof\(adf_config')
_CORE_OUTPUT = re.compile(r'\bO[DI]\((\w+)\)')


def core_names() -> tuple[set[str], set[str]]:
    """(configuration fields, outputs) the C sources know (adf_core.c's field table,
    adf_fmu.c's output table)."""
    fields = {next(g for g in m if g) for m in
              _CORE_FIELD.findall((HERE / "adf_core.c").read_text())}
    outputs = set(_CORE_OUTPUT.findall((HERE / "adf_fmu.c").read_text()))
    return fields - {"n"}, outputs - {"n"}  # "n": the macros' own parameter


def native_variables(config: DiagnoserConfig) -> tuple[tables.FmuVariable, ...]:
    """The native FMU's variables: the pythonfmu diagnoser's (one table, so the two cannot
    drift).  NativeBuildError when the table has an output the C code does not compute, or
    lacks a parameter the C core reads."""
    variables = tables.diagnoser_variables(config)
    fields, outputs = core_names()
    names = {v.name for v in variables}
    missing = sorted(v.name for v in variables if v.causality == "output"
                     and v.name not in outputs)
    if missing:
        raise NativeBuildError(f"outputs {', '.join(missing)}: not computed by the native "
                               f"core (fmu_src/native/adf_fmu.c)")
    unknown = sorted(fields - names)
    if unknown:
        raise NativeBuildError(f"the native core reads {', '.join(unknown)}, which "
                               f"DiagnoserConfig does not have")
    return variables


# ----------------------------------------------------------------------------- C sources
def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def model_header(variables: tuple[tables.FmuVariable, ...], guid: str) -> str:
    """adf_model.h: the variable table (index + 1 = value reference)."""
    kinds = {"Real": 0, "Integer": 1, "Boolean": 2, "String": 3}
    causes = {"parameter": 0, "input": 1, "output": 2}
    rows, n_str = [], 0
    for v in variables:
        if v.kind == "String":
            if len(v.start.encode()) >= STRLEN:
                raise NativeBuildError(f"{v.name}: start value longer than {STRLEN - 1} bytes")
            start, start_str, slot = "0.0", _c_string(v.start), n_str
            n_str += 1
        else:
            start = repr(float(v.start)) if v.kind == "Real" else str(int(v.start))
            start_str, slot = '""', -1
        rows.append(f"    {{{_c_string(v.name)}, {kinds[v.kind]}, {causes[v.causality]}, "
                    f"{int(v.tunable)}, {start}, {start_str}, {slot}}},")
    return "\n".join([
        "/* Generated by fmu_src/native/build.py from airspeed_fdi.fmi.variables: do not "
        "edit. */",
        "#ifndef ADF_MODEL_H", "#define ADF_MODEL_H",
        f"#define ADF_NVARS {len(variables)}", f"#define ADF_NSTR {n_str}",
        f"#define ADF_STRLEN {STRLEN}", f"#define ADF_GUID {_c_string(guid)}",
        "static const adf_var ADF_VARS[ADF_NVARS] = {", *rows, "};", "#endif", ""])


_TYPEDEF = re.compile(r"typedef\s+(fmi[23]Status)\s+(fmi[23]\w+)TYPE\s*\((.*?)\);", re.S)


def fmi_headers() -> Path:
    """The folder of FMI headers that the installed fmpy ships (fmpy/c-code)."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file() or not (path / "fmi3Functions.h").is_file():
        raise NativeBuildError(f"{path}: fmpy's FMI headers (fmi2Functions.h, "
                               f"fmi3Functions.h) are missing")
    return path


def stubs(version: str, implemented: str) -> str:
    """C definitions, returning an error, of every status-returning FMI function of
    ``version``'s headers that the wrapper source ``implemented`` does not define."""
    major = version[0]
    header = (fmi_headers() / f"fmi{major}FunctionTypes.h").read_text()
    out = [f"/* Generated by fmu_src/native/build.py from fmpy's fmi{major}FunctionTypes.h: "
           f"the FMI {version} functions this co-simulation FMU does not implement. */",
           "#include \"adf_fmu.h\"", f"#include \"fmi{major}Functions.h\"", ""]
    for status, name, args in _TYPEDEF.findall(header):
        if re.search(rf"\b{name}\s*\(", implemented):
            continue
        params = " ".join(args.split())
        names = [re.split(r"[\s*]+", p.strip().rstrip("[]").replace("[]", ""))[-1]
                 for p in params.split(",")]
        first = names[0]
        unused = " ".join(f"(void){n};" for n in names[1:])
        out.append(f"{status} {name}({params}) {{\n    {unused}\n"
                   f"    return ({status})adf_fmu_unsupported({first} ? *(adf_fmu **){first}"
                   f" : NULL, \"{name}\");\n}}\n")
    return "\n".join(out)


# ----------------------------------------------------------------------------- XML
def _skeleton_fmi2(name: str, guid: str, variables: tuple[tables.FmuVariable, ...]) -> bytes:
    """A bare FMI 2.0 description (the pythonfmu shape) for complete_model_description."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": name, "guid": guid, "description": DESCRIPTION,
        "author": "airspeed-fdi", "version": __version__, "license": "MIT",
        "variableNamingConvention": "structured"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions":
        "true", "canInterpolateInputs": "false", "canRunAsynchronuously": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for src in _sources("2.0"):
        if src.endswith(".c"):
            ET.SubElement(files, "File", name=src)
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", name="logStatusError", description="errors")
    ET.SubElement(cats, "Category", name="logAll", description="everything else")
    mv = ET.SubElement(root, "ModelVariables")
    outputs = []
    for i, v in enumerate(variables, 1):
        attrs = {"name": v.name, "valueReference": str(i), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, v.kind, start=_start(v))
        if v.causality == "output":
            outputs.append(i)
    ms = ET.SubElement(root, "ModelStructure")
    out = ET.SubElement(ms, "Outputs")
    for i in outputs:
        ET.SubElement(out, "Unknown", index=str(i))
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _start(v: tables.FmuVariable) -> str:
    if v.kind == "Real":
        return _number(float(v.start))
    if v.kind == "Boolean":
        return "true" if v.start else "false"
    if v.kind == "Integer":
        return str(int(v.start))
    return str(v.start)


def model_description_fmi2(name: str, guid: str,
                           variables: tuple[tables.FmuVariable, ...]) -> bytes:
    """The FMI 2.0 modelDescription.xml, completed as the pythonfmu FMUs' are."""
    return complete_model_description(
        _skeleton_fmi2(name, guid, variables), variables,
        default_experiment={"startTime": 0.0, "stopTime": STOP_TIME, "stepSize": STEP_SIZE},
        cosimulation={"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                      "canHandleVariableCommunicationStepSize": True},
        attributes={"generationTool": f"airspeed-fdi {__version__} fmu_src/native/build.py"})


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def model_description_fmi3(name: str, guid: str,
                           variables: tuple[tables.FmuVariable, ...]) -> bytes:
    """The FMI 3.0 modelDescription.xml from the same table (``time`` is value reference 0)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": name, "instantiationToken": guid,
        "description": DESCRIPTION, "author": "airspeed-fdi", "version": __version__,
        "license": "MIT", "generationTool": f"airspeed-fdi {__version__} "
                                            f"fmu_src/native/build.py",
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "canHandleVariableCommunicationStepSize": "true",
        "hasEventMode": "false", "providesIntermediateUpdate": "false"})
    units = unit_definitions([v.unit for v in variables if v.kind == "Real"] + ["s"])
    root.append(units)
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", name="logStatusError", description="errors")
    ET.SubElement(cats, "Category", name="logAll", description="everything else")
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=_number(STOP_TIME),
                  stepSize=_number(STEP_SIZE))
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(mv, "Float64", name="time", valueReference="0", causality="independent",
                  variability="continuous", unit="s", description="simulation time")
    outputs = []
    for i, v in enumerate(variables, 1):
        attrs = {"name": v.name, "valueReference": str(i), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        if v.kind == "Real":
            attrs["unit"] = v.unit
        if v.kind in ("Real", "Integer"):
            cast = float if v.kind == "Real" else int
            if v.min is not None:
                attrs["min"] = _number(cast(v.min))
            if v.max is not None:
                attrs["max"] = _number(cast(v.max))
        if v.kind == "String":
            node = ET.SubElement(mv, "String", attrs)
            ET.SubElement(node, "Start", value=str(v.start))
        else:
            attrs["start"] = _start(v)
            ET.SubElement(mv, _FMI3_TYPES[v.kind], attrs)
        if v.causality == "output":
            outputs.append(i)
    ms = ET.SubElement(root, "ModelStructure")
    for i in outputs:
        ET.SubElement(ms, "Output", valueReference=str(i))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def build_description(name: str) -> bytes:
    """sources/buildDescription.xml of the FMI 3.0 FMU (what fmpy.build reads)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    conf = ET.SubElement(root, "BuildConfiguration", modelIdentifier=name)
    fs = ET.SubElement(conf, "SourceFileSet", language="C99")
    for src in _sources("3.0"):
        if src.endswith(".c"):
            ET.SubElement(fs, "SourceFile", name=src)
    ET.SubElement(conf, "Library", name="m")
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _sources(version: str) -> tuple[str, ...]:
    """The source files inside the FMU (sources/), generated ones included."""
    major = version[0]
    return (*CORE_FILES, "adf_model.h", WRAPPER[version], f"adf_fmi{major}_stubs.c")


# ----------------------------------------------------------------------------- build
def compiler() -> str:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise NativeBuildError("no C compiler (gcc/cc) on PATH: the native FMUs need one")
    return cc


def write_sources(version: str, variables: tuple[tables.FmuVariable, ...], guid: str,
                  dest: Path) -> list[Path]:
    """Copy the core and wrapper sources and write the generated ones into ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    major = version[0]
    for name in (*CORE_FILES, WRAPPER[version]):
        shutil.copy2(HERE / name, dest / name)
    (dest / "adf_model.h").write_text(model_header(variables, guid))
    wrapper = (HERE / WRAPPER[version]).read_text()
    (dest / f"adf_fmi{major}_stubs.c").write_text(stubs(version, wrapper))
    return [dest / s for s in _sources(version)]


#: optimisation flags of the shipped binaries: portable (no -march: the FMU runs on any
#: x86-64; the matched GLRs choose SSE2 or AVX2 at run time, adf_core.c), and no fused
#: multiply-add or other reassociation (-ffp-contract=off; never -ffast-math), so that
#: the results are the library's to round-off on every machine
OPT_FLAGS = ("-O2", "-ffp-contract=off")


def compile_binary(sources: list[Path], out: Path, cc: str | None = None) -> Path:
    """The shared library of an FMU, with fmpy's FMI headers; NativeBuildError on failure."""
    cmd = [cc or compiler(), "-std=c99", *OPT_FLAGS, "-Wall", "-Wextra", "-Werror", "-fPIC",
           "-shared", "-fvisibility=hidden", f"-I{fmi_headers()}", f"-I{sources[0].parent}",
           "-o", str(out), *(str(s) for s in sources if s.suffix == ".c"), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling {out.name} failed:\n{proc.stderr}")
    return out


def build_native(kind: str, dest: Path, config_file: Path,
                 log: Callable[[str], None] = print) -> Path:
    """Build, describe and validate the native FMU ``kind`` (a key of :data:`KINDS`) into
    ``dest``; the parameters start at the ``[diagnoser]`` configuration ``config_file``."""
    if kind not in KINDS:
        raise NativeBuildError(f"unknown native FMU {kind!r}; choose from {', '.join(KINDS)}")
    version = KINDS[kind]
    config = DiagnoserConfig.from_toml(config_file)
    variables = native_variables(config)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"airspeed-fdi:{kind}:{__version__}:"
                                + repr([dataclasses.astuple(v) for v in variables]))) + "}"
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / f"{kind}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"build_{kind}_") as tmp:
        src = Path(tmp) / "sources"
        sources = write_sources(version, variables, guid, src)
        binary = compile_binary(sources, Path(tmp) / f"{kind}.so")
        if version == "2.0":
            xml, platform = model_description_fmi2(kind, guid, variables), "linux64"
        else:
            xml, platform = model_description_fmi3(kind, guid, variables), "x86_64-linux"
        tmp_fmu = out.with_suffix(".fmu.tmp")
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            zf.write(binary, f"binaries/{platform}/{kind}.so")
            for s in sources:
                zf.write(s, f"sources/{s.name}")
            if version == "3.0":
                zf.writestr("sources/buildDescription.xml", build_description(kind))
            zf.write(config_file, "resources/airspeed_fdi_diagnoser_defaults.toml")
        tmp_fmu.replace(out)
    from fmpy.validation import validate_fmu

    problems = list(validate_fmu(str(out)))
    if problems:
        raise NativeBuildError(f"{kind}: fmpy validate found {len(problems)} problem(s):\n  "
                               + "\n  ".join(problems))
    return out
