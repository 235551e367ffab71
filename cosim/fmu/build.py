"""Build the controller FMUs from controllers/quattro_vs/ (fmpy + cmake + a C compiler).

One C source, two FMUs: ``fmus/quattro_vs_fmi2.fmu`` and ``fmus/quattro_vs_fmi3.fmu``.
For each FMI version the build

1. assembles a source FMU in ``fmus/build/fmi<v>/``: ``modelDescription.xml``
   and ``sources/`` (the C files, the generated ``quattro_vs_model.h`` and,
   for FMI 3, ``buildDescription.xml``), all rendered from
   :mod:`cosim.fmu.description`;
2. compiles the platform binary into ``binaries/<platform>/`` with
   :func:`fmpy.build.build_platform_binary` (cmake, in ``fmus/build/fmi<v>.cmake/``,
   output in ``fmus/build/fmi<v>.log``);
3. zips the tree to ``fmus/quattro_vs_fmi<v>.fmu`` (written aside, then renamed,
   so that a reader never sees half an archive).

The build needs only what ``pip install -e .`` installs plus a C compiler:
cmake comes from the ``cmake`` PyPI package, whose directory is put first on
the PATH of the build, so an unactivated virtual environment works too.
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy

from cosim.errors import FMUError, InputError
from cosim.fmu import description

ROOT = Path(__file__).resolve().parents[2]
SOURCE_DIR = ROOT / "controllers" / "quattro_vs"
FMU_DIR = ROOT / "fmus"
BUILD_DIR = FMU_DIR / "build"

#: the core every FMU compiles, then the wrapper of its FMI version
_CORE_SOURCES = ("law.c", "sampler.c", "instance.c")
VERSIONS = (2, 3)

# fmpy's build runs in a child process: its cmake output is captured there, whole, and
# the PATH that finds cmake is set for the child alone
_BUILD_SCRIPT = """
import json, sys
from fmpy.build import build_platform_binary
args = json.loads(sys.argv[1])
build_platform_binary(args["tree"], build_dir=args["cmake_dir"], all_warnings=True,
                      cmake_options=args["cmake_options"])
"""


def _check_version(fmi_version) -> int:
    if fmi_version not in VERSIONS:
        raise InputError(f"FMI version must be 2 or 3, got {fmi_version!r}")
    return int(fmi_version)


def fmu_path(fmi_version: int) -> Path:
    """Where the project's FMU for an FMI version lives (built or not)."""
    return FMU_DIR / f"{description.MODEL_IDENTIFIER}_fmi{_check_version(fmi_version)}.fmu"


def _shown(path: Path) -> str:
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def source_files(fmi_version: int) -> list[str]:
    """The C files of an FMU, relative to its ``sources/``."""
    return [*_CORE_SOURCES, f"fmi{_check_version(fmi_version)}.c"]


def build_inputs() -> list[Path]:
    """Every file whose change makes the built FMUs stale.

    The C sources, the variable table and this module, and the two modules the
    table takes its defaults from (the geometry and the law's constants).
    """
    from cosim.control import law
    from cosim.kinematics import geometry
    c_files = sorted(SOURCE_DIR.glob("*.[ch]"))
    return c_files + [Path(description.__file__), Path(__file__), Path(geometry.__file__), Path(law.__file__)]


def stale_reason(fmi_version: int, fmu: Path | None = None) -> str | None:
    """Why an FMU needs building ("missing", "sources changed"), or None if it is up to date."""
    fmu = fmu or fmu_path(fmi_version)
    if not fmu.is_file():
        return "missing"
    built = fmu.stat().st_mtime
    if any(p.stat().st_mtime > built for p in build_inputs() if p.exists()):
        return "sources changed"
    return None


def ensure_fmu(fmi_version: int, *, quiet: bool = False) -> Path:
    """The project's FMU for an FMI version, built first if missing or older than its sources.

    Building prints one line to stderr ("building fmus/quattro_vs_fmi2.fmu
    (sources changed)") unless ``quiet``. Safe to call from several processes
    at once: builds are serialized and each re-checks after waiting.
    """
    path = fmu_path(fmi_version)
    if not SOURCE_DIR.is_dir():   # an installed copy without the C sources: use what is there
        if path.is_file():
            return path
        raise FMUError(f"{_shown(path)} is missing and there are no C sources at {SOURCE_DIR} to build it from")
    if stale_reason(fmi_version, path) is None:
        return path
    with _build_lock():
        reason = stale_reason(fmi_version, path)
        if reason is not None:
            if not quiet:
                print(f"building {_shown(path)} ({reason})", file=sys.stderr)
            build_fmu(fmi_version)
    return path


def build_fmus(versions=VERSIONS) -> list[Path]:
    """Build the project's FMUs unconditionally; returns their paths."""
    versions = [_check_version(v) for v in versions]
    with _build_lock():
        return [build_fmu(v) for v in versions]


def build_fmu(fmi_version: int, *, out: Path | None = None, work: Path | None = None) -> Path:
    """Build one FMU.

    Parameters
    ----------
    fmi_version : 2 or 3
    out : Path, optional
        The .fmu to write (default: :func:`fmu_path`).
    work : Path, optional
        Directory for the source-FMU tree, the cmake build and its log (default ``fmus/build``).

    Raises FMUError with one line (the first compiler or cmake error and where
    the full log is) when cmake or the compiler is missing or fails.
    """
    fmi_version = _check_version(fmi_version)
    out = Path(out) if out else fmu_path(fmi_version)
    work = Path(work) if work else BUILD_DIR
    tree, cmake_dir, log = work / f"fmi{fmi_version}", work / f"fmi{fmi_version}.cmake", work / f"fmi{fmi_version}.log"
    for d in (tree, cmake_dir):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    _assemble(fmi_version, tree)
    _compile(fmi_version, tree, cmake_dir, log, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(p for p in tree.rglob("*") if p.is_file()):
            zf.write(f, f.relative_to(tree).as_posix())
    os.replace(partial, out)
    return out


def _assemble(fmi_version: int, tree: Path) -> None:
    """The source-FMU layout: modelDescription.xml and sources/."""
    if not SOURCE_DIR.is_dir():
        raise FMUError(f"no C sources at {SOURCE_DIR}: build from a checkout of the project")
    files = source_files(fmi_version)
    sources = tree / "sources"
    sources.mkdir()
    wrappers = {f"fmi{v}.c" for v in VERSIONS}
    for f in sorted(SOURCE_DIR.glob("*.[ch]")):
        if f.name not in wrappers or f.name in files:   # the other version's wrapper stays out
            shutil.copy2(f, sources / f.name)
    missing = [name for name in files if not (sources / name).is_file()]
    if missing:
        raise FMUError(f"C source(s) {', '.join(missing)} missing from {_shown(SOURCE_DIR)}")
    (sources / description.HEADER_NAME).write_text(description.c_header())
    (tree / "modelDescription.xml").write_text(description.model_description(fmi_version, files))
    if fmi_version == 3:
        (sources / "buildDescription.xml").write_text(description.build_description(files))


def tool_path() -> str:
    """PATH for the build: the cmake of the cmake package and this interpreter's bin dir first."""
    dirs = []
    with contextlib.suppress(ImportError, AttributeError):
        import cmake
        dirs.append(cmake.CMAKE_BIN_DIR)
    dirs.append(str(Path(sys.executable).parent))
    return os.pathsep.join(dirs + [os.environ.get("PATH", "")])


def _compile(fmi_version: int, tree: Path, cmake_dir: Path, log: Path, out: Path) -> None:
    path = tool_path()
    if shutil.which("cmake", path=path) is None:
        raise FMUError("cmake not found: install the project with pip (its dependencies include the cmake "
                       "package) or put cmake on the PATH")
    options = {
        "CMAKE_C_STANDARD": "99",
        # only the fmi* functions leave the library: the core's symbols of an FMI 2 and an
        # FMI 3 binary loaded in one process must not bind to each other
        "CMAKE_C_VISIBILITY_PRESET": "hidden",
    }
    if os.name != "nt":
        options["CMAKE_C_STANDARD_LIBRARIES"] = "-lm"   # cos, sin, sqrt, hypot
        # fmpy's CMakeLists declares a project without LANGUAGES, so CMake would look for a
        # C++ compiler too; the sources are C only, so mark C++ as present and unused (the
        # README promises a machine with a C compiler is enough)
        options["CMAKE_CXX_COMPILER_FORCED:BOOL"] = "TRUE"
        options["CMAKE_CXX_COMPILER:FILEPATH"] = shutil.which("cc") or shutil.which("gcc") or "cc"
    args = json.dumps({"tree": str(tree), "cmake_dir": str(cmake_dir), "cmake_options": options})
    env = {**os.environ, "PATH": path}
    result = subprocess.run([sys.executable, "-c", _BUILD_SCRIPT, args], capture_output=True, text=True, env=env)
    log.write_text(result.stdout + result.stderr)
    if result.returncode != 0:
        raise FMUError(f"building {_shown(out)} failed: {first_error(result.stdout + result.stderr)} "
                       f"(full log: {_shown(log)})")
    platform = fmpy.platform if fmi_version == 2 else fmpy.platform_tuple
    binary = tree / "binaries" / platform / (description.MODEL_IDENTIFIER + fmpy.sharedLibraryExtension)
    if not binary.is_file():
        raise FMUError(f"building {_shown(out)}: cmake succeeded but left no {binary.name} in "
                       f"binaries/{platform} (full log: {_shown(log)})")


def first_error(text: str, limit: int = 300) -> str:
    """The first compiler error line, else the first CMake error paragraph, as one line."""
    lines = text.splitlines()
    for line in lines:
        if re.search(r": (fatal )?error\b|\berror (C|LNK)\d+", line):
            return line.strip()[:limit]
    for i, line in enumerate(lines):
        if line.startswith("CMake Error"):
            parts = [line.strip()]
            for more in lines[i + 1:i + 12]:
                if more and not more[0].isspace():
                    break
                if more.strip():
                    parts.append(more.strip())
            # "CMake Error at <module path>:48 (message):" says where cmake noticed, not what is wrong
            return re.sub(r"^CMake Error at \S+ \(\w+\):", "CMake error:", " ".join(parts))[:limit]
    rest = [line.strip() for line in lines if line.strip()]
    return (rest[-1] if rest else "no output")[:limit]


@contextlib.contextmanager
def _build_lock():
    """Serialize builds across processes (Dask workers may all ask for the FMU at once)."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:   # Windows: no advisory locks here; concurrent first builds may race
        yield
        return
    with open(BUILD_DIR / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
