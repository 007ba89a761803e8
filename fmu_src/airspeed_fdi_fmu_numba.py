"""Where numba keeps the compiled kernels of the ``airspeed_fdi`` copy inside an FMU.

The library's kernels are ``numba.njit(cache=True)``: numba's default locator caches them in
``__pycache__`` beside the source, which for an FMU is the host's fresh extraction folder
(fmpy extracts to a new temporary folder per simulation and deletes it afterwards), so every
extraction compiled them again (2.7 s).  :func:`install` registers a numba cache locator for
the source files under this FMU's ``resources/`` only: their cache lives in the user's cache
folder, keyed by the package version,

    $AIRSPEED_FDI_CACHE_DIR, else $XDG_CACHE_HOME/airspeed-fdi, else ~/.cache/airspeed-fdi
    (Windows: %LOCALAPPDATA%\\airspeed-fdi)  /  <version>/numba/<module folder>

and numba's own index checks a content hash of each source file, so an FMU with other code
under the same version compiles afresh instead of loading a stale entry.  Other packages'
kernels (the host's own numba code) keep numba's locators.  A host that chose its own
locators (``NUMBA_CACHE_LOCATOR_CLASSES``) keeps them.  Without numba this does nothing.

Travels in each FMU's ``resources/`` beside the slave (imported by the support module before
any ``airspeed_fdi`` kernel is decorated).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

RESOURCES = Path(__file__).resolve().parent


def cache_root(version: str) -> Path:
    """The compiled-kernel cache folder of airspeed-fdi ``version`` for this user."""
    base = os.environ.get("AIRSPEED_FDI_CACHE_DIR")
    if not base:
        if sys.platform == "win32":
            base = os.path.join(os.environ.get("LOCALAPPDATA", str(Path.home())),
                                "airspeed-fdi")
        else:
            xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
            base = os.path.join(xdg, "airspeed-fdi")
    return Path(base) / version / "numba"


def install(version: str, resources: Path = RESOURCES) -> Path | None:
    """Cache the kernels of the sources under ``resources`` in :func:`cache_root`.

    Returns the cache folder, or None when numba is missing, the host chose its locators,
    or the folder cannot be created (numba then uses its default locators).
    """
    try:
        from numba.core import caching, config
    except ImportError:
        return None
    if getattr(config, "CACHE_LOCATOR_CLASSES", None):
        return None
    root = cache_root(version)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    resources = resources.resolve()
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin", None)
    base = getattr(caching, "_CacheLocator", None)
    if mixin is None or base is None:
        return None

    class FmuResourcesCacheLocator(mixin, base):  # numba's locator protocol
        """Sources under the FMU's resources/ -> the user's airspeed-fdi cache."""

        def __init__(self, py_func, py_file) -> None:  # noqa: ANN001
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            relative = Path(py_file).resolve().parent.relative_to(resources)
            self._cache_path = str(root.joinpath(*relative.parts))

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206
            try:
                Path(py_file).resolve().relative_to(resources)
            except (ValueError, OSError):
                return None
            return super().from_function(py_func, py_file)

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):  # a numba without this protocol: its own locators
        return None
    # one locator per resources folder: drop the one of an earlier extraction of this FMU
    classes[:] = [c for c in classes if c.__name__ != FmuResourcesCacheLocator.__name__]
    classes.insert(0, FmuResourcesCacheLocator)
    return root
