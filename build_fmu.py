"""Build the project's FMUs, complete and validate their modelDescription, write the SSP.

    python build_fmu.py                     # AirspeedDiagnoser.fmu, AirframeSim.fmu -> build/fmus/,
                                            # and models/AirspeedFDI.ssp
    python build_fmu.py --dest DIR --ssp P  # elsewhere
    python build_fmu.py --only Passthrough  # the benchmark's reference FMU
    python build_fmu.py --config my.toml    # diagnoser start values from another aircraft's
                                            # configuration (default models/diagnoser_banshee.toml)
    python build_fmu.py --only AirspeedDiagnoserNative AirspeedDiagnoserNative3
                                            # the native C diagnoser, FMI 2.0 and FMI 3.0
                                            # (fmu_src/native/build.py; no Python on the host;
                                            # the same start values as AirspeedDiagnoser)

Each FMU is built by ``pythonfmu build`` in its own process (the builder imports the slave
module, and a module stays cached in the process that imported it), with the
``airspeed_fdi`` package and the slaves' support modules copied into ``resources/``.  The
diagnoser's parameters start at the ``--config`` configuration (copied into the FMU as
``resources/airspeed_fdi_diagnoser_defaults.toml``).  The modelDescription.xml is then
completed from :mod:`airspeed_fdi.fmi.variables` (units, UnitDefinitions, min/max,
variabilities, DefaultExperiment) and validated with ``fmpy.validation``.  On Linux the
linux64 binary becomes the status shim ``fmu_src/fmi2_status_shim.c`` (compiled with the
system C compiler) over pythonfmu's binary, renamed ``<id>_pythonfmu.so``: the FMU can then
return fmi2Error with a message (see fmu_src/README.md).  A build problem exits with code 1,
an unreadable or invalid ``--config`` with code 2.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from airspeed_fdi import __version__  # noqa: E402
from airspeed_fdi.config import DiagnoserConfig  # noqa: E402
from airspeed_fdi.fmi import variables as tables  # noqa: E402
from airspeed_fdi.fmi.model_description import complete_model_description  # noqa: E402
from airspeed_fdi.fmi.ssp import SspComponent, SspConnection, write_ssp  # noqa: E402
from fmu_src.native.build import KINDS as NATIVE_KINDS  # noqa: E402
from fmu_src.native.build import NativeBuildError, build_native  # noqa: E402

FMU_SRC = ROOT / "fmu_src"
SUPPORT = FMU_SRC / "airspeed_fdi_fmu_support.py"
SHIM = FMU_SRC / "fmi2_status_shim.c"
#: the shipped diagnoser configuration (diagnoser v2 calibrated for the Banshee): the start
#: values of the pythonfmu and of the native diagnoser FMUs
DEFAULT_CONFIG = ROOT / "models" / "diagnoser_banshee.toml"
DEFAULTS_FILE = "airspeed_fdi_diagnoser_defaults.toml"  # = the slave's DEFAULTS_FILE
PACKAGE = ROOT / "airspeed_fdi"
DEFAULT_DEST = ROOT / "build" / "fmus"
DEFAULT_SSP = ROOT / "models" / "AirspeedFDI.ssp"
STEP_SIZE = 0.1  # [s] the telemetry sample time, the DefaultExperiment step


class BuildError(RuntimeError):
    """Building, completing or validating an FMU failed."""


@dataclass(frozen=True)
class FmuSpec:
    """How to build one FMU."""

    name: str  #: model identifier = slave class name = .fmu file stem
    script: Path
    variables: Callable[..., tuple[tables.FmuVariable, ...]]
    stop_time: float = 600.0
    variable_step: bool = True  #: canHandleVariableCommunicationStepSize
    extra_files: tuple[Path, ...] = field(default=(PACKAGE, SUPPORT))
    #: the start values come from a DiagnoserConfig (``variables(config)``, --config)
    configurable: bool = False
    #: copy the aircraft models (models/*.toml) to resources/models.  Every FMU carries them:
    #: the first FMU loaded in a process provides ``airspeed_fdi`` to all the others (one
    #: package per process, FMI_NOTES trap 2), and the plant looks for its models beside it.
    bundle_models: bool = True



SPECS: dict[str, FmuSpec] = {
    "AirspeedDiagnoser": FmuSpec("AirspeedDiagnoser", FMU_SRC / "airspeed_diagnoser_slave.py",
                                 tables.diagnoser_variables, stop_time=300.1,
                                 configurable=True),
    "AirframeSim": FmuSpec("AirframeSim", FMU_SRC / "airframe_sim_slave.py",
                           tables.airframe_variables, variable_step=False),
    "Passthrough": FmuSpec("Passthrough", FMU_SRC / "passthrough_slave.py",
                           tables.passthrough_variables),
}
DEFAULT_FMUS = ("AirspeedDiagnoser", "AirframeSim")


def load_config(path: Path) -> DiagnoserConfig:
    """The diagnoser configuration in ``path`` (ValueError naming the file and the field)."""
    return DiagnoserConfig.from_toml(path)


def _pythonfmu_build(spec: FmuSpec, workdir: Path, config_file: Path | None = None) -> Path:
    """Run ``pythonfmu build`` for ``spec`` in a subprocess; returns the raw .fmu.

    With ``config_file`` the slave script is staged beside a copy of it named
    DEFAULTS_FILE (the builder instantiates the slave from the script's folder) and the
    copy is bundled into ``resources/``."""
    script = spec.script
    extra = [str(p) for p in spec.extra_files]
    if config_file is not None:
        stage = workdir / "stage"
        stage.mkdir()
        script = Path(shutil.copy2(spec.script, stage))
        defaults = Path(shutil.copy2(config_file, stage / DEFAULTS_FILE))
        extra.append(str(defaults))
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script),
           "-d", str(workdir), "--handle-state", "--serialize-state"]
    if not spec.variable_step:
        cmd.append("--no-variable-step")
    cmd += extra
    seed = numba_seed(workdir, config_file)
    if seed is not None:  # resources/numba_seed: the compiled kernels (see numba_seed)
        cmd.append(str(seed))
    if spec.bundle_models:  # resources/models/<aircraft>.toml, where the plant looks for it
        models = workdir / "bundle" / "models"
        models.mkdir(parents=True)
        for toml in sorted((ROOT / "models").glob("*.toml")):
            shutil.copy2(toml, models)
        cmd.append(str(models))
    # the package is taken from this checkout whatever the install state of the environment
    pythonpath = os.pathsep.join(p for p in (str(ROOT), str(FMU_SRC), os.environ.get("PYTHONPATH"))
                                 if p)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=pythonpath)
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, env=env)
    fmu = workdir / f"{spec.name}.fmu"
    if proc.returncode != 0 or not fmu.is_file():
        raise BuildError(f"{spec.name}: pythonfmu build failed (exit {proc.returncode}):\n"
                         f"{proc.stdout}{proc.stderr}")
    return fmu


SEED_CODE = """
import sys
from airspeed_fdi import _numba_cache
_numba_cache.install()
import airframe_sim_slave, airspeed_diagnoser_slave
from airspeed_fdi.config import DiagnoserConfig
for path in sys.argv[1:]:
    airspeed_diagnoser_slave.warm_up(DiagnoserConfig.from_toml(path))
airframe_sim_slave.warm_up()
print(_numba_cache.cache_root())
"""
#: the configurations whose kernels every FMU's seed holds besides the diagnoser's own
#: start values: one per detection scheme (``detection`` is a parameter a host may set
#: before initialisation), the paper's and v2
SEED_PRESETS = (ROOT / "models" / "presets" / "paper.toml", DEFAULT_CONFIG)


def numba_seed(workdir: Path, config_file: Path | None = None) -> Path | None:
    """``workdir/numba_seed``: the kernel cache folders of airspeed_fdi/_numba_cache.py,
    which every FMU ships so that a new machine loads them at instantiation instead of
    compiling; None without numba.

    The slaves' warm-ups compile (or load from the user's cache) the kernels of
    ``config_file`` (the diagnoser's start values; default DEFAULT_CONFIG), of
    :data:`SEED_PRESETS` (every detection scheme) and of AirframeSim in a subprocess; the
    user's cache folders of those kernels are then copied."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1",
               PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), str(FMU_SRC),
                                                      os.environ.get("PYTHONPATH")) if p))
    try:
        import numba  # noqa: F401
    except ImportError:
        return None
    configs = dict.fromkeys(str(p) for p in (config_file or DEFAULT_CONFIG, *SEED_PRESETS))
    proc = subprocess.run([sys.executable, "-c", SEED_CODE, *configs], capture_output=True,
                          text=True, env=env, cwd=workdir)
    if proc.returncode != 0:
        raise BuildError(f"compiling the numba kernels for the seed failed:\n{proc.stderr}")
    from airspeed_fdi import _numba_cache

    seed = workdir / _numba_cache.SEED_FOLDER
    for group in _numba_cache.GROUPS:
        name = _numba_cache.folder_name(group)
        shutil.copytree(Path(proc.stdout.strip().splitlines()[-1]) / name, seed / name,
                        ignore=shutil.ignore_patterns(".*"))
    return seed


def compile_shim(workdir: Path, log: Callable[[str], None] = print) -> bytes | None:
    """The linux64 status shim (fmu_src/fmi2_status_shim.c) compiled with the system C
    compiler, or None (with a warning) where there is none or not on Linux."""
    if not sys.platform.startswith("linux"):
        return None
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        log("warning: no C compiler: the FMU keeps pythonfmu's binary (errors become "
            "fmi2Discard/fmi2Fatal, messages only with loggingOn)")
        return None
    out = workdir / "shim.so"
    proc = subprocess.run([compiler, "-std=gnu99", "-shared", "-fPIC", "-O2", "-Wall",
                           "-Werror", "-fvisibility=hidden", "-o", str(out), str(SHIM),
                           "-ldl"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling {SHIM.name} failed:\n{proc.stdout}{proc.stderr}")
    return out.read_bytes()


def _rewrite(raw: Path, dest: Path, model_description: bytes, model_identifier: str,
             shim: bytes | None = None) -> None:
    """Copy the archive ``raw`` to ``dest`` with a new modelDescription.xml, no bytecode,
    and with ``shim`` as the linux64 binary (pythonfmu's renamed <id>_pythonfmu.so)."""
    binary = f"binaries/linux64/{model_identifier}.so"
    tmp = dest.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename == "modelDescription.xml":
                continue
            if "__pycache__/" in item.filename or item.filename.endswith(".pyc"):
                continue
            data = zin.read(item.filename)
            if shim is not None and item.filename == binary:
                inner = zipfile.ZipInfo(f"binaries/linux64/{model_identifier}_pythonfmu.so",
                                        item.date_time)
                inner.external_attr = item.external_attr
                zout.writestr(inner, data, zipfile.ZIP_DEFLATED)
                data = shim
            zout.writestr(item, data, zipfile.ZIP_DEFLATED)
        zout.writestr("modelDescription.xml", model_description)
    tmp.replace(dest)


def validate(fmu: Path) -> list[str]:
    """fmpy's validation problems for ``fmu`` (empty when valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu)))


def build_one(spec: FmuSpec, dest: Path, config_file: Path = DEFAULT_CONFIG,
              log: Callable[[str], None] = print) -> Path:
    """Build, complete and validate one FMU into ``dest``; raises BuildError on a problem.
    A configurable FMU (the diagnoser) starts its parameters at ``config_file``."""
    dest.mkdir(parents=True, exist_ok=True)
    variables = spec.variables(load_config(config_file)) if spec.configurable \
        else spec.variables()
    with tempfile.TemporaryDirectory(prefix=f"build_{spec.name}_") as tmp:
        raw = _pythonfmu_build(spec, Path(tmp), config_file if spec.configurable else None)
        shim = compile_shim(Path(tmp), log)
        with zipfile.ZipFile(raw) as zf:
            xml = zf.read("modelDescription.xml")
        try:
            completed = complete_model_description(
                xml, variables,
                default_experiment={"startTime": 0.0, "stopTime": spec.stop_time,
                                    "stepSize": STEP_SIZE},
                cosimulation={"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                              "canHandleVariableCommunicationStepSize": spec.variable_step},
                attributes={"generationTool": f"PythonFMU + airspeed-fdi {__version__} "
                                              f"build_fmu.py"})
        except ValueError as exc:
            raise BuildError(f"{spec.name}: cannot complete modelDescription.xml: {exc}") \
                from exc
        out = dest / f"{spec.name}.fmu"
        _rewrite(raw, out, completed, spec.name, shim)
    problems = validate(out)
    if problems:
        raise BuildError(f"{spec.name}: fmpy validate found {len(problems)} problem(s):\n  "
                         + "\n  ".join(problems))
    return out


def write_system_ssp(fmus: dict[str, Path], path: Path,
                     config_file: Path = DEFAULT_CONFIG) -> Path:
    """models/AirspeedFDI.ssp: AirframeSim -> AirspeedDiagnoser by name, open loop (the
    alarm feedback needs a Boolean negation the SSP masters do not apply), with the
    diagnoser's parameter set (``config_file``) as an .ssv referenced from the .ssd."""
    from airspeed_fdi.cosim.system import AIRFRAME, DIAGNOSER, system_connections

    diagnoser_vars = SPECS["AirspeedDiagnoser"].variables(load_config(config_file))
    components = [SspComponent(AIRFRAME, fmus["AirframeSim"], SPECS["AirframeSim"].variables()),
                  SspComponent(DIAGNOSER, fmus["AirspeedDiagnoser"], diagnoser_vars,
                               parameters=tuple(v for v in diagnoser_vars
                                                if v.causality == "parameter"))]
    connections = []
    for con in system_connections(feedback=False):
        (src, src_var), (dst, dst_var) = con.source.split(".", 1), con.target.split(".", 1)
        connections.append(SspConnection(src, src_var, dst, dst_var))
    return write_ssp(path, "AirspeedFDI", components, connections,
                     stop_time=SPECS["AirframeSim"].stop_time,
                     description="simulated airframe telemetry feeding the airspeed-sensor "
                                 "fault diagnoser (open loop)")


def build(names: Sequence[str] = DEFAULT_FMUS, dest: Path = DEFAULT_DEST,
          ssp: Path | None = DEFAULT_SSP, log: Callable[[str], None] = print,
          config_file: Path | None = None) -> dict[str, Path]:
    """Build the FMUs ``names`` into ``dest`` and, when both system FMUs are built, the SSP.
    ``config_file``: the diagnoser's start values (a ``[diagnoser]`` TOML; None: the shipped
    DEFAULT_CONFIG), for the pythonfmu and the native diagnoser alike."""
    config_file = DEFAULT_CONFIG if config_file is None else config_file
    out = {}
    for name in names:
        if name in NATIVE_KINDS:  # the C diagnoser: fmu_src/native/build.py
            t0 = time.perf_counter()
            try:
                out[name] = build_native(name, Path(dest), Path(config_file), log)
            except NativeBuildError as exc:
                raise BuildError(str(exc)) from exc
            log(f"built and validated {out[name]} ({time.perf_counter() - t0:.1f} s)")
            continue
        if name not in SPECS:
            raise BuildError(f"unknown FMU {name!r}; choose from {', '.join(SPECS)}")
        t0 = time.perf_counter()
        out[name] = build_one(SPECS[name], Path(dest), Path(config_file), log)
        log(f"built and validated {out[name]} ({time.perf_counter() - t0:.1f} s)")
    if ssp is not None and {"AirframeSim", "AirspeedDiagnoser"} <= set(out):
        log(f"wrote {write_system_ssp(out, Path(ssp), Path(config_file))}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dest", type=Path, default=DEFAULT_DEST,
                        help="output folder for the .fmu files (default build/fmus)")
    parser.add_argument("--ssp", type=Path, default=DEFAULT_SSP,
                        help="where to write the SSP (default models/AirspeedFDI.ssp)")
    parser.add_argument("--no-ssp", action="store_true", help="do not write the SSP")
    parser.add_argument("--only", nargs="+", choices=sorted([*SPECS, *NATIVE_KINDS]),
                        default=None,
                        help="build only these FMUs")
    parser.add_argument("--clean", action="store_true", help="empty --dest first")
    parser.add_argument("--config", type=Path, default=None, metavar="PATH",
                        help="diagnoser configuration ([diagnoser] TOML) whose values become "
                             "the diagnoser parameters' start values (default "
                             "models/diagnoser_banshee.toml, diagnoser v2 calibrated for the "
                             "Banshee; the native FMUs implement v2 only)")
    args = parser.parse_args(argv)
    if args.config is not None:  # the builds run in their own working folders
        args.config = args.config.resolve()
    try:
        for path in (args.config or DEFAULT_CONFIG,):
            load_config(path)
    except ValueError as exc:
        print(f"build_fmu.py: error: --config: {exc}", file=sys.stderr)
        return 2
    if args.clean and args.dest.exists():
        shutil.rmtree(args.dest)
    try:
        build(args.only or DEFAULT_FMUS, args.dest, None if args.no_ssp else args.ssp,
              config_file=args.config)
    except BuildError as exc:
        print(f"build_fmu.py: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
