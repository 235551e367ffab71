"""Output paths, checked before any work starts.

A command that writes files checks where first, so that a mistyped ``-o``
costs one line and no computation: :func:`output_dir` makes a directory for a
command's outputs (and says why it cannot), :func:`output_file` checks that a
file can be written at a path. Both raise :class:`cosim.errors.InputError`.
"""
from __future__ import annotations

import os
from pathlib import Path

from cosim.errors import InputError


def _blocking_file(path: Path) -> Path | None:
    """The first existing non-directory on the way to ``path`` (``path`` itself included), if any."""
    for p in reversed((path, *path.parents)):
        if p.exists() and not p.is_dir():
            return p
    return None


def output_dir(path, what: str = "output directory") -> Path:
    """Make the directory ``path`` (and its parents) for a command's outputs; returns it as a Path.

    An existing directory is used as it is. An existing file at ``path`` or on
    the way to it, a directory that cannot be created or written to: one-line
    InputError naming the path and the reason.
    """
    path = Path(path)
    if str(path) == "":
        raise InputError(f"the {what} is an empty path")
    if path.exists() and not path.is_dir():
        raise InputError(f"the {what} {path} is an existing file; give a directory (new or existing)")
    blocking = _blocking_file(path)
    if blocking is not None:
        raise InputError(f"cannot create the {what} {path}: {blocking} is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the {what} {path}: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"cannot write into the {what} {path}: permission denied")
    return path


def output_file(path, what: str = "output file") -> Path:
    """Check that a file can be written at ``path``, making its parent directories; returns it as a Path.

    ``path`` may exist as a file (it is replaced); a directory there, a file on
    the way to it, or a directory that cannot be created or written to is a
    one-line InputError.
    """
    path = Path(path)
    if str(path) in ("", "."):
        raise InputError(f"the {what} is an empty path")
    if path.is_dir():
        raise InputError(f"the {what} {path} is a directory; give a file name")
    parent = path.parent
    blocking = _blocking_file(parent)
    if blocking is not None:
        raise InputError(f"cannot write the {what} {path}: {blocking} is a file, not a directory")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot write the {what} {path}: {exc.strerror or exc}") from None
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"cannot write the {what} {path}: permission denied")
    return path
