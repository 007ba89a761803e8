"""The sources of another revision of this repository, for the benchmarks' in-run baselines.

    export_revision("627638e", dest)   # dest/<the tree at 627638e>

``git archive REF | tar -x``: only committed files, no worktree or branch is touched.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def export_revision(ref: str, dest: Path, option: str = "--baseline") -> Path:
    """The tree of commit ``ref`` unpacked into ``dest`` (created); returns ``dest``.
    SystemExit naming ``option`` and git's message when ``ref`` is not a revision."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], capture_output=True)
    if archive.returncode != 0:
        raise SystemExit(f"{option} {ref}: {archive.stderr.decode().strip()}")
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest
