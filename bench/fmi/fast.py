"""Prebuilt FMI calls for a block's ports, and the C stepper: the hot path of an FMU block.

Usage::

    calls = PortCalls(instance, in_vars, u, out_vars, y, substeps=1, feedthrough=False)
    if calls.step(t, h):              # set inputs, doStep(s), get outputs; 0 when all went well
        problem = calls.problem()     # which call, its status, the doStep's outcome
    if calls.io():                    # feedthrough output pass: set inputs, get outputs
        ...

fmpy's wrappers build ctypes arrays and convert every argument on every call.  Here every
argument is prebuilt once: value-reference arrays, the instance as ``c_void_p``, counts as
``c_size_t``, time and step as ``c_double`` objects updated in place, and the block's ``u``/``y``
memory passed directly where the ports are a contiguous float64 run -- the functions are fresh
foreign-function objects without ``argtypes``, so a call converts nothing.  When every port is
float64 and a C compiler is present, ``fmus/common/stepper.c`` does set-inputs + doStep(s) +
get-outputs in ONE foreign call per tick.

Decisions (ours):

- warnings pass (the FMU's log keeps the message); anything else stops the tick and is
  reported by :meth:`PortCalls.problem` for the block to act on;
- sub-steps start at ``t + i * h / n`` (offsets from ``t``, never an accumulated sum);
- the C stepper is compiled by the caller (``bench.blocks.fmu_build.stepper_library``, once per
  source version); without a compiler the ctypes path is used (three raw calls per tick).
"""

from __future__ import annotations

import ctypes
from ctypes import c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass

import numpy as np

from bench.fmi.instance import Instance

_PROTO = ctypes.CFUNCTYPE(c_int)
_DOUBLE_P = ctypes.POINTER(c_double)


def raw(function) -> object:
    """A foreign function object without argument conversion for the C function ``function``."""
    return _PROTO(ctypes.cast(function, c_void_p).value)


@dataclass(frozen=True)
class Problem:
    """Why a tick's calls stopped.

    Attributes
    ----------
    call : str
        ``"set inputs"``, ``"doStep"`` or ``"get outputs"``.
    status : int
        FMI status of that call (0 or 1 for a doStep that asked to terminate).
    t, h : float
        Start and length of the failing doStep [s] (for set/get: the tick's time and step).
    terminate : bool
        FMI 3 ``terminateSimulation`` from that doStep.
    last_successful_time : float or None
        FMI 3 ``lastSuccessfulTime`` from that doStep.
    """

    call: str
    status: int
    t: float
    h: float
    terminate: bool = False
    last_successful_time: float | None = None


@dataclass
class _Group:
    """Port variables of one C type: value references and a value buffer, allocated once."""

    ctype: type
    suffix: str
    vrs: object
    values: object
    ports: np.ndarray  # port indices in u or y
    direct: bool = False  # the ports are a contiguous float64 run: pass the u/y memory itself


def _groups(instance: Instance, variables) -> list[_Group]:
    """Group the port variables (port i = variables[i]) by the C type of their get/set call."""
    by_suffix: dict[str, tuple[type, list[int]]] = {}
    for i, v in enumerate(variables):
        ctype, suffix = instance.C_TYPES[v.type]
        by_suffix.setdefault(suffix, (ctype, []))[1].append(i)
    groups = []
    for suffix, (ctype, idx) in by_suffix.items():
        vrs = (instance.VR_TYPE * len(idx))(*[variables[i].valueReference for i in idx])
        ports = np.asarray(idx, dtype=np.intp)
        direct = ctype is c_double and np.array_equal(ports, np.arange(idx[0], idx[0] + len(idx)))
        groups.append(_Group(ctype, suffix, vrs, (ctype * len(idx))(), ports, direct))
    return groups


class _Stepper(ctypes.Structure):
    """Mirror of ``Stepper`` in ``fmus/common/stepper.c`` (same field order)."""

    _fields_ = [("inst", c_void_p), ("set", c_void_p), ("get", c_void_p), ("do_step", c_void_p),
                ("vr_in", c_void_p), ("u", c_void_p), ("n_in", c_size_t),
                ("vr_out", c_void_p), ("y", c_void_p), ("n_out", c_size_t),
                ("version", c_int), ("no_set_prior", c_int), ("substeps", c_int),
                ("failed", c_int), ("terminate", c_int), ("last_t", c_double),
                ("last_h", c_double), ("last_successful", c_double), ("status", c_int),
                ("bad_output", c_int)]


_stepper_libs: dict[str, ctypes.CDLL] = {}


def _load_stepper(path) -> ctypes.CDLL:
    """The compiled ``stepper.c`` at ``path``, loaded once per process."""
    lib = _stepper_libs.get(str(path))
    if lib is None:
        lib = _stepper_libs[str(path)] = ctypes.CDLL(str(path))
    return lib


_CALLS = ("set inputs", "doStep", "get outputs")


class PortCalls:
    """Prebuilt calls moving a block's ``u``/``y`` through one FMU instance.

    Parameters
    ----------
    instance : bench.fmi.instance.Instance
        An instantiated FMU.
    in_vars, out_vars : list
        fmpy variables of the input and output ports, in port order.
    u, y : ndarray of float64
        The block's input and output memory (not rebound while these calls live).
    substeps : int
        doStep calls per :meth:`step`.
    feedthrough : bool
        Inputs are set by :meth:`io` in the output pass, so :meth:`step` does not set them.
    stepper : path, optional
        The compiled ``fmus/common/stepper.c`` (``bench.blocks.fmu_build.stepper_library``); used
        when the ports allow it.  ``None``: the ctypes path.

    Attributes
    ----------
    step : callable(t, h) -> int
        Set inputs (unless ``feedthrough``), doStep(s) from ``t`` over ``h`` [s], get outputs;
        0 when every call succeeded (warnings pass), else see :meth:`problem`.
    io : callable() -> int
        Set inputs and get outputs (a feedthrough block's output pass); 0 or see :meth:`problem`.
    accelerated : bool
        The C stepper is in use.
    """

    def __init__(self, instance: Instance, in_vars, u: np.ndarray, out_vars, y: np.ndarray, *,
                 substeps: int = 1, feedthrough: bool = False, stepper=None):
        self.instance = instance
        self._failure: Problem | None = None
        prefix = instance.PREFIX
        dll = instance.dll
        inst = c_void_p(instance.handle)
        self._in_groups, self._out_groups = _groups(instance, in_vars), _groups(instance, out_vars)

        def calls(groups, kind, base):
            out = []
            for g in groups:
                fn = raw(getattr(dll, f"{prefix}{kind}{g.suffix}"))
                if g.direct:
                    buf, view = ctypes.cast(base + 8 * int(g.ports[0]), _DOUBLE_P), None
                else:
                    buf, view = g.values, np.ctypeslib.as_array(g.values)
                n = c_size_t(len(g.vrs))
                out.append((fn, (inst, g.vrs, n, buf, *instance.count_args(len(g.vrs))), view, g.ports))
            return out

        self._u, self._y = u, y
        self._setters = calls(self._in_groups, "Set", u.ctypes.data)
        self._getters = calls(self._out_groups, "Get", y.ctypes.data)
        self._tc, self._hc = c_double(0.0), c_double(0.0)
        self._step_args, self._no_set_prior, self._term, self._last = \
            instance.step_arguments(self._tc, self._hc)
        self._do_step = raw(getattr(dll, f"{prefix}DoStep"))
        self.substeps = int(substeps)
        self.feedthrough = bool(feedthrough)
        float64 = instance.FLOAT64
        simple = all(len(gs) <= 1 and all(g.direct and g.suffix == float64 for g in gs)
                     for gs in (self._in_groups, self._out_groups))
        lib = _load_stepper(stepper) if simple and stepper is not None else None
        self.accelerated = lib is not None
        if lib is not None:
            self._bind_stepper(lib, dll, inst, prefix, float64)
        else:
            self.step, self.io = self._step_ctypes, self._io_ctypes

    # -- the C stepper ---------------------------------------------------------------------------
    def _bind_stepper(self, lib, dll, inst, prefix, float64) -> None:
        S = _Stepper()
        S.inst = inst.value
        addr = lambda name: ctypes.cast(getattr(dll, name), c_void_p).value  # noqa: E731
        S.set, S.get = addr(f"{prefix}Set{float64}"), addr(f"{prefix}Get{float64}")
        S.do_step = addr(f"{prefix}DoStep")
        for side, groups, base in (("in", self._in_groups, self._u.ctypes.data),
                                   ("out", self._out_groups, self._y.ctypes.data)):
            if groups:
                g = groups[0]
                setattr(S, f"vr_{side}", ctypes.addressof(g.vrs))
                setattr(S, "u" if side == "in" else "y", base + 8 * int(g.ports[0]))
                setattr(S, f"n_{side}", len(g.vrs))
        S.version, S.no_set_prior, S.substeps = self.instance.version, 1, self.substeps
        self._stepper, sp = S, ctypes.byref(S)
        fn, io_fn = raw(lib.bench_step), raw(lib.bench_io)
        tc, hc, with_inputs = self._tc, self._hc, c_int(0 if self.feedthrough else 1)

        def step(t, h, tc=tc, hc=hc, fn=fn, sp=sp, w=with_inputs):
            tc.value = t
            hc.value = h
            return fn(sp, tc, hc, w)  # -1: the FMU asked to terminate

        self.step = step
        self.io = lambda: io_fn(sp)
        self._sp = sp
        self._run_c = raw(lib.bench_run)

    # -- many ticks at once ----------------------------------------------------------------------
    def run(self, k0: int, n: int, h: float, out: np.ndarray) -> tuple[int, int]:
        """``n`` ticks of a block alone with its inputs held, from tick ``k0`` (``t = k * h``):
        each tick :attr:`step` (and :attr:`io` for a feedthrough block), then ``y`` is checked
        finite and copied into ``out[i]`` (``out``: float64, C-contiguous, ``n`` x outputs).

        Returns
        -------
        (int, int)
            Rows written, and 0 (all ``n`` ticks), -2 (a non-finite output: :attr:`bad_output`
            is its index) or a non-zero step/io code (see :meth:`problem`).
        """
        if self.accelerated:
            done = ctypes.c_long(0)
            code = self._run_c(self._sp, ctypes.c_long(k0), ctypes.c_long(n), c_double(h),
                               c_int(int(self.feedthrough)), c_void_p(out.ctypes.data),
                               ctypes.byref(done))
            self.bad_output = self._stepper.bad_output
            return done.value, code
        step, io, y, isfinite = self.step, self.io, self._y, np.isfinite
        for i in range(n):
            code = step((k0 + i) * h, h) or (self.feedthrough and io())
            if code:
                return i, code
            if not isfinite(y).all():
                self.bad_output = int(np.flatnonzero(~isfinite(y))[0])
                return i, -2
            out[i] = y
        return n, 0

    # -- the ctypes path -------------------------------------------------------------------------
    def set_inputs(self) -> int:
        """Set every input port; 0, or the first status > Warning (see :meth:`problem`)."""
        u = self._u
        for fn, args, view, ports in self._setters:
            if view is not None:
                view[:] = u[ports]
            status = fn(*args)
            if status > 1:
                self._failure = Problem("set inputs", status, self._tc.value, self._hc.value)
                return status
        return 0

    def get_outputs(self) -> int:
        """Read every output port into ``y``; 0, or the first status > Warning."""
        y = self._y
        for fn, args, view, ports in self._getters:
            status = fn(*args)
            if status > 1:
                self._failure = Problem("get outputs", status, self._tc.value, self._hc.value)
                return status
            if view is not None:
                y[ports] = view
        return 0

    def _step_ctypes(self, t: float, h: float) -> int:
        tc, hc = self._tc, self._hc
        tc.value, hc.value = t, h
        if not self.feedthrough and self.set_inputs():
            return 1
        do_step, args, term, n = self._do_step, self._step_args, self._term, self.substeps
        hs = hc.value = h / n
        for i in range(n):
            tc.value = ti = t + i * hs
            status = do_step(*args)
            if status > 1 or (term is not None and term.value):
                self._failure = Problem("doStep", status, ti, hs, bool(term is not None and term.value),
                                        self._last.value if self._last is not None else None)
                return 1
        tc.value, hc.value = t, h
        return self.get_outputs()

    def _io_ctypes(self) -> int:
        return self.set_inputs() or self.get_outputs()

    # -- after a non-zero step/io ------------------------------------------------------------------
    def problem(self) -> Problem:
        """What stopped the last :attr:`step` / :attr:`io` that returned non-zero."""
        if self.accelerated:
            S = self._stepper
            call = _CALLS[S.failed - 1] if 1 <= S.failed <= 3 else "doStep"
            status = S.status
            if call == "doStep":
                return Problem(call, status, S.last_t, S.last_h, bool(S.terminate), S.last_successful)
            return Problem(call, status, self._tc.value, self._hc.value)
        return self._failure

    def allow_rollback(self) -> None:
        """From now on doStep is told the importer may restore an earlier state."""
        self._no_set_prior.value = False
        if self.accelerated:
            self._stepper.no_set_prior = 0
