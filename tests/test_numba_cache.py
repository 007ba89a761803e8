"""airspeed_fdi/_numba_cache.py: cache folders keyed by the sources' content, seeded from a
shipped cache without overwriting what the user's cache already holds."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from airspeed_fdi import _numba_cache as nc


def test_every_group_source_exists_and_the_digest_follows_the_content(tmp_path: Path) -> None:
    for group, (modules, sources) in nc.GROUPS.items():
        assert set(modules) <= set(sources), group
        for name in sources:
            assert (nc._HERE / name).is_file(), (group, name)
    copy = tmp_path / "airspeed_fdi"
    shutil.copytree(nc._HERE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    for group in nc.GROUPS:  # any copy of the same sources shares the folder
        assert nc.folder_name(group, copy) == nc.folder_name(group)
    (copy / "plant" / "dynamics.py").write_text((copy / "plant" / "dynamics.py").read_text()
                                                + "\n# edited\n")
    assert nc.folder_name("airspeed_fdi-plant", copy) != nc.folder_name("airspeed_fdi-plant")
    assert nc.folder_name("airspeed_fdi", copy) == nc.folder_name("airspeed_fdi")


def test_seed_copies_only_the_missing_files(tmp_path: Path) -> None:
    shipped, user = tmp_path / "seed", tmp_path / "user" / "airspeed_fdi-x"
    shipped.mkdir()
    (shipped / "k.py311.nbi").write_bytes(b"shipped index")
    (shipped / "k.py311.1.nbc").write_bytes(b"shipped code")
    user.mkdir(parents=True)
    (user / "k.py311.nbi").write_bytes(b"the user's index")  # kept: it may list more entries
    assert nc.seed(shipped, user) == 1
    assert (user / "k.py311.nbi").read_bytes() == b"the user's index"
    assert (user / "k.py311.1.nbc").read_bytes() == b"shipped code"
    assert sorted(p.name for p in user.iterdir()) == ["k.py311.1.nbc", "k.py311.nbi"]
    assert nc.seed(shipped, user) == 0  # nothing left to copy
    assert nc.seed(tmp_path / "missing", tmp_path / "other") == 0
    assert not (tmp_path / "other").exists()


def test_locator_serves_the_kernel_modules_only() -> None:
    pytest.importorskip("numba")
    assert nc.install()
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    locator = next(c for c in impl._locator_classes if getattr(c, "airspeed_fdi_kernels", False))

    def f() -> None:
        pass

    for module, group in (("_glrt_kernel.py", "airspeed_fdi"),
                          ("plant/kernel.py", "airspeed_fdi-plant")):
        loc = locator.from_function(f, str(nc._HERE / module))
        assert loc is not None and Path(loc.get_cache_path()).name == nc.folder_name(group)
        assert loc.get_source_stamp() == nc.sources_digest(group=group)
    assert locator.from_function(f, str(nc._HERE / "diagnoser.py")) is None
    assert locator.from_function(f, __file__) is None
