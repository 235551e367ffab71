"""The compiled engine: kernel.c, built on first use, loaded with ctypes.

Why it exists: run from Python, the exchange costs tens of microseconds of
Python per step around the FMUs (one call per port group per participant,
docs/performance.md), as much as a fast FMU's own step. The kernel runs the
same exchange in C for systems whose participants all have a compiled form
(FMUs, tables; see kernel.c) and returns to Python only where Python is needed
(cosim.master.compiled).

The library has no dependency but the C library: the FMUs are reached through
function pointers of the libraries already loaded. It is built
with cmake (the ``cmake`` PyPI package) and the system's C compiler into the
user's cache directory, keyed by the source's hash, so an edited kernel is
rebuilt and concurrent first builds (Dask workers) do not collide.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import sys
import tempfile
from pathlib import Path

from cosim.errors import CosimError

SOURCE_DIR = Path(__file__).resolve().parent
SOURCES = ("kernel.c", "CMakeLists.txt")


class NativeUnavailable(CosimError):
    """The compiled engine cannot be built or loaded here (the Python engine still works)."""


_LIB: ctypes.CDLL | None = None
_FAILURE: str | None = None


def cache_dir() -> Path:
    """Where built kernels live: $COSIM_NATIVE_CACHE, else the user cache directory if it can be
    written, else a directory of this user's in the system's temporary directory."""
    if os.environ.get("COSIM_NATIVE_CACHE"):
        return Path(os.environ["COSIM_NATIVE_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or (
        os.environ.get("LOCALAPPDATA") if os.name == "nt" else None) or Path.home() / ".cache"
    preferred = Path(base) / "cosim" / "native"
    try:
        preferred.mkdir(parents=True, exist_ok=True)
        if os.access(preferred, os.W_OK):
            return preferred
    except OSError:
        pass
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"cosim-native-{user}"


def source_hash() -> str:
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((SOURCE_DIR / name).read_bytes())
    h.update(f"{sys.platform}-{platform.machine()}".encode())
    return h.hexdigest()[:16]


def library_path() -> Path:
    suffix = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
    return cache_dir() / f"cosim_native-{source_hash()}{suffix}"


def build(quiet: bool = False) -> Path:
    """Build the kernel into the cache (if not there yet) and return the library's path.

    Raises NativeUnavailable with one line (the first compiler or cmake error)
    when cmake or the compiler is missing or fails.
    """
    from cosim.models.build import cmake_project
    target = library_path()
    if target.is_file():
        return target
    if not quiet:
        print(f"building the compiled engine (once per machine) into {target.parent} ...", file=sys.stderr)
    return cmake_project(SOURCE_DIR, target, "cosim_native", "the compiled engine", NativeUnavailable)


def load(quiet: bool = False) -> ctypes.CDLL:
    """The kernel library (built if needed); NativeUnavailable if that fails. Cached per process."""
    global _LIB, _FAILURE
    if _LIB is not None:
        return _LIB
    if _FAILURE is not None:
        raise NativeUnavailable(_FAILURE)
    try:
        lib = ctypes.CDLL(str(build(quiet=quiet)))
        from cosim.native import structs
        structs.declare(lib)
    except NativeUnavailable as exc:
        _FAILURE = str(exc)
        raise
    except OSError as exc:
        _FAILURE = f"cannot load the compiled engine: {exc}"
        raise NativeUnavailable(_FAILURE) from None
    _LIB = lib
    return lib


def available() -> bool:
    try:
        load()
    except NativeUnavailable:
        return False
    return True
