"""FMU block: an FMI 2.0 or FMI 3.0 Co-Simulation FMU as a :class:`~bench.cosim.block.Block`.

fmpy reads the model description, loads the library and instantiates/initialises the FMU; the
stepping loop then calls the raw ``fmi2SetReal/fmi2DoStep/fmi2GetReal`` (FMI 3: ``fmi3SetFloat64
/fmi3DoStep/fmi3GetFloat64``) functions with value-reference and value arrays allocated once, and
with the block's ``u``/``y`` memory passed directly where the ports map onto it, so a step makes
three foreign calls and no Python lists (fmpy's wrappers build ctypes arrays on every call).

Ports are FMU variables by name with the FMU's declared unit (``"1"`` when none).  By default
the inputs are every scalar numeric input and the outputs every scalar numeric output; Integer,
Enumeration and Boolean variables are carried as float64 signals.  String and Binary outputs are
not ports; :meth:`FMUBlock.read_native` reads them (``bench fmu run`` writes them to the CSV).

Decisions (ours):

- an unconnected input port takes the FMU's start value (the start given to the block wins);
- ``feedthrough`` is True when a chosen output depends on a chosen input in ``<ModelStructure>``;
  an output without a ``dependencies`` attribute depends on every input (FMI default);
- a doStep returning ``fmi2Discard`` or ``terminateSimulation`` ends the run cleanly
  (:class:`~bench.cosim.block.StopSimulation`); the outputs at the end of that step are kept when
  the FMU's last successful time reached the step end;
- Model Exchange-only FMUs are refused: the bench's master is a co-simulation master and
  integrating an ME FMU needs a solver choice the test case would have to make explicit.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
import zlib
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import numpy as np

from bench.cosim.block import Block, Port, StopSimulation
from bench.errors import ConfigError, FMUError

#: variable types carried as float64 signals (ports)
NUMERIC_TYPES = {"Real", "Float32", "Float64", "Integer", "Enumeration", "Boolean", "Int8", "UInt8",
                 "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}

# ctypes element type and C function suffix of each variable type, per FMI version
_C2 = {"Real": (ctypes.c_double, "Real"), "Integer": (ctypes.c_int, "Integer"),
       "Enumeration": (ctypes.c_int, "Integer"), "Boolean": (ctypes.c_int, "Boolean")}
_C3 = {"Float64": (ctypes.c_double, "Float64"), "Float32": (ctypes.c_float, "Float32"),
       "Int8": (ctypes.c_int8, "Int8"), "UInt8": (ctypes.c_uint8, "UInt8"),
       "Int16": (ctypes.c_int16, "Int16"), "UInt16": (ctypes.c_uint16, "UInt16"),
       "Int32": (ctypes.c_int32, "Int32"), "UInt32": (ctypes.c_uint32, "UInt32"),
       "Int64": (ctypes.c_int64, "Int64"), "UInt64": (ctypes.c_uint64, "UInt64"),
       "Enumeration": (ctypes.c_int64, "Int64"), "Boolean": (ctypes.c_bool, "Boolean")}

_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
_fmi2Terminated, _fmi2LastSuccessfulTime = 3, 2  # fmi2StatusKind values


# -- archive ---------------------------------------------------------------------------------

def safe_extract(path: Path, dest: Path) -> None:
    """Extract the zip ``path`` into ``dest``, refusing entries that escape it.

    Duplicate entries (some exporters write ``modelDescription.xml`` twice) are tolerated: the
    last one wins, as :meth:`zipfile.ZipFile.read` does.

    Raises
    ------
    FMUError
        Not a zip archive, an absolute or ``..`` path, or a link leaving ``dest``.
    """
    dest = Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise FMUError(f"{path}: not an FMU: cannot read it as a zip archive ({exc})") from None
    with zf:
        last: dict[str, zipfile.ZipInfo] = {}
        for info in zf.infolist():
            last[info.filename] = info
        for name, info in last.items():
            pure = PurePosixPath(name.replace("\\", "/"))
            target = (dest / pure).resolve()
            # absolute, "..", a Windows drive ("C:") or anything resolving outside dest
            if (pure.is_absolute() or ".." in pure.parts or (pure.parts and ":" in pure.parts[0])
                    or (target != dest and dest not in target.parents)):
                raise FMUError(f"{path}: refusing archive entry {name!r}: it escapes the extraction folder")
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with zf.open(info) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as exc:
                raise FMUError(f"{path}: corrupt archive entry {name!r} ({exc})") from None


@dataclass
class FMUArchive:
    """An extracted FMU and its model description.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    directory : Path
        Extraction folder (removed when the object is garbage-collected).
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

    @property
    def variables(self) -> dict:
        return {v.name: v for v in self.md.modelVariables}


def open_fmu(path: str | os.PathLike) -> FMUArchive:
    """Extract ``path`` safely and read its model description.

    Raises
    ------
    FMUError
        Missing file, not a zip, no ``modelDescription.xml``, unreadable description, or a
        version other than FMI 2.0 / 3.0.
    """
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise FMUError(f"{path}: FMU file not found")
    directory = Path(tempfile.mkdtemp(prefix="bench-fmu-"))
    try:
        safe_extract(path, directory)
        xml = directory / "modelDescription.xml"
        if not xml.is_file():
            raise FMUError(f"{path}: not an FMU: the archive has no modelDescription.xml")
        try:
            declared = ET.parse(xml).getroot().get("fmiVersion")
        except ET.ParseError as exc:
            raise FMUError(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from None
        version = {"2.0": 2, "3.0": 3}.get(declared)
        if version is None:
            raise FMUError(f"{path}: FMI version {declared!r} is not supported (expected 2.0 or 3.0)")
        try:
            md = read_model_description(str(xml), validate=False)
        except Exception as exc:  # fmpy raises plain Exceptions for malformed descriptions
            raise FMUError(f"{path}: unreadable modelDescription.xml: {exc}") from None
        archive = FMUArchive(path, directory, md, version, _dependencies(xml, md, version))
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise
    weakref.finalize(archive, shutil.rmtree, str(directory), True)
    return archive


def _dependencies(xml: Path, md, version: int) -> dict:
    """Output name -> input names it depends on (None: all), from ``<ModelStructure>``.

    Read from the XML because fmpy reports an absent ``dependencies`` attribute (depends on
    everything) and an empty one (depends on nothing) the same way.
    """
    root = ET.parse(xml).getroot()
    ms = root.find("ModelStructure")
    variables = md.modelVariables
    # FMI 3 aliases (fmpy appends them with .alias set) share the value reference of their base
    by_vr = {v.valueReference: v for v in variables if getattr(v, "alias", None) is None}
    out: dict[str, set | None] = {}
    if ms is None:
        return out
    if version == 2:
        elements = ms.findall("Outputs/Unknown")
        def target(e):
            return variables[int(e.get("index")) - 1]
        def resolve(token):
            return variables[int(token) - 1]
    else:
        elements = ms.findall("Output")
        def target(e):
            return by_vr[int(e.get("valueReference"))]
        def resolve(token):
            return by_vr[int(token)]
    for e in elements:
        try:
            var = target(e)
            deps = e.get("dependencies")
            out[var.name] = None if deps is None else {resolve(t).name for t in deps.split()}
        except (KeyError, IndexError, ValueError, TypeError):
            continue  # a malformed entry: treat that output conservatively below
    for v in variables:
        base = getattr(v, "alias", None)
        if base is not None and base.name in out:
            out[v.name] = out[base.name]
    return out


def nearest(name: str, pool) -> str:
    """``" (did you mean 'x'?)"``: a case-insensitive match first, else the closest spelling."""
    from bench.cosim.system import nearest as closest

    pool = list(pool)
    same = [p for p in pool if p.lower() == name.lower()]
    return f" (did you mean {same[0]!r}?)" if same else closest(name, pool)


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


# -- the block -------------------------------------------------------------------------------

@dataclass
class _Group:
    """Variables of one C type: value references and a value buffer, allocated once."""

    ctype: type
    suffix: str
    vrs: object
    values: object
    ports: np.ndarray  # port indices in u or y
    direct: bool = False  # ports are a contiguous float64 run: pass u/y memory itself


def _groups(variables, table, version) -> list[_Group]:
    """Group the port variables (port i = variables[i]) by the C type of their get/set call."""
    by_suffix: dict[str, tuple[type, list[int]]] = {}
    for i, v in enumerate(variables):
        ctype, suffix = table[v.type]
        by_suffix.setdefault(suffix, (ctype, []))[1].append(i)
    vr_t = ctypes.c_uint32 if version == 3 else ctypes.c_uint
    groups = []
    for suffix, (ctype, idx) in by_suffix.items():
        vrs = (vr_t * len(idx))(*[variables[i].valueReference for i in idx])
        ports = np.asarray(idx, dtype=np.intp)
        direct = ctype is ctypes.c_double and np.array_equal(ports, np.arange(idx[0], idx[0] + len(idx)))
        groups.append(_Group(ctype, suffix, vrs, (ctype * len(idx))(), ports, direct))
    return groups


class _Stepper(ctypes.Structure):
    """Mirror of ``Stepper`` in ``fmus/common/stepper.c`` (same field order)."""

    _fields_ = [("inst", ctypes.c_void_p), ("set", ctypes.c_void_p), ("get", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p),
                ("vr_in", ctypes.c_void_p), ("u", ctypes.c_void_p), ("n_in", ctypes.c_size_t),
                ("vr_out", ctypes.c_void_p), ("y", ctypes.c_void_p), ("n_out", ctypes.c_size_t),
                ("version", ctypes.c_int), ("no_set_prior", ctypes.c_int), ("substeps", ctypes.c_int),
                ("failed", ctypes.c_int), ("terminate", ctypes.c_int), ("last_t", ctypes.c_double),
                ("last_h", ctypes.c_double), ("last_successful", ctypes.c_double)]


_stepper_lib = None


def _load_stepper():
    """ctypes handle of the accelerator, or ``None`` (no compiler): loaded once per process."""
    global _stepper_lib
    if _stepper_lib is None:
        from bench.blocks.fmu_build import stepper_library

        path = stepper_library()
        _stepper_lib = ctypes.CDLL(str(path)) if path is not None else False
    return _stepper_lib or None


#: FMI 2 logging, one per process.  fmpy formats the variadic FMI 2 log call in a native proxy
#: (``fmpy.logging.addLoggerProxy``) that keeps ONE process-wide Python logger: whoever registered
#: last receives every message, and a registered logger that is garbage-collected crashes the next
#: FMU that logs (fmpy's own default callbacks included).  So one logger lives for the process, is
#: registered once, and dispatches on ``componentEnvironment`` to the block that owns the instance;
#: messages of instances that are not ours go to fmpy's default printer, as without the bench.
_FMI2_LOG: list = []
_LOG_TARGETS: dict[int, "weakref.ref"] = {}
_LOG_KEYS = iter(range(1, 1 << 62))


def _dispatch_log2(env, instance_name, status, category, message):
    ref = _LOG_TARGETS.get(env or 0)
    block = ref() if ref is not None else None
    if block is not None:
        block._keep(status, category, message)
        return
    try:
        from fmpy.fmi1 import printLogMessage

        printLogMessage(env, instance_name, status, category, message)
    except Exception:  # a logger must never raise into the FMU
        pass


def _fmi2_logger():
    """(logger, allocateMemory, freeMemory) function pointers for FMI 2 callbacks, made once."""
    if not _FMI2_LOG:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        py_logger = fmi2CallbackLoggerTYPE(_dispatch_log2)
        template = fmi2CallbackFunctions()
        template.logger = py_logger
        try:  # swaps template.logger for the native proxy, which then calls py_logger
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(template))
        except Exception:  # no proxy library: the Python logger is called directly
            pass
        # keep every piece alive for the process: the proxy holds a raw pointer to py_logger
        _FMI2_LOG.extend([template.logger, fmi2CallbackAllocateMemoryTYPE(calloc),
                          fmi2CallbackFreeMemoryTYPE(free), py_logger, template])
    return _FMI2_LOG[0], _FMI2_LOG[1], _FMI2_LOG[2]


class FMUBlock(Block):
    """A Co-Simulation FMU (FMI 2.0 or 3.0) as a block.

    Parameters
    ----------
    name : str
        Block name.
    path : str or Path
        The ``.fmu``.  A bench FMU (``fmus/<name>.fmu`` with sources in ``fmus/<name>/``) is
        built first when missing or stale (:func:`bench.blocks.fmu_build.ensure_fmu`).
    inputs, outputs : list of str, optional
        Variable names to expose as ports, in this order (default: every scalar numeric input /
        output, in model-description order).
    start : dict, optional
        Start values and parameters by variable name (applied before initialisation).
    substeps : int
        doStep calls per block period (for FMUs whose internal step must stay small).
    period_ticks : int
        Block period in master ticks.
    logging : bool
        Ask the FMU for debug logging (messages kept for error reports).
    """

    #: use the C accelerator (fmus/common/stepper.c) when the ports allow; tests switch it off
    #: to cover the pure-ctypes path
    use_stepper = True

    def __init__(self, name: str, path: str | os.PathLike, *, inputs: list[str] | None = None,
                 outputs: list[str] | None = None, start: dict | None = None, substeps: int = 1,
                 period_ticks: int = 1, logging: bool = False):
        from bench.blocks.fmu_build import ensure_fmu

        self.path = ensure_fmu(path) if str(path).endswith(".fmu") else Path(path)
        self.archive = open_fmu(self.path)
        md = self.archive.md
        if md.coSimulation is None:
            kinds = "Model Exchange" if md.modelExchange is not None else "no interface"
            raise FMUError(f"{self.path}: FMU {md.modelName!r} has {kinds} but no Co-Simulation "
                           "interface; the bench runs Co-Simulation FMUs (FMI 2.0/3.0 CS) — "
                           "export it with co-simulation enabled")
        if int(substeps) < 1:
            raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.version = self.archive.fmi_version
        self.logging = bool(logging)
        variables = self.archive.variables
        self._table = _C2 if self.version == 2 else _C3
        start = dict(start or {})

        def pick(names, causality):
            candidates = [v for v in md.modelVariables if v.causality == causality]
            if names is None:
                return [v for v in candidates if v.type in NUMERIC_TYPES and not v.shape
                        and getattr(v, "alias", None) is None]
            chosen = []
            for n in names:
                v = variables.get(n)
                if v is None or v.causality != causality:
                    pool = [c.name for c in candidates]
                    what = (f"is a {v.causality} variable, not an {causality}" if v is not None
                            else f"does not exist{nearest(n, pool)}")
                    raise ConfigError(f"{self.path}: {causality} {n!r} {what}; {causality}s: "
                                      f"{', '.join(pool) or 'none'}")
                if v.type not in NUMERIC_TYPES or v.shape:
                    raise ConfigError(f"{self.path}: {causality} {n!r} is a {v.type}"
                                      f"{' array' if v.shape else ''} variable; ports carry "
                                      "scalar numbers (Real/Float/Integer/Boolean/Enumeration)")
                chosen.append(v)
            return chosen

        self._in_vars = pick(inputs, "input")
        self._out_vars = pick(outputs, "output")
        for key in start:
            v = variables.get(key)
            if v is None:
                raise ConfigError(f"{self.path}: start value for unknown variable {key!r}"
                                  f"{nearest(key, variables)}")
            if v.causality in ("independent", "calculatedParameter") or v.variability == "constant" \
                    or v.initial == "calculated":
                raise ConfigError(f"{self.path}: variable {key!r} ({v.causality}, "
                                  f"{v.variability}, initial={v.initial}) cannot be given a start value")
        self.start = start

        def default_of(v):
            value = start.get(v.name, v.start)
            try:
                return float(value) if not isinstance(value, str) or v.type != "Boolean" \
                    else float(value.lower() == "true")
            except (TypeError, ValueError):
                return 0.0

        self.inputs = tuple(Port(v.name, unit_of(v), v.description or "", default_of(v))
                            for v in self._in_vars)
        self.outputs = tuple(Port(v.name, unit_of(v), v.description or "") for v in self._out_vars)
        in_names = {v.name for v in self._in_vars}
        self.feedthrough = bool(in_names) and any(
            (self.archive.depends.get(v.name, None) is None)
            or bool(self.archive.depends[v.name] & in_names) for v in self._out_vars)
        super().__init__(name, period_ticks=period_ticks)
        self.u[:] = [p.default for p in self.inputs]
        self.fmu = None  # the fmpy instance while running
        self.messages: deque[str] = deque(maxlen=20)
        self._states: list = []
        self._in_groups = _groups(self._in_vars, self._table, self.version)
        self._out_groups = _groups(self._out_vars, self._table, self.version)

    # -- life cycle ------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        """Instantiate the FMU, apply start values and run its initialisation at ``t0`` [s]."""
        from fmpy.simulation import apply_start_values

        self.terminate()
        md, cs = self.archive.md, self.archive.md.coSimulation
        kwargs = dict(guid=md.guid, unzipDirectory=str(self.archive.directory),
                      modelIdentifier=cs.modelIdentifier, instanceName=self.name)
        try:
            if self.version == 2:
                from fmpy.fmi2 import FMU2Slave

                self.fmu = FMU2Slave(**kwargs)
                self.fmu.instantiate(callbacks=self._callbacks2(), loggingOn=self.logging)
                self.fmu.setupExperiment(startTime=t0)
            else:
                from fmpy.fmi3 import FMU3Slave

                self.fmu = FMU3Slave(**kwargs)
                self.fmu.instantiate(loggingOn=self.logging, logMessage=self._log3)
        except FMUError:
            raise
        except Exception as exc:
            self.fmu = None
            raise FMUError(f"{self.path}: cannot load/instantiate the FMU: {exc}{self._last_message()}") from None
        try:
            apply_start_values(self.fmu, md, self.start)
        except Exception as exc:
            raise ConfigError(f"{self.path}: start values: {exc}{self._last_message()}") from None
        self._bind()
        # inputs are not set here: the master gathers them only after every block is initialised,
        # so the FMU initialises with its input start values; output()/step() then pass them on
        try:
            if self.version == 2:
                self.fmu.enterInitializationMode()
                self.fmu.exitInitializationMode()
            else:
                self.fmu.enterInitializationMode(startTime=t0)
                self.fmu.exitInitializationMode()
        except Exception as exc:
            raise FMUError(f"{self.path}: initialisation failed: {exc}{self._last_message()}") from None
        self._get_outputs(t0)

    def _callbacks2(self):
        """FMI 2 callbacks whose log messages reach this block (see :func:`_fmi2_logger`)."""
        from fmpy.fmi2 import fmi2CallbackFunctions

        proxy, alloc, free = _fmi2_logger()
        cb = fmi2CallbackFunctions()
        cb.logger, cb.allocateMemory, cb.freeMemory = proxy, alloc, free
        key = next(_LOG_KEYS)
        _LOG_TARGETS[key] = weakref.ref(self)
        cb.componentEnvironment = key  # the proxy passes it back: it names the block
        self._cb = cb  # keep the struct alive as long as the instance
        return cb

    def _log3(self, env, status, category, message):
        self._keep(status, category, message)

    def _keep(self, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.messages.append(f"[{_STATUS.get(status, status)}] {text}")

    def _last_message(self) -> str:
        bad = [m for m in self.messages if not m.startswith("[OK]")]
        return f" (FMU says: {bad[-1]})" if bad else ""

    def _bind(self) -> None:
        """Resolve the raw FMI functions and build their argument tuples once.

        The hot-path functions are fresh foreign-function objects without ``argtypes`` (fmpy's
        have them, and converting arguments through ``from_param`` costs about as much as the
        call): every argument is prebuilt as a ctypes object -- the instance as ``c_void_p``,
        counts as ``c_size_t``, time and step as ``c_double`` objects updated in place -- so a
        call converts nothing.
        """
        dll = self.fmu.dll
        inst = ctypes.c_void_p(self.fmu.component)
        v = "fmi2" if self.version == 2 else "fmi3"
        u_addr, y_addr = self.u.ctypes.data, self.y.ctypes.data
        dptr = ctypes.POINTER(ctypes.c_double)
        proto = ctypes.CFUNCTYPE(ctypes.c_int)

        def raw(fname):
            return proto(ctypes.cast(getattr(dll, fname), ctypes.c_void_p).value)

        def calls(groups, kind, base):
            out = []
            for g in groups:
                fn = raw(f"{v}{kind}{g.suffix}")
                if g.direct:
                    buf = ctypes.cast(base + 8 * int(g.ports[0]), dptr)
                    view = None
                else:
                    buf, view = g.values, np.ctypeslib.as_array(g.values)
                n = ctypes.c_size_t(len(g.vrs))
                args = (inst, g.vrs, n, buf) + ((n,) if self.version == 3 else ())
                out.append((fn, args, view, g.ports))
            return out

        self._setters = calls(self._in_groups, "Set", u_addr)
        self._getters = calls(self._out_groups, "Get", y_addr)
        self._inst = inst
        self._t, self._h = ctypes.c_double(0.0), ctypes.c_double(0.0)
        self._do_step = raw(f"{v}DoStep")
        if self.version == 2:
            self._no_set_prior = ctypes.c_int(1)
            self._step_args = (inst, self._t, self._h, self._no_set_prior)
        else:
            self._no_set_prior = ctypes.c_bool(True)
            self._event, self._term, self._early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
            self._last = ctypes.c_double()
            self._step_args = (inst, self._t, self._h, self._no_set_prior,
                               ctypes.byref(self._event), ctypes.byref(self._term),
                               ctypes.byref(self._early), ctypes.byref(self._last))
        self._fast = None
        real = "Real" if self.version == 2 else "Float64"
        simple = all(len(gs) <= 1 and all(g.direct and g.suffix == real for g in gs)
                     for gs in (self._in_groups, self._out_groups))
        lib = _load_stepper() if simple and self.use_stepper else None
        if lib is not None:
            # one foreign call per tick: set inputs + doStep(s) + get outputs in C
            S = _Stepper()
            S.inst = inst.value
            S.set = ctypes.cast(getattr(dll, f"{v}Set{real}"), ctypes.c_void_p).value
            S.get = ctypes.cast(getattr(dll, f"{v}Get{real}"), ctypes.c_void_p).value
            S.do_step = ctypes.cast(getattr(dll, f"{v}DoStep"), ctypes.c_void_p).value
            for side, groups, base in (("in", self._in_groups, u_addr), ("out", self._out_groups, y_addr)):
                if groups:
                    g = groups[0]
                    setattr(S, f"vr_{side}", ctypes.addressof(g.vrs))
                    setattr(S, "u" if side == "in" else "y", base + 8 * int(g.ports[0]))
                    setattr(S, f"n_{side}", len(g.vrs))
            S.version, S.no_set_prior, S.substeps = self.version, 1, self.substeps
            self._stepper = S
            self._sp = ctypes.byref(S)
            self._with_inputs = ctypes.c_int(0 if self.feedthrough else 1)
            self._fast = proto(ctypes.cast(lib.bench_step, ctypes.c_void_p).value)
            self._fast_io = proto(ctypes.cast(lib.bench_io, ctypes.c_void_p).value)

    def _set_inputs(self) -> None:
        u = self.u
        for fn, args, view, ports in self._setters:
            if view is not None:
                view[:] = u[ports]
            status = fn(*args)
            if status > 1:
                self._fail("set inputs", status, None)

    def _get_outputs(self, t) -> None:
        y = self.y
        for fn, args, view, ports in self._getters:
            status = fn(*args)
            if status > 1:
                self._fail("get outputs", status, t)
            if view is not None:
                y[ports] = view

    def _fail(self, what, status, t):
        at = f" at t = {t:.6g} s" if t is not None else ""
        raise FMUError(f"{self.path}: block {self.name!r}: {what}{at} returned "
                       f"{_STATUS.get(status, status)}{self._last_message()}")

    def output(self, t: float) -> None:
        """Feedthrough FMUs: pass the inputs at ``t`` and read the outputs at ``t``."""
        if self.feedthrough:
            if self._fast is not None:
                status = self._fast_io(self._sp)
                if status:
                    self._fail("set inputs" if self._stepper.failed == 1 else "get outputs", status, t)
                return
            self._set_inputs()
            self._get_outputs(t)

    def step(self, t: float, h: float) -> None:
        """doStep(s) from ``t`` to ``t + h`` [s] with the inputs held."""
        fast = self._fast
        if fast is not None:
            tc = self._t
            tc.value, self._h.value = t, h
            status = fast(self._sp, tc, self._h, self._with_inputs)
            if status or self._stepper.failed:
                self._fast_failed(status, t, h)
            return
        if not self.feedthrough:
            self._set_inputs()
        do_step, args, tc, hc = self._do_step, self._step_args, self._t, self._h
        n = self.substeps
        if n == 1:
            tc.value, hc.value = t, h
            status = do_step(*args)
            if status or (self.version == 3 and self._term.value):
                self._after_step(status, t, h)
        else:
            hs = hc.value = h / n
            for i in range(n):
                tc.value = ti = t + i * hs  # offsets from t, not an accumulated sum
                status = do_step(*args)
                if status or (self.version == 3 and self._term.value):
                    self._after_step(status, ti, hs, end=t + h)
        self._get_outputs(t + h)

    def _fast_failed(self, status, t, h) -> None:
        S = self._stepper
        if S.failed == 1:
            self._fail("set inputs", status, t)
        if S.failed == 3:
            self._fail("get outputs", status, t + h)
        if self.version == 3:
            self._term.value, self._last.value = bool(S.terminate), S.last_successful
        self._after_step(status, S.last_t, S.last_h, end=t + h)

    def _after_step(self, status, t, h, end=None) -> None:
        """Non-OK doStep: warnings pass, Discard/terminate stop the run, errors raise."""
        end = t + h if end is None else end
        if status == 1 and not (self.version == 3 and self._term.value):
            return
        if status > 2:
            self._fail(f"doStep({t:.9g}, {h:.9g})", status, None)
        if self.version == 2:
            terminated, last = ctypes.c_int(0), ctypes.c_double(t)
            dll = self.fmu.dll
            dll.fmi2GetBooleanStatus.restype = dll.fmi2GetRealStatus.restype = ctypes.c_int
            dll.fmi2GetBooleanStatus(self._inst, ctypes.c_int(_fmi2Terminated), ctypes.byref(terminated))
            st = dll.fmi2GetRealStatus(self._inst, ctypes.c_int(_fmi2LastSuccessfulTime),
                                       ctypes.byref(last))
            reached = st == 0 and abs(last.value - (t + h)) <= 1e-9 * max(1.0, abs(t + h))
            reason = ("FMU requested termination (fmi2Discard, fmi2Terminated)" if terminated.value
                      else "doStep returned fmi2Discard")
        else:
            last = self._last.value
            reached = abs(last - (t + h)) <= 1e-9 * max(1.0, abs(t + h))
            reason = "FMU requested termination (terminateSimulation)" if self._term.value \
                else "doStep returned fmi3Discard"
        msg = self._last_message()
        valid = reached and abs((t + h) - end) <= 1e-9 * max(1.0, abs(end))
        if valid:
            self._get_outputs(end)
        raise StopSimulation(f"{reason} at t = {t + h if reached else t:.6g} s{msg}",
                             final_outputs_valid=valid)

    def terminate(self) -> None:
        """Terminate and free the FMU instance (safe to call more than once)."""
        fmu, self.fmu = self.fmu, None
        if fmu is None:
            return
        self._fast = None  # its function pointers die with the library
        for s in self._states:
            try:
                (fmu.freeFMUstate if self.version == 2 else fmu.freeFMUState)(s)
            except Exception:
                pass
        self._states.clear()
        try:
            fmu.terminate()
        except Exception:
            pass  # after an error the FMU may refuse terminate; freeing is still required
        try:
            fmu.freeInstance()
        except Exception:
            pass

    # -- checkpoints ---------------------------------------------------------------------
    @property
    def can_get_state(self) -> bool:
        return bool(self.archive.md.coSimulation.canGetAndSetFMUstate)

    def get_state(self):
        """Snapshot of the FMU state (``None`` if the FMU cannot get/set its state)."""
        if not self.can_get_state or self.fmu is None:
            return None
        state = self.fmu.getFMUstate() if self.version == 2 else self.fmu.getFMUState()
        self._states.append(state)
        self._no_set_prior.value = False  # the importer may now roll back
        if self._fast is not None:
            self._stepper.no_set_prior = 0
        return _Snapshot(state, self.y.copy())

    def set_state(self, state) -> None:
        """Restore a snapshot from :meth:`get_state` (outputs included)."""
        if not isinstance(state, _Snapshot):
            raise FMUError(f"block {self.name!r}: not an FMU state snapshot: {type(state).__name__}")
        if self.fmu is None:
            raise FMUError(f"block {self.name!r}: the FMU is not running")
        if self.version == 2:
            self.fmu.setFMUstate(state.handle)
        else:
            self.fmu.setFMUState(state.handle)
        self.y[:] = state.y

    # -- native values -------------------------------------------------------------------
    def read_native(self, names: list[str]) -> list:
        """Current values of ``names`` in their FMI types (str, bytes, bool, int, float)."""
        variables = self.archive.variables
        out = []
        for n in names:
            v = variables[n]
            kind = v.type
            if kind == "Enumeration":
                kind = "Integer" if self.version == 2 else "Int64"
            value = getattr(self.fmu, "get" + kind)([v.valueReference])[0]
            if kind == "String" and isinstance(value, bytes):
                value = value.decode("utf-8", "replace")
            if kind == "Boolean":
                value = bool(value)
            out.append(value)
        return out


@dataclass
class _Snapshot:
    handle: object
    y: np.ndarray
