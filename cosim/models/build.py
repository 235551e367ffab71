"""Build the project's FMUs (fmpy + cmake + a C compiler), each from one C source for FMI 2.0 and 3.0.

For a model (cosim.models.MODELS) and an FMI version the build

1. assembles a source FMU in ``fmus/build/<identifier>/fmi<v>/``: ``modelDescription.xml``,
   ``sources/`` (fmucore/, the model's C files, the generated ``<identifier>_variables.h``,
   for FMI 3 ``buildDescription.xml``, and what the model adds, such as MuJoCo's headers)
   and ``resources/`` (what the model adds, such as the plant's MJCF), all rendered from
   the model's variable table (cosim.models.variables);
2. compiles the platform binary into ``binaries/<platform>/`` with
   :func:`fmpy.build.build_platform_binary` (cmake, output in ``fmi<v>.log``), and copies
   in the shared libraries the binary needs (the plant's libmujoco, found relative to the
   binary);
3. zips the tree to ``fmus/<identifier>_fmi<v>.fmu`` (written aside, then renamed, so that
   a reader never sees half an archive).

The build needs only what ``pip install -e .`` installs plus a C compiler:
cmake comes from the ``cmake`` PyPI package, whose directory is put first on
the PATH of the build, so an unactivated virtual environment works too.
An FMU is rebuilt when it is missing or older than any of its inputs
(:func:`stale_reason`).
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
from cosim.models import variables as V

ROOT = Path(__file__).resolve().parents[2]
CORE_DIR = ROOT / "fmucore"
FMU_DIR = ROOT / "fmus"
BUILD_DIR = FMU_DIR / "build"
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


def check_version(fmi_version) -> int:
    if isinstance(fmi_version, bool) or fmi_version not in VERSIONS:
        raise InputError(f"FMI version must be 2 or 3, got {fmi_version!r}")
    return int(fmi_version)


def fmu_path(model, fmi_version: int) -> Path:
    """Where the project's FMU of a model (a cosim.models.Model) lives, built or not."""
    return FMU_DIR / f"{model.spec.identifier}_fmi{check_version(fmi_version)}.fmu"


def _shown(path: Path) -> str:
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def build_inputs(model) -> list[Path]:
    """Every file whose change makes a model's built FMUs stale: the C sources (the core's and the
    model's), the Python modules its table and resources come from, and what the model adds."""
    c_files = sorted(CORE_DIR.glob("*.[ch]")) + sorted((ROOT / model.spec.source_dir).glob("*.[ch]"))
    from cosim.master import types as T       # the type codes and names the variable tables take
    modules = [Path(V.__file__), Path(T.__file__), Path(__file__)]
    modules += [Path(sys.modules[name].__file__) for name in model.modules if name in sys.modules]
    return c_files + modules + list(model.extra_inputs())


def stale_reason(model, fmi_version: int, fmu: Path | None = None) -> str | None:
    """Why an FMU needs building ("missing", "sources changed"), or None if it is up to date."""
    fmu = fmu or fmu_path(model, fmi_version)
    if not fmu.is_file():
        return "missing"
    built = fmu.stat().st_mtime
    if any(p.stat().st_mtime > built for p in build_inputs(model) if p.exists()):
        return "sources changed"
    return None


def ensure(model, fmi_version: int, *, quiet: bool = False) -> Path:
    """The FMU of ``model`` for an FMI version, built first if missing or older than its inputs.

    Building prints one line to stderr ("building fmus/quattro_vs_fmi2.fmu
    (sources changed)") unless ``quiet``. Safe to call from several processes
    at once: builds are serialized and each re-checks after waiting.
    """
    path = fmu_path(model, fmi_version)
    if not (ROOT / model.spec.source_dir).is_dir():   # an installed copy without the C sources
        if path.is_file():
            return path
        raise FMUError(f"{_shown(path)} is missing and there are no C sources at {model.spec.source_dir} "
                       "to build it from")
    if stale_reason(model, fmi_version, path) is None:
        return path
    with _build_lock():
        reason = stale_reason(model, fmi_version, path)
        if reason is not None:
            if not quiet:
                print(f"building {_shown(path)} ({reason})", file=sys.stderr)
            build(model, fmi_version)
    return path


def build(model, fmi_version: int, *, out: Path | None = None, work: Path | None = None) -> Path:
    """Build one FMU of a model.

    Parameters
    ----------
    model : cosim.models.Model
    fmi_version : 2 or 3
    out : Path, optional
        The .fmu to write (default: :func:`fmu_path`).
    work : Path, optional
        Directory for the source-FMU tree, the cmake build and its log
        (default ``fmus/build/<identifier>``).

    Raises FMUError with one line (the first compiler or cmake error and where
    the full log is) when cmake or the compiler is missing or fails.
    """
    fmi_version = check_version(fmi_version)
    spec = model.spec
    out = Path(out) if out else fmu_path(model, fmi_version)
    work = Path(work) if work else BUILD_DIR / spec.identifier
    tree, cmake_dir = work / f"fmi{fmi_version}", work / f"fmi{fmi_version}.cmake"
    log = work / f"fmi{fmi_version}.log"
    for d in (tree, cmake_dir):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    _assemble(model, fmi_version, tree)
    _compile(model, fmi_version, tree, cmake_dir, log, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(p for p in tree.rglob("*") if p.is_file()):
            zf.write(f, f.relative_to(tree).as_posix())
    os.replace(partial, out)
    return out


def _assemble(model, fmi_version: int, tree: Path) -> None:
    """The source-FMU layout: modelDescription.xml, sources/ and resources/."""
    spec = model.spec
    source_dir = ROOT / spec.source_dir
    if not source_dir.is_dir() or not CORE_DIR.is_dir():
        raise FMUError(f"no C sources at {source_dir} or {CORE_DIR}: build from a checkout of the project")
    sources = tree / "sources"
    sources.mkdir()
    wrappers = {f"fmi{v}.c" for v in VERSIONS}
    for f in sorted(CORE_DIR.glob("*.[ch]")):
        if f.name not in wrappers or f.name == f"fmi{fmi_version}.c":   # the other version's wrapper stays out
            shutil.copy2(f, sources / f.name)
    for f in sorted(source_dir.glob("*.[ch]")):
        shutil.copy2(f, sources / f.name)
    files = V.source_files(spec, fmi_version)
    missing = [name for name in files if not (sources / name).is_file()]
    if missing:
        raise FMUError(f"C source(s) {', '.join(missing)} missing from {_shown(source_dir)} or fmucore/")
    (sources / spec.header_name).write_text(V.c_header(spec, fmi_version))
    for rel, data in model.extra_sources().items():
        target = sources / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    (tree / "modelDescription.xml").write_text(V.model_description(spec, fmi_version))
    if fmi_version == 3:
        (sources / "buildDescription.xml").write_text(V.build_description(spec))
    resources = model.resources()
    if resources:
        (tree / "resources").mkdir()
        for rel, data in resources.items():
            target = tree / "resources" / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)


def tool_path() -> str:
    """PATH for the build: the cmake of the cmake package and this interpreter's bin dir first."""
    dirs = []
    with contextlib.suppress(ImportError, AttributeError):
        import cmake
        dirs.append(cmake.CMAKE_BIN_DIR)
    dirs.append(str(Path(sys.executable).parent))
    return os.pathsep.join(dirs + [os.environ.get("PATH", "")])


def platform_dir(fmi_version: int) -> str:
    """The binaries/ folder of this machine for an FMI version."""
    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def _compile(model, fmi_version: int, tree: Path, cmake_dir: Path, log: Path, out: Path) -> None:
    path = tool_path()
    if shutil.which("cmake", path=path) is None:
        raise FMUError("cmake not found: install the project with pip (its dependencies include the cmake "
                       "package) or put cmake on the PATH")
    options = {
        "CMAKE_C_STANDARD": model.spec.c_standard[1:],
        # only the fmi* functions leave the library: the core's symbols of two FMUs loaded in one
        # process (an FMI 2 and an FMI 3 build, or two models) must not bind to each other
        "CMAKE_C_VISIBILITY_PRESET": "hidden",
    }
    libraries = ["-lm"]
    if os.name != "nt":
        # fmpy's CMakeLists declares a project without LANGUAGES, so CMake would look for a
        # C++ compiler too; the sources are C only, so mark C++ as present and unused (the
        # README promises a machine with a C compiler is enough)
        options["CMAKE_CXX_COMPILER_FORCED:BOOL"] = "TRUE"
        options["CMAKE_CXX_COMPILER:FILEPATH"] = shutil.which("cc") or shutil.which("gcc") or "cc"
    extra = model.cmake_options()
    libraries = extra.pop("libraries", []) + libraries
    if os.name != "nt":
        options["CMAKE_C_STANDARD_LIBRARIES"] = " ".join(libraries)
    options.update(extra)
    args = json.dumps({"tree": str(tree), "cmake_dir": str(cmake_dir), "cmake_options": options})
    env = {**os.environ, "PATH": path}
    result = subprocess.run([sys.executable, "-c", _BUILD_SCRIPT, args], capture_output=True, text=True, env=env)
    log.write_text(result.stdout + result.stderr)
    if result.returncode != 0:
        raise FMUError(f"building {_shown(out)} failed: {first_error(result.stdout + result.stderr)} "
                       f"(full log: {_shown(log)})")
    bindir = tree / "binaries" / platform_dir(fmi_version)
    binary = bindir / (model.spec.identifier + fmpy.sharedLibraryExtension)
    if not binary.is_file():
        raise FMUError(f"building {_shown(out)}: cmake succeeded but left no {binary.name} in "
                       f"binaries/{platform_dir(fmi_version)} (full log: {_shown(log)})")
    for lib in model.binaries():
        shutil.copy2(lib, bindir / lib.name)


def cmake_project(source_dir: Path, target: Path, product: str, what: str, error: type[Exception],
                  defines: tuple[str, ...] = ()) -> Path:
    """Configure and build the CMake project ``source_dir`` (Release) and move its file whose name
    contains ``product`` to ``target``.

    The build runs in a temporary folder beside ``target``, and the move is atomic, because another
    process (a Dask worker) may be building the same file. ``defines`` are extra ``-D`` options.
    Raises ``error`` with one line naming ``what`` when cmake is missing, a step fails (the first
    compiler or CMake error) or nothing was built.
    """
    import tempfile
    path = tool_path()
    cmake = shutil.which("cmake", path=path)
    if cmake is None:
        raise error("cmake not found (the project's dependencies include the cmake package)")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as work:
        env = {**os.environ, "PATH": path}
        for cmd in ([cmake, "-S", str(source_dir), "-B", work, "-DCMAKE_BUILD_TYPE=Release", *defines],
                    [cmake, "--build", work, "--config", "Release"]):
            r = subprocess.run(cmd, capture_output=True, text=True, env=env)
            if r.returncode != 0:
                raise error(f"building {what} failed: {first_error(r.stdout + r.stderr)}")
        built = [p for p in Path(work).rglob(f"*{product}*")
                 if p.is_file() and p.suffix in ("", ".so", ".dylib", ".dll", ".exe")]
        if not built:
            raise error(f"building {what} left no {product}")
        os.replace(built[0], target)
    return target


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
