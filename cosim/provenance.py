"""Where a run came from: package versions and the git revision of the code."""
from __future__ import annotations

import functools
import importlib.metadata
import platform
import subprocess
from pathlib import Path

PACKAGES = ("quattro-cosim", "numpy", "mujoco", "fmpy", "foxglove-sdk", "mcap", "control", "dask")


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return tuple(out.items())


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages a run depends on (read once per process)."""
    return dict(_versions())


def git_revision(start: Path | None = None) -> str:
    """The commit of the working tree the package runs from, with '+dirty' if modified; '' if none."""
    return _git_revision(str(Path(start or Path(__file__).resolve().parent)))


@functools.lru_cache(maxsize=8)
def _git_revision(root: str) -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5).stdout.strip()
        if not rev:
            return ""
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return ""
