"""One Co-Simulation FMU instance: the FMI 2.0 and FMI 3.0 C APIs behind the same methods.

Usage::

    archive = open_fmu("fmus/lag.fmu")
    fmu = instantiate(archive, "lag")               # Fmi2Instance or Fmi3Instance
    apply_start(fmu, {"u": 1.0, "T": 0.1})
    fmu.enter_initialization_mode(start_time=0.0)
    fmu.exit_initialization_mode()
    outcome = fmu.do_step(0.0, 1e-3)                 # StepOutcome (OK / Warning / Discard)
    y = fmu.get_float64([vr_y])                      # values by value-reference array
    fmu.terminate(); fmu.free()

A thin mirror of the standard in FMPy's style (``fmpy.fmi2.FMU2Slave``, ``fmpy.fmi3.FMU3Slave``):
one method per FMI function group, value-reference arrays in and value lists out.  What it adds
is one status check (:meth:`Instance.check`): every call whose status is Discard, Error or Fatal
raises :class:`FMICallError` naming the FMU, the instance, the call, the time, and the FMU's own
last log lines, on one line.  ``do_step`` is the exception: Discard and a request to terminate
are outcomes (:class:`StepOutcome`), not errors.

The library is loaded with ctypes from ``binaries/<platform>/`` of the extracted archive (FMPy's
platform names) and unloaded by :meth:`Instance.free`; every archive is extracted into its own
folder, so two instances of one FMU never share the library's globals.

Decisions (ours):

- FMI 2 logging goes through fmpy's native proxy, which formats the variadic ``logger`` call
  and keeps ONE process-wide Python logger: whoever registered last receives every message,
  and a registered logger that is garbage-collected crashes the next FMU that logs.  So one
  logger lives for the process, is registered once, and dispatches on ``componentEnvironment``
  to the instance that owns the message; messages of instances that are not ours go to fmpy's
  default printer, as without the bench.  FMI 3 (not variadic) uses one process-wide callback
  the same way;
- an instance keeps its last 20 log lines (:attr:`Instance.messages`); errors quote the last
  non-OK ones.
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
import sys
import weakref
from collections import deque
from ctypes import POINTER, byref, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass
from pathlib import Path

import fmpy
from fmpy import calloc
from fmpy import free as c_free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from bench.errors import ConfigError, FMUError

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
OK, WARNING, DISCARD = 0, 1, 2


class FMICallError(FMUError):
    """An FMI call returned Discard, Error or Fatal.

    Attributes
    ----------
    function : str
        The call (``"fmi2DoStep"``).
    status : int
        Its FMI status.
    log : list of str
        The FMU's log lines kept at the time (oldest first).
    """

    def __init__(self, message: str, *, function: str, status: int, log: list[str]):
        super().__init__(message)
        self.function, self.status, self.log = function, status, log


@dataclass(frozen=True)
class StepOutcome:
    """What a ``doStep`` that did not fail returned.

    Attributes
    ----------
    status : int
        0 OK, 1 Warning, 2 Discard.
    terminate : bool
        The FMU asks to end the simulation (FMI 3 ``terminateSimulation``; FMI 2 Discard with
        ``fmi2Terminated``).
    last_successful_time : float
        Time the FMU reached [s] (the step end unless it stopped early).
    reason : str
        One line for a user when the step did not simply succeed (the FMU's log lines are in
        :meth:`Instance.last_log`).
    """

    status: int
    terminate: bool
    last_successful_time: float
    reason: str = ""

    @property
    def completed(self) -> bool:
        """The step ran to its end and the run may continue."""
        return self.status <= WARNING and not self.terminate


# -- the process-wide log dispatch --------------------------------------------------------------
_LOG_TARGETS: dict[int, "weakref.ref"] = {}
_LOG_KEYS = iter(range(1, 1 << 62))
_FMI2_CALLBACKS: list = []  # logger, allocateMemory, freeMemory (and what keeps them alive)
_FMI3_CALLBACK: list = []


def _deliver(env, status, message, instance_name=None, category=None) -> None:
    """Route one log message to the instance registered under ``env``."""
    try:
        ref = _LOG_TARGETS.get(env or 0)
        target = ref() if ref is not None else None
        if target is not None:
            target._keep(status, message)
        elif instance_name is not None:
            from fmpy.fmi1 import printLogMessage

            printLogMessage(env, instance_name, status, category, message)
    except Exception:  # noqa: BLE001 - a logger must never raise into the FMU
        pass


def _fmi2_callbacks():
    """(logger, allocateMemory, freeMemory) function pointers for FMI 2, made once per process."""
    if not _FMI2_CALLBACKS:
        def log2(env, instance_name, status, category, message):
            _deliver(env, status, message, instance_name, category)

        py_logger = fmi2CallbackLoggerTYPE(log2)
        template = fmi2CallbackFunctions()
        template.logger = py_logger
        try:  # swaps template.logger for the native proxy, which then calls py_logger
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(template))
        except Exception:  # noqa: BLE001 - no proxy library: the Python logger is called directly
            pass
        # kept for the process: the proxy holds a raw pointer to py_logger
        _FMI2_CALLBACKS.extend([template.logger, fmi2CallbackAllocateMemoryTYPE(calloc),
                                fmi2CallbackFreeMemoryTYPE(c_free), py_logger, template])
    return _FMI2_CALLBACKS[0], _FMI2_CALLBACKS[1], _FMI2_CALLBACKS[2]


_LOG3_TYPE = ctypes.CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


def _fmi3_callback():
    if not _FMI3_CALLBACK:
        _FMI3_CALLBACK.append(_LOG3_TYPE(lambda env, status, category, message:
                                         _deliver(env, status, message)))
    return _FMI3_CALLBACK[0]


def _unload(handle) -> None:
    """Unload a library loaded by ctypes (ctypes itself never does)."""
    try:
        if sys.platform.startswith("win"):  # pragma: no cover
            _ctypes.FreeLibrary(handle)
        else:
            _ctypes.dlclose(handle)
    except OSError:
        pass


# -- the instance -------------------------------------------------------------------------------
class Instance:
    """A loaded and instantiated Co-Simulation FMU (base of :class:`Fmi2Instance` /
    :class:`Fmi3Instance`; create them with :func:`instantiate`).

    Parameters
    ----------
    archive : bench.fmi.archive.FMUArchive
        The extracted FMU (must have a Co-Simulation interface).
    name : str
        Instance name (the FMU sees it; errors use it).
    logging : bool
        Ask the FMU for debug logging.

    Attributes
    ----------
    version : int
        2 or 3.
    C_TYPES : dict
        Model-description type -> (ctypes element type, C function suffix), e.g.
        ``"Real": (c_double, "Real")``; what :mod:`bench.fmi.fast` prebuilds calls from.
    FLOAT64 : str
        Suffix of the float64 get/set functions (``"Real"`` / ``"Float64"``).
    VR_TYPE : type
        ctypes type of a value reference.
    handle : c_void_p
        The FMI instance pointer.
    dll : ctypes.CDLL
        The loaded library.
    messages : deque of str
        The FMU's last 20 log lines, ``"[Status] text"``.
    """

    version: int
    PREFIX: str
    C_TYPES: dict
    FLOAT64: str
    VR_TYPE = c_uint
    _SIGNATURES: dict

    def __init__(self, archive, name: str, *, logging: bool = False):
        md = archive.md
        if md.coSimulation is None:
            raise FMUError(f"{archive.path}: FMU {md.modelName!r} has no Co-Simulation interface")
        self.archive, self.name, self.path = archive, name, archive.path
        self.messages: deque[str] = deque(maxlen=20)
        self.handle = None
        self._states: list = []
        self._key = next(_LOG_KEYS)
        _LOG_TARGETS[self._key] = weakref.ref(self)
        identifier = md.coSimulation.modelIdentifier
        binaries = Path(archive.directory) / "binaries"
        library = binaries / self._platform() / (identifier + fmpy.sharedLibraryExtension)
        if not library.is_file():
            have = sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
            raise FMUError(f"{self.path}: no binary for this platform: expected "
                           f"binaries/{self._platform()}/{library.name}; the FMU has "
                           f"{'binaries for ' + ', '.join(have) if have else 'no binaries'}")
        try:
            with _library_dir(library.parent):
                self.dll = ctypes.CDLL(str(library))
        except OSError as exc:
            raise FMUError(f"{self.path}: cannot load {library.name}: {exc}") from None
        self._fns: dict[str, object] = {}
        try:
            self._instantiate(md, bool(logging))
        except BaseException:
            self._release()
            raise

    # -- the one status check --------------------------------------------------------------------
    def check(self, status: int, what: str, t: float | None = None) -> int:
        """Return ``status`` if it is OK or Warning, else raise :class:`FMICallError`.

        Parameters
        ----------
        status : int
            The FMI status a call returned.
        what : str
            The call, as a user should read it (``"fmi2DoStep(0.1, 0.001)"``).
        t : float, optional
            Simulation time of the call [s], for the message.
        """
        if status <= WARNING:
            return status
        at = f" at t = {t:.6g} s" if t is not None else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        raise FMICallError(f"{self.path}: instance {self.name!r}: {what}{at} returned {label}"
                           f"{self.last_log()}", function=what.split("(")[0], status=status,
                           log=list(self.messages))

    def last_log(self) -> str:
        """``" (FMU says: ...)"`` with the last non-OK log lines (at most 3), or ``""``."""
        bad = [m if len(m) <= 120 else m[:117] + "..." for m in self.messages
               if not m.startswith("[OK]")][-3:]  # an error stays one readable line
        return f" (FMU says: {'; '.join(bad)})" if bad else ""

    def _keep(self, status, message) -> None:
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append(f"[{label}] {' '.join(text.split())}")

    def _fn(self, name: str):
        """The library's ``name`` with its argument types (looked up once)."""
        fn = self._fns.get(name)
        if fn is None:
            try:
                fn = getattr(self.dll, name)
            except AttributeError:
                raise FMUError(f"{self.path}: the FMU's library does not export {name}") from None
            restype, *argtypes = self._SIGNATURES[name]
            fn.restype, fn.argtypes = restype, argtypes
            self._fns[name] = fn
        return fn

    def _call(self, name: str, *args, t: float | None = None) -> int:
        """Call an FMI function that returns a status, through :meth:`check`."""
        return self.check(self._fn(name)(self.handle, *args), name, t)

    # -- values by value-reference arrays ----------------------------------------------------------
    def _vrs(self, vrs):
        return (self.VR_TYPE * len(vrs))(*vrs)

    def get(self, vrs, kind: str, count: int | None = None) -> list:
        """Values of the variables ``vrs`` of model-description type ``kind`` (a list).

        ``count`` is the number of values (FMI 3 arrays: the sum of their sizes; default one
        per value reference).  Strings come back as ``str``, Binary as ``bytes``, Boolean as
        ``bool``.
        """
        ctype, suffix = self._type(kind)
        n = len(vrs) if count is None else count
        if suffix == "Binary":
            return self._get_binary(vrs, n)
        values = (ctype * n)()
        self._call(f"{self.PREFIX}Get{suffix}", self._vrs(vrs), len(vrs), values, *self.count_args(n))
        if suffix == "String":
            return [b.decode("utf-8", "replace") if b is not None else "" for b in values]
        if suffix == "Boolean":
            return [bool(v) for v in values]
        return list(values)

    def set(self, vrs, values, kind: str) -> None:
        """Set the variables ``vrs`` of type ``kind`` to ``values`` (a flat sequence)."""
        ctype, suffix = self._type(kind)
        values = list(values)
        if suffix == "Binary":
            return self._set_binary(vrs, values)
        if suffix == "String":
            values = [str(v).encode("utf-8") for v in values]
        self._call(f"{self.PREFIX}Set{suffix}", self._vrs(vrs), len(vrs), (ctype * len(values))(*values),
                   *self.count_args(len(values)))

    def get_float64(self, vrs) -> list[float]:
        """Float64 (FMI 2: Real) values of ``vrs``."""
        return self.get(vrs, self.FLOAT64)

    def set_float64(self, vrs, values) -> None:
        """Set Float64 (FMI 2: Real) variables."""
        self.set(vrs, values, self.FLOAT64)

    def _type(self, kind: str):
        try:
            return self.C_TYPES[kind]
        except KeyError:
            raise FMUError(f"{self.path}: variables of type {kind} cannot be read or set "
                           f"through FMI {self.version}") from None

    def _get_binary(self, vrs, n):  # pragma: no cover - FMI 3 only, overridden there
        raise FMUError(f"{self.path}: FMI {self.version} has no Binary variables")

    _set_binary = _get_binary

    # -- states --------------------------------------------------------------------------------
    def get_state(self):
        """A new FMU state handle (free it with :meth:`free_state`, or it is freed by :meth:`free`)."""
        state = c_void_p()
        self._call(f"{self.PREFIX}Get{self._STATE}", byref(state))
        self._states.append(state)
        return state

    def set_state(self, state) -> None:
        """Restore the FMU to ``state``."""
        self._call(f"{self.PREFIX}Set{self._STATE}", state)

    def free_state(self, state) -> None:
        """Free a state handle from :meth:`get_state` / :meth:`deserialize_state`."""
        if state in self._states:
            self._states.remove(state)
        self._call(f"{self.PREFIX}Free{self._STATE}", byref(state))

    def serialize_state(self, state) -> bytes:
        """The bytes of ``state`` (the FMU must declare ``canSerializeFMUstate``)."""
        size = c_size_t()
        self._call(f"{self.PREFIX}Serialized{self._STATE}Size", state, byref(size))
        buffer = ctypes.create_string_buffer(size.value)
        self._call(f"{self.PREFIX}Serialize{self._STATE}", state, buffer, size)
        return buffer.raw

    def deserialize_state(self, data: bytes):
        """A new state handle from :meth:`serialize_state` bytes."""
        state = c_void_p()
        buffer = ctypes.create_string_buffer(bytes(data), len(data))
        self._call(self._DESERIALIZE, buffer, len(data), byref(state))
        self._states.append(state)
        return state

    # -- life cycle ------------------------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        """Leave initialisation mode: the FMU is ready for its first ``do_step``."""
        self._call(f"{self.PREFIX}ExitInitializationMode")

    def terminate(self) -> None:
        """End the simulation (the instance may still be read, then :meth:`free`-d)."""
        self._call(f"{self.PREFIX}Terminate")

    def reset(self) -> None:
        """Back to the state right after instantiation (start values apply again)."""
        self._call(f"{self.PREFIX}Reset")

    def free(self) -> None:
        """Free the states and the instance and unload the library (safe to call twice)."""
        if self.handle is not None:
            for s in list(self._states):
                try:
                    self.free_state(s)
                except FMUError:
                    pass
            self._fn(f"{self.PREFIX}FreeInstance")(self.handle)
            self.handle = None
        self._release()

    def _release(self) -> None:
        _LOG_TARGETS.pop(self._key, None)
        dll, self.dll = getattr(self, "dll", None), None
        self._fns = {}
        if dll is not None:
            _unload(dll._handle)

    def __enter__(self) -> "Instance":
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self.handle is not None:
                self.terminate()
        except FMUError:
            pass  # after an error the FMU may refuse terminate; freeing is still required
        finally:
            self.free()


_c_int8, _c_uint8 = ctypes.c_int8, ctypes.c_uint8
_u32p = POINTER(ctypes.c_uint32)


def _state_signatures(prefix: str, state: str, deserialize: str) -> dict:
    """The FMU state functions (the same in both versions but for their spelling)."""
    return {f"{prefix}Get{state}": (c_int, c_void_p, POINTER(c_void_p)),
            f"{prefix}Set{state}": (c_int, c_void_p, c_void_p),
            f"{prefix}Free{state}": (c_int, c_void_p, POINTER(c_void_p)),
            f"{prefix}Serialized{state}Size": (c_int, c_void_p, c_void_p, POINTER(c_size_t)),
            f"{prefix}Serialize{state}": (c_int, c_void_p, c_void_p, c_char_p, c_size_t),
            f"{prefix}{deserialize}{state}": (c_int, c_void_p, c_char_p, c_size_t, POINTER(c_void_p))}


class Fmi2Instance(Instance):
    """FMI 2.0 Co-Simulation (``fmi2*`` functions)."""

    version = 2
    PREFIX = "fmi2"
    FLOAT64 = "Real"
    C_TYPES = {"Real": (c_double, "Real"), "Integer": (c_int, "Integer"),
               "Enumeration": (c_int, "Integer"), "Boolean": (c_int, "Boolean"),
               "String": (c_char_p, "String")}
    _STATE = "FMUstate"
    _DESERIALIZE = "fmi2DeSerializeFMUstate"
    _SIGNATURES = {
        "fmi2Instantiate": (c_void_p, c_char_p, c_int, c_char_p, c_char_p,
                            POINTER(fmi2CallbackFunctions), c_int, c_int),
        "fmi2FreeInstance": (None, c_void_p),
        "fmi2SetupExperiment": (c_int, c_void_p, c_int, c_double, c_double, c_int, c_double),
        "fmi2EnterInitializationMode": (c_int, c_void_p),
        "fmi2ExitInitializationMode": (c_int, c_void_p),
        "fmi2Terminate": (c_int, c_void_p),
        "fmi2Reset": (c_int, c_void_p),
        "fmi2DoStep": (c_int, c_void_p, c_double, c_double, c_int),
        "fmi2GetRealStatus": (c_int, c_void_p, c_int, POINTER(c_double)),
        "fmi2GetBooleanStatus": (c_int, c_void_p, c_int, POINTER(c_int)),
        **_state_signatures("fmi2", "FMUstate", "DeSerialize"),
        **{f"fmi2{io}{t}": (c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(ct))
           for io in ("Get", "Set") for t, ct in (("Real", c_double), ("Integer", c_int),
                                                 ("Boolean", c_int), ("String", c_char_p))},
    }
    _TERMINATED, _LAST_SUCCESSFUL_TIME = 3, 2  # fmi2StatusKind

    @staticmethod
    def _platform() -> str:
        return fmpy.platform

    def count_args(self, n: int) -> tuple:
        """Trailing arguments of a get/set call for ``n`` values (FMI 2: none)."""
        return ()

    def step_arguments(self, tc, hc) -> tuple:
        """Prebuilt ``fmi2DoStep`` arguments around the ``c_double`` objects ``tc``, ``hc``:
        (args, noSetFMUStatePriorToCurrentPoint, terminate flag or None, last time or None)."""
        no_set_prior = c_int(1)
        return (c_void_p(self.handle), tc, hc, no_set_prior), no_set_prior, None, None

    def _instantiate(self, md, logging: bool) -> None:
        logger, alloc, free = _fmi2_callbacks()
        cb = fmi2CallbackFunctions()
        cb.logger, cb.allocateMemory, cb.freeMemory = logger, alloc, free
        cb.componentEnvironment = self._key  # the proxy passes it back: it names the instance
        self._callbacks = cb  # alive as long as the instance
        resources = (Path(self.archive.directory) / "resources").as_uri()
        self.handle = self._fn("fmi2Instantiate")(
            self.name.encode(), 1, md.guid.encode(), resources.encode(), byref(cb), 0, int(logging))
        if not self.handle:
            raise FMUError(f"{self.path}: fmi2Instantiate failed{self.last_log()}")

    def enter_initialization_mode(self, start_time: float = 0.0, stop_time: float | None = None,
                                  tolerance: float | None = None) -> None:
        """``fmi2SetupExperiment`` then ``fmi2EnterInitializationMode``."""
        self._call("fmi2SetupExperiment", tolerance is not None, tolerance or 0.0, start_time,
                   stop_time is not None, stop_time or 0.0, t=start_time)
        self._call("fmi2EnterInitializationMode", t=start_time)

    def do_step(self, t: float, h: float, no_set_prior: bool = True) -> StepOutcome:
        """``fmi2DoStep(t, h)``; Error/Fatal raise, Discard is an outcome."""
        status = self._fn("fmi2DoStep")(self.handle, t, h, int(no_set_prior))
        return self.outcome(status, t, h)

    def outcome(self, status: int, t: float, h: float, terminate: bool = False,
                last: float | None = None) -> StepOutcome:
        """The :class:`StepOutcome` of a doStep from ``t`` over ``h`` that returned ``status``
        (the fast path's raw calls end here too)."""
        if status <= WARNING:
            return StepOutcome(status, False, t + h)
        if status > DISCARD:
            self.check(status, f"fmi2DoStep({t:.9g}, {h:.9g})")
        terminated, reached = c_int(0), c_double(t)
        self._fn("fmi2GetBooleanStatus")(self.handle, self._TERMINATED, byref(terminated))
        if self._fn("fmi2GetRealStatus")(self.handle, self._LAST_SUCCESSFUL_TIME, byref(reached)):
            reached.value = t
        reason = ("FMU requested termination (fmi2Discard, fmi2Terminated)" if terminated.value
                  else "doStep returned fmi2Discard")
        return StepOutcome(status, bool(terminated.value), reached.value, reason)


class Fmi3Instance(Instance):
    """FMI 3.0 Co-Simulation (``fmi3*`` functions)."""

    version = 3
    PREFIX = "fmi3"
    FLOAT64 = "Float64"
    VR_TYPE = ctypes.c_uint32
    C_TYPES = {"Float64": (c_double, "Float64"), "Float32": (ctypes.c_float, "Float32"),
               "Int8": (_c_int8, "Int8"), "UInt8": (_c_uint8, "UInt8"),
               "Int16": (ctypes.c_int16, "Int16"), "UInt16": (ctypes.c_uint16, "UInt16"),
               "Int32": (ctypes.c_int32, "Int32"), "UInt32": (ctypes.c_uint32, "UInt32"),
               "Int64": (ctypes.c_int64, "Int64"), "UInt64": (ctypes.c_uint64, "UInt64"),
               "Enumeration": (ctypes.c_int64, "Int64"), "Boolean": (c_bool, "Boolean"),
               "String": (c_char_p, "String"), "Binary": (None, "Binary")}
    _STATE = "FMUState"
    _DESERIALIZE = "fmi3DeserializeFMUState"
    _SIGNATURES = {
        "fmi3InstantiateCoSimulation": (c_void_p, c_char_p, c_char_p, c_char_p, c_bool, c_bool,
                                        c_bool, c_bool, _u32p, c_size_t, c_void_p, _LOG3_TYPE,
                                        c_void_p),
        "fmi3FreeInstance": (None, c_void_p),
        "fmi3EnterInitializationMode": (c_int, c_void_p, c_bool, c_double, c_double, c_bool, c_double),
        "fmi3ExitInitializationMode": (c_int, c_void_p),
        "fmi3Terminate": (c_int, c_void_p),
        "fmi3Reset": (c_int, c_void_p),
        "fmi3DoStep": (c_int, c_void_p, c_double, c_double, c_bool, POINTER(c_bool),
                       POINTER(c_bool), POINTER(c_bool), POINTER(c_double)),
        **_state_signatures("fmi3", "FMUState", "Deserialize"),
        "fmi3GetBinary": (c_int, c_void_p, _u32p, c_size_t, POINTER(c_size_t), POINTER(c_void_p),
                          c_size_t),
        "fmi3SetBinary": (c_int, c_void_p, _u32p, c_size_t, POINTER(c_size_t), POINTER(c_void_p),
                          c_size_t),
        **{f"fmi3{io}{suffix}": (c_int, c_void_p, _u32p, c_size_t, POINTER(ct), c_size_t)
           for ct, suffix in {v for v in C_TYPES.values() if v[0] is not None}
           for io in ("Get", "Set")},
    }

    @staticmethod
    def _platform() -> str:
        return fmpy.platform_tuple

    def count_args(self, n: int) -> tuple:
        """Trailing arguments of a get/set call for ``n`` values (FMI 3: nValues)."""
        return (c_size_t(n),)

    def step_arguments(self, tc, hc) -> tuple:
        """Prebuilt ``fmi3DoStep`` arguments (see :meth:`Fmi2Instance.step_arguments`)."""
        no_set_prior, event, term, early = c_bool(True), c_bool(), c_bool(), c_bool()
        last = c_double()
        self._step_flags = (event, term, early, last)  # alive as long as the arguments
        args = (c_void_p(self.handle), tc, hc, no_set_prior, byref(event), byref(term),
                byref(early), byref(last))
        return args, no_set_prior, term, last

    def _instantiate(self, md, logging: bool) -> None:
        resources = os.path.join(str(self.archive.directory), "resources") + os.path.sep
        self.handle = self._fn("fmi3InstantiateCoSimulation")(
            self.name.encode(), md.guid.encode(), resources.encode(), False, logging, False, False,
            None, 0, self._key, _fmi3_callback(), None)
        if not self.handle:
            raise FMUError(f"{self.path}: fmi3InstantiateCoSimulation failed{self.last_log()}")

    def enter_initialization_mode(self, start_time: float = 0.0, stop_time: float | None = None,
                                  tolerance: float | None = None) -> None:
        """``fmi3EnterInitializationMode`` with the experiment's times."""
        self._call("fmi3EnterInitializationMode", tolerance is not None, tolerance or 0.0,
                   start_time, stop_time is not None, stop_time or 0.0, t=start_time)

    def do_step(self, t: float, h: float, no_set_prior: bool = True) -> StepOutcome:
        """``fmi3DoStep(t, h)``; Error/Fatal raise, Discard and terminate are outcomes."""
        event, term, early, last = c_bool(), c_bool(), c_bool(), c_double(t + h)
        status = self._fn("fmi3DoStep")(self.handle, t, h, no_set_prior, byref(event), byref(term),
                                        byref(early), byref(last))
        return self.outcome(status, t, h, term.value, last.value)

    def outcome(self, status: int, t: float, h: float, terminate: bool = False,
                last: float | None = None) -> StepOutcome:
        """See :meth:`Fmi2Instance.outcome`; FMI 3 reports ``terminate`` and ``last`` itself."""
        if status > DISCARD:
            self.check(status, f"fmi3DoStep({t:.9g}, {h:.9g})")
        last = t + h if last is None else last
        if status <= WARNING and not terminate:
            return StepOutcome(status, False, last)
        reason = ("FMU requested termination (terminateSimulation)" if terminate
                  else "doStep returned fmi3Discard")
        return StepOutcome(status, bool(terminate), last, reason)

    def _get_binary(self, vrs, n):
        sizes, ptrs = (c_size_t * n)(), (c_void_p * n)()
        self._call("fmi3GetBinary", self._vrs(vrs), len(vrs), sizes, ptrs, n)
        return [ctypes.string_at(p, s) if p else b"" for p, s in zip(ptrs, sizes)]

    def _set_binary(self, vrs, values):
        data = [bytes(v) for v in values]
        bufs = [ctypes.create_string_buffer(d, len(d)) for d in data]
        sizes = (c_size_t * len(data))(*map(len, data))
        ptrs = (c_void_p * len(data))(*[ctypes.addressof(b) for b in bufs])
        self._call("fmi3SetBinary", self._vrs(vrs), len(vrs), sizes, ptrs, len(data))


def instantiate(archive, name: str, *, logging: bool = False) -> Instance:
    """Load and instantiate ``archive``'s Co-Simulation interface (FMI 2 or 3).

    Raises
    ------
    FMUError
        No binary for this platform, a library that does not load, or instantiation failed.
    """
    cls = Fmi2Instance if archive.fmi_version == 2 else Fmi3Instance
    return cls(archive, name, logging=logging)


class _library_dir:
    """Windows resolves an FMU's dependent DLLs from its binaries folder; elsewhere a no-op."""

    def __init__(self, folder: Path):
        self.folder, self.handle = folder, None

    def __enter__(self):
        if hasattr(os, "add_dll_directory"):  # pragma: no cover - Windows
            self.handle = os.add_dll_directory(str(self.folder))

    def __exit__(self, *exc):
        if self.handle is not None:  # pragma: no cover
            self.handle.close()


# -- start values -------------------------------------------------------------------------------
_INTS = {"Integer", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
         "UInt64"}


def convert(var, value, where: str = "start value"):
    """``value`` (a number, bool or string such as ``"true"``, ``"3"``) as ``var``'s Python type,
    or a list for an array variable.

    Raises
    ------
    ConfigError
        The value does not fit the variable's type.
    """
    kind = var.type
    items = value.split() if isinstance(value, str) and var.shape else (
        list(value) if isinstance(value, (list, tuple)) else [value])
    out = []
    for item in items:
        try:
            if kind == "Boolean":
                if isinstance(item, str):
                    if item.strip().lower() not in ("true", "false", "1", "0"):
                        raise ValueError
                    out.append(item.strip().lower() in ("true", "1"))
                else:
                    out.append(bool(item))
            elif kind in _INTS:
                number = float(item) if not isinstance(item, int) else item
                if isinstance(number, float) and not number.is_integer():
                    raise ValueError
                out.append(int(number))
            elif kind == "String":
                out.append(str(item))
            elif kind == "Binary":
                out.append(bytes.fromhex(item) if isinstance(item, str) else bytes(item))
            else:
                out.append(float(item))
        except (TypeError, ValueError, OverflowError):
            expected = ("true/false" if kind == "Boolean" else "an integer" if kind in _INTS
                        else "hex bytes" if kind == "Binary" else "text" if kind == "String"
                        else "a number")
            raise ConfigError(f"{where} for {var.name!r} ({kind}): expected {expected}, got "
                              f"{str(item)[:80]!r}") from None
    if var.shape:
        size = 1
        for d in var.shape:
            size *= d
        if len(out) != size:
            raise ConfigError(f"{where} for {var.name!r}: expected {size} values (shape "
                              f"{'x'.join(map(str, var.shape))}), got {len(out)}")
        return out
    if len(out) != 1:
        raise ConfigError(f"{where} for {var.name!r}: expected one value, got {len(out)}")
    return out[0]


def apply_start(instance: Instance, start: dict) -> None:
    """Set start values and parameters by variable name (before initialisation).

    Values are converted by variable type (:func:`convert`); names must exist (checked by the
    caller, which knows how to suggest the nearest one).
    """
    variables = instance.archive.variables
    for name, value in start.items():
        var = variables[name]
        converted = convert(var, value)
        values = converted if var.shape else [converted]
        instance.set([var.valueReference], values, var.type)
