"""Model description checks (``bench fmu validate``): what is wrong with an FMU, in plain words.

Usage::

    problems = validate_fmu("fmus/lag.fmu")   # [] when the FMU is fine

Two sets of checks, one list of problems (one line each, saying where and what):

- fmpy's (``read_model_description(..., validate=True, validate_variable_names=True,
  validate_model_structure=True)``): the XML schema of the FMI version, unique and well-formed
  variable names, causality/variability combinations, required start values, units, the
  completeness of ``<ModelStructure>``;
- the bench's: a Co-Simulation interface, a binary for this platform, every start value
  readable as its type, and, read from the XML itself (so they are reported when fmpy cannot read
  the description), a sane default experiment (finite times, step > 0, stop after start) and
  every ``<ModelStructure>`` reference naming a variable (the bench's FMU block would otherwise
  treat a broken output as depending on every input).

An archive that cannot be opened at all (not a zip, a bomb, an escaping entry, no or broken
``modelDescription.xml``) is an error (:class:`~bench.errors.FMUError`), not a problem list.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import fmpy
from fmpy import read_model_description
from fmpy.model_description import ValidationError

from bench.errors import ConfigError, FMUError
from bench.fmi.archive import describe_archive, extract
from bench.fmi.instance import convert


def validate_fmu(path) -> list[str]:
    """Problems of the FMU at ``path`` (empty: valid).

    Raises
    ------
    FMUError
        The archive cannot be opened or its description cannot be read at all.
    """
    scratch = extract(path)
    try:
        problems, crashed = _fmpy_problems(scratch.path)
        try:
            root = ET.parse(scratch.path / "modelDescription.xml").getroot()
        except ET.ParseError as exc:
            return problems or [f"modelDescription.xml is not well-formed XML: {exc}"]
        ours = _xml_problems(root)
        try:
            ours += _bench_problems(describe_archive(Path(path), scratch))
        except FMUError as exc:  # fmpy cannot read it: its checks or ours say why
            if not (problems or ours):
                return [crashed or str(exc).split(": ", 1)[-1]]
        # fmpy's checks can stop on what they did not expect (an IndexError on a broken
        # reference): ours then say it in plain words
        return problems + ours if ours or not crashed else problems + [crashed]
    finally:
        scratch.remove()


def _fmpy_problems(directory: Path) -> tuple[list[str], str | None]:
    """fmpy's problems, and the message of an exception its checks stopped on (or None)."""
    try:
        read_model_description(str(directory), validate=True, validate_variable_names=True,
                               validate_model_structure=True)
    except ValidationError as exc:
        return [" ".join(str(p).split()) for p in exc.problems], None
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions for what it rejects
        return [], f"the description could not be checked: {' '.join(str(exc).split())[:200]}"
    return [], None


def _bench_problems(archive) -> list[str]:
    md, out = archive.md, []
    cs = md.coSimulation
    if cs is None:
        out.append("no Co-Simulation interface (<CoSimulation>): the bench runs Co-Simulation FMUs")
    else:
        platform = fmpy.platform if archive.fmi_version == 2 else fmpy.platform_tuple
        lib = Path("binaries") / platform / (cs.modelIdentifier + fmpy.sharedLibraryExtension)
        if not (archive.directory / lib).is_file():
            have = sorted(p.name for p in (archive.directory / "binaries").glob("*") if p.is_dir())
            out.append(f"no binary for this platform: {lib.as_posix()} is missing"
                       f"{' (binaries for ' + ', '.join(have) + ')' if have else ' (no binaries)'}")
    for v in md.modelVariables:
        if v.start is None or getattr(v, "alias", None) is not None or v.type == "Clock":
            continue
        try:
            convert(v, v.start, "start value")
        except ConfigError as exc:
            out.append(f"variable {v.name!r}: {exc}")
    return out


def _xml_problems(root: ET.Element) -> list[str]:
    """The default experiment and ``<ModelStructure>`` references, read from the XML itself (so
    they are reported even when fmpy cannot read the description)."""
    out = []
    de = root.find("DefaultExperiment")
    if de is not None:
        values = {}
        for key in ("startTime", "stopTime", "stepSize", "tolerance"):
            raw = de.get(key)
            if raw is None:
                continue
            try:
                values[key] = float(raw)
            except ValueError:
                out.append(f"DefaultExperiment {key}={raw[:40]!r} is not a number")
                continue
            if not math.isfinite(values[key]):
                out.append(f"DefaultExperiment {key}={raw!r} is not finite")
        if values.get("stepSize", 1.0) <= 0:
            out.append(f"DefaultExperiment stepSize={de.get('stepSize')} must be > 0")
        if values.get("stopTime", math.inf) < values.get("startTime", 0.0):
            out.append(f"DefaultExperiment stopTime={de.get('stopTime')} is before startTime="
                       f"{de.get('startTime', '0')}")
    ms, mv = root.find("ModelStructure"), root.find("ModelVariables")
    if ms is None or mv is None:
        return out
    if root.get("fmiVersion") == "2.0":
        n = len(mv.findall("ScalarVariable"))
        for e in ms.iter("Unknown"):
            for token in [e.get("index"), *(e.get("dependencies") or "").split()]:
                if token is None or not token.isdigit() or not 1 <= int(token) <= n:
                    out.append(f"ModelStructure: <Unknown index={e.get('index')!r}> refers to "
                               f"{str(token)[:20]!r}, not a variable index (1..{n})")
    else:
        vrs = {v.get("valueReference") for v in mv}
        for e in ms:
            for token in [e.get("valueReference"), *(e.get("dependencies") or "").split()]:
                if token not in vrs:
                    out.append(f"ModelStructure: <{e.tag} valueReference="
                               f"{e.get('valueReference')!r}> refers to {str(token)[:20]!r}, not a "
                               "value reference of a variable")
    return out
