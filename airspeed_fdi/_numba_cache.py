"""Where numba caches the compiled kernels: one folder per content of their sources.

numba's own cache keys a function on its source file alone, beside it in ``__pycache__`` (or
under ``NUMBA_CACHE_DIR`` by the file's absolute path).  That is wrong twice for the kernels
here: the diagnoser kernel compiles the GLRT kernel and constants of other modules into its
code, so a change in those would load a stale cache; and an FMU unpacks its copy of the
package into a fresh folder each time, so every FMU run in a new process would compile from
scratch (tens of seconds on a busy machine).

:func:`install` registers, ahead of numba's locators, one that serves only the kernel modules
of this package folder: the cache goes to ``<NUMBA_CACHE_DIR or the user cache>/airspeed_fdi-
<digest>`` with ``digest`` the SHA-256 of every source the kernels depend on, which is also
the freshness stamp.  Any copy of the same sources, wherever it lies, shares the compiled
code; any change to them gives a new folder.  It relies on numba's cache-locator classes
(``numba.core.caching``); where they are missing numba's default caching is left as it is.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
#: the modules whose functions are cached this way
KERNEL_MODULES = ("_glrt_kernel.py", "_diagnoser_kernel.py", "_v2_kernel.py")
#: every source whose code or constants the kernels compile in
KERNEL_SOURCES = (*KERNEL_MODULES, "_diagnoser_state.py", "glrt.py", "atmosphere.py",
                  "thrust_observer.py", "wind_ekf.py", "signals.py", "decision.py", "faults.py",
                  "reset.py", "whitening.py", "propeller.py", "_numba_cache.py")


def sources_digest(folder: Path = _HERE) -> str:
    """SHA-256 (hex) of the kernel sources in ``folder``, in :data:`KERNEL_SOURCES` order."""
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        h.update(name.encode())
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def install() -> bool:
    """Register the locator (once per process); False if numba's caching API is missing."""
    try:
        from numba.core import caching, config
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba >= 0.61 / older
        locators = impl._locator_classes
        base_class = caching._CacheLocator
        app_dirs = caching.AppDirs
    except (ImportError, AttributeError):  # pragma: no cover - other numba versions
        return False
    if any(getattr(c, "airspeed_fdi_kernels", False) for c in locators):
        return True
    digest = sources_digest()

    class KernelCacheLocator(base_class):
        """numba cache locator for this package's kernels (see the module docstring)."""

        airspeed_fdi_kernels = True

        def __init__(self, py_func: object, py_file: str) -> None:
            self._lineno = py_func.__code__.co_firstlineno
            root = config.CACHE_DIR or app_dirs(appname="numba", appauthor=False).user_cache_dir
            self._path = os.path.join(root, f"airspeed_fdi-{digest[:20]}")

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> str:
            return digest

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func: object, py_file: str) -> KernelCacheLocator | None:
            path = Path(py_file).resolve()
            if path.parent != _HERE or path.name not in KERNEL_MODULES:
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None  # not writable: numba's own locators decide
            return self

    locators.insert(0, KernelCacheLocator)
    return True
