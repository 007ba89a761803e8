"""Where numba caches the compiled kernels: one folder per content of their sources, seeded
from a cache shipped beside the package (in an FMU).

numba's own cache keys a function on its source file alone, beside it in ``__pycache__`` (or
under ``NUMBA_CACHE_DIR`` by the file's absolute path).  That is wrong twice for the kernels
here: the diagnoser kernel compiles the GLRT kernel and constants of other modules into its
code, so a change in those would load a stale cache; and an FMU unpacks its copy of the
package into a fresh folder each time, so every FMU run in a new process would compile from
scratch (tens of seconds on a busy machine).

:func:`install` registers, ahead of numba's locators, one that serves only the kernel modules
of this package folder (:data:`GROUPS`: the diagnoser's kernels, the plant's dynamics): the
cache of a group goes to ``<NUMBA_CACHE_DIR or the user cache>/<group>-<digest>`` with
``digest`` the SHA-256 of every source the group's functions depend on, which is also the
freshness stamp.  Any copy of the same sources, wherever it lies, shares the compiled code;
any change to them gives a new folder.

**Seed**: an FMU built by ``build_fmu.py`` carries the cache compiled at build time in
``resources/numba_seed/<group>-<digest>`` (beside its ``airspeed_fdi`` folder).  When the
user's folder of a group has no index yet, :func:`install` copies the seed's files into it,
so the first process on a new machine loads instead of compiling.  numba itself decides
whether a seeded entry is usable: its index keys each entry on the signature, the numba
version and the target machine (CPU name and features); an entry compiled for another CPU is
ignored and numba compiles once, into the same folder, beside it.

It relies on numba's cache-locator classes (``numba.core.caching``); where they are missing
numba's default caching is left as it is.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

_HERE = Path(__file__).resolve().parent
#: the diagnoser's modules whose functions are cached this way
KERNEL_MODULES = ("_glrt_kernel.py", "_diagnoser_kernel.py", "_v2_kernel.py")
#: every source whose code or constants the diagnoser kernels compile in
KERNEL_SOURCES = (*KERNEL_MODULES, "_diagnoser_state.py", "glrt.py", "atmosphere.py",
                  "thrust_observer.py", "wind_ekf.py", "signals.py", "decision.py", "faults.py",
                  "reset.py", "whitening.py", "propeller.py", "_numba_cache.py")
#: the plant's modules whose functions are cached this way: the step dynamics
#: (plant/backend.py compiles plant/dynamics.py's functions with helpers inlined) and the
#: per-sample and whole-flight kernels (plant/kernel.py, what CompiledAircraftSim and so
#: AirframeSim.fmu step)
PLANT_MODULES = ("plant/dynamics.py", "plant/kernel.py")
#: every source whose code or constants the plant's kernels compile in
PLANT_SOURCES = (*PLANT_MODULES, "plant/backend.py", "plant/sensors.py", "plant/isa.py",
                 "plant/faults.py", "plant/wind.py", "atmosphere.py", "_numba_cache.py")
#: cache group -> (modules served, sources hashed), paths relative to the package folder
GROUPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "airspeed_fdi": (KERNEL_MODULES, KERNEL_SOURCES),
    "airspeed_fdi-plant": (PLANT_MODULES, PLANT_SOURCES),
}
#: the seed folder's name, beside the package folder (an FMU's resources/)
SEED_FOLDER = "numba_seed"


def sources_digest(folder: Path = _HERE, group: str = "airspeed_fdi") -> str:
    """SHA-256 (hex) of ``group``'s sources in ``folder``, in :data:`GROUPS` order."""
    h = hashlib.sha256()
    for name in GROUPS[group][1]:
        h.update(name.encode())
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def folder_name(group: str, folder: Path = _HERE) -> str:
    """``<group>-<digest[:20]>``: the cache folder of ``group`` (user cache and seed)."""
    return f"{group}-{sources_digest(folder, group)[:20]}"


def cache_root() -> str:
    """``NUMBA_CACHE_DIR`` if set, else numba's user cache folder (``~/.cache/numba``)."""
    from numba.core import caching, config

    return config.CACHE_DIR or caching.AppDirs(appname="numba",
                                               appauthor=False).user_cache_dir


def seed(source: Path, target: Path) -> int:
    """Copy the cache files of ``source`` missing in ``target`` (created); returns how many.

    Each file is written under a temporary name and renamed, so a concurrent reader sees a
    whole file or none; an index already in ``target`` is kept (it may list entries compiled
    here)."""
    if not source.is_dir():
        return 0
    target.mkdir(parents=True, exist_ok=True)
    copied = 0
    for src in sorted(source.iterdir()):
        dst = target / src.name
        if not src.is_file() or dst.exists():
            continue
        fd, tmp = tempfile.mkstemp(dir=target, prefix=f".{src.name}.")
        os.close(fd)
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
        copied += 1
    return copied


def install() -> bool:
    """Register the locator (once per process) and seed the user's cache folders from a
    shipped seed; False if numba's caching API is missing."""
    try:
        from numba.core import caching
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba >= 0.61 / older
        locators = impl._locator_classes
        base_class = caching._CacheLocator
    except (ImportError, AttributeError):  # pragma: no cover - other numba versions
        return False
    if any(getattr(c, "airspeed_fdi_kernels", False) for c in locators):
        return True
    root = cache_root()
    served: dict[str, tuple[str, str]] = {}  # module (relative path) -> (cache path, digest)
    for group, (modules, _sources) in GROUPS.items():
        digest = sources_digest(_HERE, group)
        path = os.path.join(root, f"{group}-{digest[:20]}")
        for module in modules:
            served[module] = (path, digest)
        shipped = _HERE.parent / SEED_FOLDER / f"{group}-{digest[:20]}"
        if shipped.is_dir() and not any(Path(path).glob("*.nbi")):
            try:
                seed(shipped, Path(path))
            except OSError:
                pass  # not writable: numba compiles (and its locator decides where to save)

    class KernelCacheLocator(base_class):
        """numba cache locator for this package's kernels (see the module docstring)."""

        airspeed_fdi_kernels = True

        def __init__(self, py_func: object, path: str, digest: str) -> None:
            self._lineno = py_func.__code__.co_firstlineno
            self._path = path
            self._digest = digest

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> str:
            return self._digest

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func: object, py_file: str) -> KernelCacheLocator | None:
            try:
                module = Path(py_file).resolve().relative_to(_HERE).as_posix()
            except ValueError:
                return None
            if module not in served:
                return None
            self = cls(py_func, *served[module])
            try:
                self.ensure_cache_path()
            except OSError:
                return None  # not writable: numba's own locators decide
            return self

    locators.insert(0, KernelCacheLocator)
    return True
