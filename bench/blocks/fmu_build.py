"""Build the bench's C FMUs (``fmus/<name>/``) into FMI 2.0 / FMI 3.0 Co-Simulation archives.

Usage::

    build_fmu("fmus/quadrotor", fmi_version=3)          # -> fmus/quadrotor.fmi3.fmu
    ensure_fmu("bench:quadrotor.fmu")                   # the shipped model, built on first use

Convention (see ``fmus/README.md``):

- ``fmus/<name>/`` holds the model's C sources (``*.c``, implementing ``fmus/common/model.h``),
  ``modelDescription.xml`` (FMI 2.0) and ``modelDescription3.xml`` (FMI 3.0), and optionally a
  ``resources/`` folder copied into the archive.
- ``fmus/common/`` is the shared framework (``core.c``, ``fmi2.c``, ``fmi3.c``); one model source
  builds for both versions with ``-DFMI_VERSION=2|3``.
- Output: ``fmus/<name>.fmu`` (FMI 2) and ``fmus/<name>.fmi3.fmu`` (FMI 3) next to the folder.

The FMI headers come from the fmpy wheel (``fmpy/c-code/``), so no download is needed.  The GUID
(FMI 2) / instantiationToken (FMI 3) is read from the model description and passed to the
compiler, so it is written in one place only.  Archives are written to a temporary file and
renamed, so parallel builds (test workers, Dask) never see a half-written FMU.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from bench.errors import FMUError
from bench.resources import cache_dir, shipped

#: the shared framework, next to the model folders
COMMON_DIR = shipped("fmus/common")

#: prefix of a model bench ships (``bench:quadrotor.fmu``), see :func:`shipped_fmu`
SHIPPED_PREFIX = "bench:"

#: compiler flags; -fvisibility=hidden keeps the model's helpers private (the FMI headers mark
#: the API functions visible)
CFLAGS = ["-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden"]


class FMUBuildWarning(UserWarning):
    """The C compiler printed warnings while building an FMU."""


def fmi_headers_dir() -> Path:
    """Folder with the FMI 2/3 headers shipped in the fmpy wheel."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi3Functions.h").is_file():
        raise FMUError(f"FMI headers not found in the fmpy installation ({path}); reinstall fmpy")
    return path


def _platform_dir(fmi_version: int) -> str:
    """``binaries/<platform>`` folder name for this machine."""
    system = platform.system()
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if fmi_version == 2:
        if system == "Linux" and arch == "x86_64":
            return "linux64"
        if system == "Darwin":
            return "darwin64"
        if system == "Windows":
            return "win64"
        return f"{arch}-{system.lower()}"
    return {"Linux": f"{arch}-linux", "Darwin": f"{arch}-darwin",
            "Windows": f"{arch}-windows"}.get(system, f"{arch}-{system.lower()}")


def _shared_suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def description_file(src_dir: Path, fmi_version: int) -> Path:
    """The model description of ``src_dir`` for ``fmi_version`` (2 or 3)."""
    return Path(src_dir) / ("modelDescription.xml" if fmi_version == 2 else "modelDescription3.xml")


def _identity(xml_path: Path, fmi_version: int) -> tuple[str, str]:
    """(modelIdentifier, GUID/instantiationToken) from a model description."""
    try:
        root = ET.parse(xml_path).getroot()
    except ET.ParseError as exc:
        raise FMUError(f"{xml_path}: not well-formed XML: {exc}") from None
    want = "2.0" if fmi_version == 2 else "3.0"
    if root.get("fmiVersion") != want:
        raise FMUError(f"{xml_path}: fmiVersion is {root.get('fmiVersion')!r}, expected {want!r}")
    cs = root.find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise FMUError(f"{xml_path}: no <CoSimulation modelIdentifier=...> element "
                       "(the framework builds Co-Simulation FMUs)")
    token = root.get("guid" if fmi_version == 2 else "instantiationToken")
    if not token:
        raise FMUError(f"{xml_path}: missing {'guid' if fmi_version == 2 else 'instantiationToken'}")
    if '"' in token or "\\" in token:
        raise FMUError(f"{xml_path}: the GUID/token must not contain quotes or backslashes")
    return cs.get("modelIdentifier"), token


def default_output(src_dir: Path, fmi_version: int) -> Path:
    """``fmus/<name>.fmu`` (FMI 2) or ``fmus/<name>.fmi3.fmu`` (FMI 3) beside ``src_dir``."""
    src_dir = Path(src_dir).resolve()
    suffix = ".fmu" if fmi_version == 2 else ".fmi3.fmu"
    return src_dir.parent / f"{src_dir.name}{suffix}"


def source_files(src_dir: Path) -> list[Path]:
    """Every file the FMU built from ``src_dir`` depends on (model folder and framework)."""
    files = [p for p in Path(src_dir).rglob("*") if p.is_file() and "build" not in p.parts]
    files += [p for p in COMMON_DIR.glob("*") if p.is_file()]
    return files


def build_fmu(src_dir: str | os.PathLike, *, fmi_version: int = 2, out: str | os.PathLike | None = None,
              werror: bool = False, cc: str | None = None) -> Path:
    """Compile the model in ``src_dir`` into a Co-Simulation FMU.

    Parameters
    ----------
    src_dir : path
        Model folder with ``*.c`` sources and ``modelDescription.xml`` / ``modelDescription3.xml``.
    fmi_version : {2, 3}
        FMI version to build.
    out : path, optional
        Output ``.fmu``; default ``fmus/<name>.fmu`` (FMI 2) or ``fmus/<name>.fmi3.fmu`` (FMI 3).
    werror : bool
        Treat compiler warnings as errors (the bench's own FMUs build with zero warnings).
    cc : str, optional
        C compiler (default ``$CC`` or ``gcc``).

    Returns
    -------
    Path
        The written archive.

    Raises
    ------
    FMUError
        Missing sources or description, or a compiler error (its first lines are quoted).
    """
    src_dir = Path(src_dir).resolve()
    if fmi_version not in (2, 3):
        raise FMUError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if not src_dir.is_dir():
        raise FMUError(f"{src_dir}: model source folder not found")
    xml_path = description_file(src_dir, fmi_version)
    if not xml_path.is_file():
        raise FMUError(f"{src_dir}: missing {xml_path.name} (needed for FMI {fmi_version})")
    sources = sorted(src_dir.glob("*.c"))
    if not sources:
        raise FMUError(f"{src_dir}: no *.c model sources")
    identifier, token = _identity(xml_path, fmi_version)
    out = Path(out) if out is not None else default_output(src_dir, fmi_version)
    cc = cc or os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise FMUError(f"C compiler {cc!r} not found on PATH (set CC or install gcc)")

    # here, not at the top: importing bench.fmi imports fmpy, which shared_library()'s users
    # (the friction kernel of a diagnosis) do not need
    from bench.fmi.scratch import Scratch

    scratch = Scratch.create(prefix="bench-fmu-build-")  # reaped by the next run if we are killed
    try:
        tmp = scratch.path / "fmu"  # the archive's content (the scratch also holds its lock file)
        bin_dir = tmp / "binaries" / _platform_dir(fmi_version)
        bin_dir.mkdir(parents=True)
        lib = bin_dir / (identifier + _shared_suffix())
        cmd = [cc, *CFLAGS, *(["-Werror"] if werror else []),
               f"-DFMI_VERSION={fmi_version}", f'-DMODEL_TOKEN="{token}"',
               f"-I{COMMON_DIR}", f"-I{src_dir}", f"-I{fmi_headers_dir()}",
               "-o", str(lib),
               *(str(COMMON_DIR / f) for f in ("core.c", "fmi2.c", "fmi3.c")),
               *map(str, sources), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            first = "\n".join(proc.stderr.strip().splitlines()[:8])
            raise FMUError(f"{src_dir}: compiling FMI {fmi_version} FMU failed:\n{first}")
        if proc.stderr.strip():
            warnings.warn(f"{src_dir}: compiler warnings:\n{proc.stderr.strip()}", FMUBuildWarning,
                          stacklevel=2)
        shutil.copyfile(xml_path, tmp / "modelDescription.xml")
        if (src_dir / "resources").is_dir():
            shutil.copytree(src_dir / "resources", tmp / "resources")
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, part = tempfile.mkstemp(prefix=out.name + ".", suffix=".part", dir=out.parent)
        os.close(fd)
        try:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
                for path in sorted(tmp.rglob("*")):
                    if path.is_file():
                        zf.write(path, path.relative_to(tmp).as_posix())
            os.replace(part, out)  # atomic: readers see the old or the new archive, never half
        except BaseException:
            Path(part).unlink(missing_ok=True)
            raise
    finally:
        scratch.remove()
    return out


def ensure_fmu(fmu_path: str | os.PathLike, *, fmi_version: int | None = None) -> Path:
    """Return ``fmu_path``, building it first when missing or older than any source file.

    ``bench:<name>.fmu`` (or ``bench:<name>.fmi3.fmu``) names a model bench ships (e.g.
    ``bench:quadrotor.fmu``); it is built from the shipped sources into the user cache, once per
    version of those sources (:func:`shipped_fmu`).

    The source folder and version follow from the name: ``fmus/quadrotor.fmu`` is built from
    ``fmus/quadrotor/`` for FMI 2, ``fmus/quadrotor.fmi3.fmu`` for FMI 3.  An existing FMU without
    a source folder (a third-party FMU) is returned as is.

    Raises
    ------
    FMUError
        The FMU is missing and there is no source folder to build it from.
    """
    if str(fmu_path).startswith(SHIPPED_PREFIX):
        return shipped_fmu(str(fmu_path)[len(SHIPPED_PREFIX):])
    fmu_path = Path(fmu_path)
    name = fmu_path.name
    if name.endswith(".fmi3.fmu"):
        stem, version = name[: -len(".fmi3.fmu")], 3
    elif name.endswith(".fmu"):
        stem, version = name[: -len(".fmu")], 2
    else:
        raise FMUError(f"{fmu_path}: expected a .fmu file name")
    version = fmi_version or version
    src_dir = fmu_path.parent / stem
    has_source = src_dir.is_dir() and description_file(src_dir, version).is_file()
    if not has_source:
        if fmu_path.is_file():
            return fmu_path
        raise FMUError(f"{fmu_path}: FMU not found and no source folder {src_dir}/ to build it from")
    if fmu_path.is_file():
        built = fmu_path.stat().st_mtime
        if all(p.stat().st_mtime <= built for p in source_files(src_dir)):
            return fmu_path
    return build_fmu(src_dir, fmi_version=version, out=fmu_path)


def shipped_fmu(name: str) -> Path:
    """The shipped model ``name`` (``quadrotor.fmu`` or ``quadrotor.fmi3.fmu``), built on first use.

    Built into ``<cache>/fmus/<digest>/`` where the digest covers every source file, so an upgraded
    bench (or an edited checkout) builds anew and a stale archive is never used.
    """
    stem = name.removesuffix(".fmu").removesuffix(".fmi3")
    version = 3 if name.endswith(".fmi3.fmu") else 2
    src_dir = shipped("fmus/common").parent / stem
    if not name.endswith(".fmu") or "/" in stem or not description_file(src_dir, version).is_file():
        raise FMUError(f"{SHIPPED_PREFIX}{name}: no such shipped model (bench ships "
                       f"{SHIPPED_PREFIX}quadrotor.fmu and {SHIPPED_PREFIX}quadrotor.fmi3.fmu)")
    digest = hashlib.sha1()
    for p in sorted(source_files(src_dir)):
        digest.update(p.name.encode() + b"\0" + p.read_bytes())
    out = cache_dir("fmus", digest.hexdigest()[:16]) / name
    return out if out.is_file() else build_fmu(src_dir, fmi_version=version, out=out)


_library_cache: dict[tuple[str, str], Path | None] = {}


def shared_library(src: Path, flags: tuple[str, ...] = ()) -> Path | None:
    """Compile the C source ``src`` into a shared library once per source version.

    Built into the user cache (``<cache>/native/<stem>-<digest>.so``) and reused; ``None`` without
    a C compiler or when the build fails, so callers keep a pure-Python path.  ``flags`` (include
    folders, defines) are part of the version.
    """
    if not src.is_file():
        return None
    digest = hashlib.sha1(src.read_bytes() + "\0".join(flags).encode()).hexdigest()[:12]
    key = (str(src), digest)
    if key not in _library_cache:
        target = cache_dir("native") / f"{src.stem}-{digest}{_shared_suffix()}"
        _library_cache[key] = _compile(src, target, flags)
    return _library_cache[key]


def _compile(src: Path, target: Path, flags: tuple[str, ...]) -> Path | None:
    if target.is_file():
        return target
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        return None
    fd, part = tempfile.mkstemp(prefix=target.name + ".", suffix=".part", dir=target.parent)
    os.close(fd)
    proc = subprocess.run([cc, *CFLAGS, "-fvisibility=default", *flags, "-o", part, str(src)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        Path(part).unlink(missing_ok=True)
        return None
    os.replace(part, target)  # atomic, as for FMUs: parallel workers may race here
    return target


def stepper_library() -> Path | None:
    """The compiled importer-side accelerator ``fmus/common/stepper.c`` (``None`` if unavailable).

    Built once per source version into the user cache (see :func:`shared_library`); without a C
    compiler the FMU block uses plain ctypes calls.
    """
    return shared_library(COMMON_DIR / "stepper.c")


def csv_rows_library() -> Path | None:
    """The compiled CSV row writer ``bench/blocks/csv_rows.c`` (``None`` without a compiler or
    without the interpreter's C headers); built against the running Python, into the user cache."""
    import sysconfig

    include = sysconfig.get_paths().get("include")
    if not include or not (Path(include) / "Python.h").is_file():
        return None
    here = Path(__file__).resolve().parent
    return shared_library(here / "csv_rows.c", (f"-I{include}",))
