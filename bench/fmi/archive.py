"""FMU archives: bounded, contained extraction, the model description and output dependencies.

Usage::

    archive = open_fmu("fmus/lag.fmu")         # extracted into a scratch folder
    archive.fmi_version, archive.md.modelName    # 2 or 3, fmpy's ModelDescription
    archive.depends["y"]                         # input names y depends on (None: all)
    archive.close()                              # or let it be garbage-collected

Every FMU is untrusted input.  Extraction refuses, before writing anything, an archive with
more entries or more uncompressed bytes than :class:`Limits` allows (a zip bomb), and any entry
whose path leaves the extraction folder (zip-slip); it writes regular files only.

Decisions (ours):

- default limits 1 GiB uncompressed and 10 000 entries: far above any FMU we know (the largest
  vendor FMUs with resources are a few hundred MB), far below what fills a disk.  Raise them
  with ``BENCH_FMU_MAX_UNPACKED`` (bytes, or ``512MB``, ``4GiB``) and ``BENCH_FMU_MAX_FILES``;
- the limit is checked on the sizes the archive declares (zipfile never inflates an entry past
  its declared size) and again on the bytes actually written;
- duplicate entries (some exporters write ``modelDescription.xml`` twice) are tolerated: the
  last one wins, as :meth:`zipfile.ZipFile.read` does.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from fmpy import read_model_description

from bench.errors import ConfigError, FMUError
from bench.fmi.scratch import Scratch

_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


def parse_size(text: str, what: str) -> int:
    """``"512MB"``, ``"4GiB"``, ``"1000000"`` -> bytes.

    Raises
    ------
    ConfigError
        Not a positive size.
    """
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]i?b|b)?\s*", str(text), re.IGNORECASE)
    if not m or float(m.group(1)) <= 0:
        raise ConfigError(f"{what}: expected a size such as 1073741824, 512MB or 4GiB, got {text!r}")
    return int(float(m.group(1)) * _UNITS[(m.group(2) or "").lower()])


def format_size(n: int) -> str:
    """Bytes as ``"3.0 GiB"`` (binary prefixes)."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} B" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"  # pragma: no cover


@dataclass(frozen=True)
class Limits:
    """What one FMU may unpack to.

    Attributes
    ----------
    max_bytes : int
        Total uncompressed size of all entries [bytes].
    max_files : int
        Number of entries (files and folders).
    """

    max_bytes: int = 1 << 30
    max_files: int = 10_000

    @classmethod
    def from_env(cls, environ=None) -> "Limits":
        """Defaults, or ``BENCH_FMU_MAX_UNPACKED`` / ``BENCH_FMU_MAX_FILES`` when set."""
        env = os.environ if environ is None else environ
        size, files = env.get("BENCH_FMU_MAX_UNPACKED"), env.get("BENCH_FMU_MAX_FILES")
        max_bytes = parse_size(size, "BENCH_FMU_MAX_UNPACKED") if size else cls.max_bytes
        if files:
            if not files.strip().isdigit() or int(files) < 1:
                raise ConfigError(f"BENCH_FMU_MAX_FILES: expected a whole number >= 1, got {files!r}")
            max_files = int(files)
        else:
            max_files = cls.max_files
        return cls(max_bytes, max_files)


def safe_extract(path: str | os.PathLike, dest: str | os.PathLike, limits: Limits | None = None) -> None:
    """Extract the zip ``path`` into ``dest``, refusing bombs and entries that escape it.

    Parameters
    ----------
    limits : Limits, optional
        Default :meth:`Limits.from_env`.

    Raises
    ------
    FMUError
        Not a zip archive; more entries or bytes than ``limits``; an absolute or ``..`` path or
        a drive letter; a corrupt entry.
    """
    limits = limits or Limits.from_env()
    dest = Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise FMUError(f"{path}: not an FMU: cannot read it as a zip archive ({exc})") from None
    with zf:
        last: dict[str, zipfile.ZipInfo] = {}
        for info in zf.infolist():
            last[info.filename] = info
        if len(last) > limits.max_files:
            raise FMUError(f"{path}: refusing to extract: {len(last)} entries, more than the limit "
                           f"of {limits.max_files} (BENCH_FMU_MAX_FILES)")
        declared = sum(i.file_size for i in last.values())
        if declared > limits.max_bytes:
            raise FMUError(f"{path}: refusing to extract: it unpacks to {format_size(declared)}, more "
                           f"than the limit of {format_size(limits.max_bytes)} (BENCH_FMU_MAX_UNPACKED)")
        targets = {}
        for name in last:
            pure = PurePosixPath(name.replace("\\", "/"))
            target = (dest / pure).resolve()
            # absolute, "..", a Windows drive ("C:") or anything resolving outside dest
            if (pure.is_absolute() or ".." in pure.parts or (pure.parts and ":" in pure.parts[0])
                    or (target != dest and dest not in target.parents)):
                raise FMUError(f"{path}: refusing archive entry {name!r}: it escapes the extraction folder")
            targets[name] = target
        written = 0
        for name, info in last.items():
            target = targets[name]
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with zf.open(info) as src, open(target, "wb") as dst:
                    while chunk := src.read(1 << 20):
                        written += len(chunk)
                        if written > limits.max_bytes:
                            raise FMUError(f"{path}: refusing to extract: it unpacks to more than the "
                                           f"limit of {format_size(limits.max_bytes)} "
                                           "(BENCH_FMU_MAX_UNPACKED)")
                        dst.write(chunk)
            except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as exc:
                raise FMUError(f"{path}: corrupt archive entry {name!r} ({exc})") from None
            except OSError as exc:
                raise FMUError(f"{path}: cannot extract {name!r}: {exc.strerror or exc}") from None


@dataclass
class FMUArchive:
    """An extracted FMU and its model description.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    directory : Path
        Extraction folder (removed by :meth:`close` or when the object is collected).
    md : fmpy.model_description.ModelDescription
    fmi_version : int
        2 or 3.
    depends : dict
        Output name -> set of input names it depends on, or ``None`` for "every input".
    """

    path: Path
    directory: Path
    md: object
    fmi_version: int
    depends: dict = field(default_factory=dict)
    scratch: Scratch | None = field(default=None, repr=False)

    @property
    def variables(self) -> dict:
        """Variable name -> fmpy ``ScalarVariable`` (FMI 3 aliases included)."""
        return {v.name: v for v in self.md.modelVariables}

    def close(self) -> None:
        """Remove the extraction folder now (after every instance of it is freed)."""
        if self.scratch is not None:
            self.scratch.remove()

    def __enter__(self) -> "FMUArchive":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def extract(path: str | os.PathLike, *, limits: Limits | None = None) -> Scratch:
    """Extract the FMU ``path`` safely into a new scratch folder (see :func:`safe_extract`).

    Raises
    ------
    FMUError
        Missing file, not a zip, over the limits, an escaping entry, no ``modelDescription.xml``.
    """
    path = Path(path)
    if not path.is_file():
        raise FMUError(f"{path}: FMU file not found")
    scratch = Scratch.create()
    try:
        safe_extract(path, scratch.path, limits)
        if not (scratch.path / "modelDescription.xml").is_file():
            raise FMUError(f"{path}: not an FMU: the archive has no modelDescription.xml")
    except BaseException:
        scratch.remove()
        raise
    return scratch


def open_fmu(path: str | os.PathLike, *, limits: Limits | None = None) -> FMUArchive:
    """Extract ``path`` safely into a scratch folder and read its model description.

    Raises
    ------
    FMUError
        What :func:`extract` refuses, an unreadable description, or a version other than
        FMI 2.0 / 3.0.
    """
    path = Path(path)
    scratch = extract(path, limits=limits)
    try:
        return describe_archive(path, scratch)
    except BaseException:
        scratch.remove()
        raise


def describe_archive(path: Path, scratch: Scratch) -> FMUArchive:
    """The :class:`FMUArchive` of an FMU extracted into ``scratch``."""
    xml = scratch.path / "modelDescription.xml"
    try:
        root = ET.parse(xml).getroot()
    except ET.ParseError as exc:
        raise FMUError(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from None
    declared = root.get("fmiVersion")
    version = {"2.0": 2, "3.0": 3}.get(declared)
    if version is None:
        raise FMUError(f"{path}: FMI version {str(declared)[:20]!r} is not supported (expected 2.0 or 3.0)")
    try:
        md = read_model_description(str(xml), validate=False)
    except Exception as exc:  # fmpy raises plain Exceptions for malformed descriptions
        text = " ".join(str(exc).split())[:160]
        raise FMUError(f"{path}: unreadable modelDescription.xml: {text}") from None
    return FMUArchive(path, scratch.path, md, version, _dependencies(root, md, version), scratch)


def _dependencies(root: ET.Element, md, version: int) -> dict:
    """Output name -> input names it depends on (None: all), from ``<ModelStructure>``.

    Read from the XML because fmpy reports an absent ``dependencies`` attribute (depends on
    everything) and an empty one (depends on nothing) the same way.
    """
    ms = root.find("ModelStructure")
    variables = md.modelVariables
    # FMI 3 aliases (fmpy appends them with .alias set) share the value reference of their base
    by_vr = {v.valueReference: v for v in variables if getattr(v, "alias", None) is None}
    out: dict[str, set | None] = {}
    if ms is None:
        return out
    if version == 2:  # FMI 2 addresses variables by their 1-based index, FMI 3 by value reference
        elements, key = ms.findall("Outputs/Unknown"), "index"
        def resolve(token):
            return variables[int(token) - 1]
    else:
        elements, key = ms.findall("Output"), "valueReference"
        def resolve(token):
            return by_vr[int(token)]
    for e in elements:
        try:
            var = resolve(e.get(key))
            deps = e.get("dependencies")
            out[var.name] = None if deps is None else {resolve(t).name for t in deps.split()}
        except (KeyError, IndexError, ValueError, TypeError):
            continue  # a malformed entry: that output is treated as depending on everything
    for v in variables:
        base = getattr(v, "alias", None)
        if base is not None and base.name in out:
            out[v.name] = out[base.name]
    return out


def unit_of(var) -> str:
    """The variable's unit, or its declared type's, or ``"1"``."""
    unit = getattr(var, "unit", None) or (var.declaredType.unit if getattr(var, "declaredType", None)
                                          and getattr(var.declaredType, "unit", None) else None)
    return unit or "1"


def describe_fmu(archive: FMUArchive) -> dict:
    """FMI version, capabilities and variables of ``archive`` as a plain dict (``bench fmu info``)."""
    md = archive.md
    cs, me = md.coSimulation, md.modelExchange
    caps = {}
    for kind, itf in (("co_simulation", cs), ("model_exchange", me)):
        if itf is not None:
            caps[kind] = {"model_identifier": itf.modelIdentifier,
                          "can_get_and_set_fmu_state": bool(itf.canGetAndSetFMUstate),
                          "can_serialize_fmu_state": bool(itf.canSerializeFMUstate),
                          "provides_directional_derivative": bool(
                              getattr(itf, "providesDirectionalDerivative", False))}
            if kind == "co_simulation":
                caps[kind]["can_handle_variable_communication_step_size"] = bool(
                    cs.canHandleVariableCommunicationStepSize)
                if archive.fmi_version == 3:
                    caps[kind]["has_event_mode"] = bool(cs.hasEventMode)
    de = md.defaultExperiment
    return {
        "file": str(archive.path),
        "fmi_version": md.fmiVersion,
        "model_name": md.modelName,
        "guid": md.guid,
        "description": md.description,
        "generation_tool": md.generationTool,
        "default_experiment": None if de is None else {
            "start_time": _num(de.startTime), "stop_time": _num(de.stopTime),
            "step_size": _num(de.stepSize), "tolerance": _num(de.tolerance)},
        "interfaces": caps,
        "variables": [{"name": v.name, "value_reference": v.valueReference, "type": v.type,
                       "causality": v.causality, "variability": v.variability,
                       "initial": v.initial, "start": v.start, "unit": unit_of(v),
                       "shape": list(v.shape) if v.shape else None,
                       "description": v.description,
                       **({"depends_on": (sorted(archive.depends[v.name])
                                          if archive.depends.get(v.name) is not None else "all")}
                          if v.causality == "output" and v.name in archive.depends else {})}
                      for v in md.modelVariables],
    }


def _num(x):
    return None if x is None else float(x)

