"""SSP files (System Structure and Parameterization) as bench systems: ``bench sim system.ssp``.

Usage::

    system = load_ssp("chain.ssp")          # System of FMUBlocks, connected and parameterised
    Master(system).run(system.metadata["stop_time_s"])

An ``.ssp`` is a zip with ``SystemStructure.ssd`` and the FMUs it names (systems built in
OMSimulator, FMI Composer and other tools).  The SSD is read with FMPy's ``fmpy.ssp.ssd.read_ssd``
(schema-validated); each FMU component becomes an :class:`~bench.blocks.fmu.FMUBlock` named after
the component, its parameter bindings (inline ``ssv:ParameterSet`` or ``.ssv`` files in the
archive, on the component or on the system as ``component.variable``) become the block's start
values, and each connection between two components a connection of the system.  The step is the
SSD's ``FixedStepMaster stepSize`` (or ``--step-size``), the run length its
``DefaultExperiment stopTime`` (or ``--stop-time``).

Decisions (ours):

- the archive is untrusted: it is extracted with the FMU limits and the zip-slip guard, a
  component's ``source`` must stay inside it, and an SSD with a DOCTYPE (entities) is refused;
- connections to the system's own connectors are the system's inputs and outputs: there is
  nothing to drive them in ``bench sim``, so they are not wired (a component input keeps its
  start value); a connection with a transformation, a parameter mapping (``.ssm``), a nested
  system or a component that is not an FMU is refused with a message naming it.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from fmpy.ssp.ssd import read_ssd

from bench.blocks.fmu import FMUBlock
from bench.cosim.system import System
from bench.errors import BenchError, ConfigError
from bench.fmi.archive import safe_extract
from bench.fmi.scratch import Scratch

SSD = "SystemStructure.ssd"
_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
_FMU_TYPES = {None, "application/x-fmu-sharedlibrary"}


def load_ssp(path: str | os.PathLike, *, step_s: float | None = None) -> System:
    """Build the system of the SSP file ``path``.

    Parameters
    ----------
    step_s : float, optional
        Communication step [s]; default the SSD's ``FixedStepMaster stepSize``.

    Returns
    -------
    System
        ``metadata`` holds ``stop_time_s`` (the SSD's default experiment, or None), ``source``
        and ``description``.

    Raises
    ------
    ConfigError
        Not an SSP, an invalid SSD, a part of SSP the bench does not run (module doc), no step.
    FMUError
        A component's FMU cannot be opened.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: SSP file not found")
    scratch = Scratch.create(prefix="bench-fmu-ssp-")
    try:
        safe_extract(path, scratch.path)
        ssd_file = scratch.path / SSD
        if not ssd_file.is_file():
            raise ConfigError(f"{path}: not an SSP: the archive has no {SSD}")
        text = ssd_file.read_bytes()
        if b"<!DOCTYPE" in text or b"<!ENTITY" in text:
            raise ConfigError(f"{path}: {SSD} declares a DOCTYPE/entities; refused (untrusted XML)")
        try:
            ssd = read_ssd(str(path), validate=True)
            root = ET.fromstring(text)
        except BenchError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy/lxml raise many kinds for a bad SSD
            raise ConfigError(f"{path}: invalid {SSD}: {' '.join(str(exc).split())[:200]}") from None
        return _build(path, scratch.path, ssd, root, step_s)
    finally:
        scratch.remove()  # every FMU block has extracted its own copy by now


def _build(path: Path, folder: Path, ssd, root: ET.Element, step_s: float | None) -> System:
    top = ssd.system
    components = {}
    for element in top.elements:
        kind = type(element).__name__
        if kind != "Component":
            raise ConfigError(f"{path}: element {element.name!r} is a {kind}; bench sim runs flat "
                              "systems of FMU components")
        if element.type not in _FMU_TYPES:
            raise ConfigError(f"{path}: component {element.name!r} is of type {element.type!r}, "
                              "not an FMU")
        components[element.name] = element
    starts = {name: _bindings(path, c.parameterBindings, f"component {name!r}")
              for name, c in components.items()}
    for key, value in _bindings(path, top.parameterBindings, "the system").items():
        comp, _, var = key.partition(".")
        if comp not in components or not var:
            raise ConfigError(f"{path}: system parameter {key!r}: expected <component>.<variable> "
                              f"of a component ({', '.join(components)})")
        starts[comp][var] = value
    step = step_s if step_s is not None else _fixed_step(root)
    if step is None:
        raise ConfigError(f"{path}: no step size: the SSD has no FixedStepMaster stepSize; give "
                          "--step-size")
    system = System(step_s=float(step))
    folder = folder.resolve()
    for name, c in components.items():
        source = (folder / (c.source or "")).resolve()
        if not c.source or folder not in source.parents or not source.is_file():
            raise ConfigError(f"{path}: component {name!r}: source {c.source!r} is not a file "
                              "inside the archive")
        try:
            system.add(FMUBlock(name, source, start=starts[name]))
        except BenchError as exc:
            text = str(exc).replace(str(source), f"{path}!{c.source}")
            raise type(exc)(f"{path}: component {name!r}: {text}") from None
    for conn in top.connections:
        ends = (conn.startElement, conn.endElement)
        if None in ends:
            continue  # the system's own connectors: its inputs and outputs (module doc)
        if getattr(conn, "linearTransformation", None) is not None:
            raise ConfigError(f"{path}: connection {conn.startElement}.{conn.startConnector} -> "
                              f"{conn.endElement}.{conn.endConnector} has a transformation; "
                              "bench sim connects signals as they are")
        system.connect(f"{conn.startElement}.{conn.startConnector}",
                       f"{conn.endElement}.{conn.endConnector}", where=f"{path}")
    de = root.find("ssd:DefaultExperiment", _NS)
    stop = de.get("stopTime") if de is not None else None
    system.metadata.update(stop_time_s=float(stop) if stop is not None else None, source=str(path),
                           description=getattr(top, "description", None) or ssd.name)
    return system


def _bindings(path: Path, bindings, owner: str) -> dict:
    """Name -> value of every inline or referenced parameter set in ``bindings``."""
    values = {}
    for b in bindings:
        if any(getattr(m, "mappingEntries", None) or getattr(m, "source", None)
               for m in b.parameterMapping):
            raise ConfigError(f"{path}: {owner}: parameter mappings (.ssm) are not supported")
        prefix = b.prefix or ""
        for parameter_set in b.parameterValues:
            for p in parameter_set.parameters:
                if p.value is None:
                    raise ConfigError(f"{path}: {owner}: parameter {p.name!r} has no value")
                name = p.name[len(prefix):] if prefix and p.name.startswith(prefix) else p.name
                values[name] = p.value  # text: FMUBlock converts it by the variable's type
    return values


def _fixed_step(root: ET.Element) -> float | None:
    for master in root.iter("{%s}FixedStepMaster" % _NS["ssd"]):
        step = master.get("stepSize")
        if step is not None:
            try:
                return float(step)
            except ValueError:
                raise ConfigError(f"FixedStepMaster stepSize {step[:30]!r} is not a number") from None
    return None
