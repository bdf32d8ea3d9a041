"""FMU block: an FMI 2.0 or FMI 3.0 Co-Simulation FMU as a :class:`~bench.cosim.block.Block`.

Usage::

    plant = FMUBlock("plant", "fmus/quadrotor.fmu", start={"mass_kg": 1.9}, substeps=1)
    System(step_s=1e-3).add(plant)

Everything FMI is :mod:`bench.fmi`: the archive is opened with :func:`bench.fmi.open_fmu`
(bounded, contained extraction), each run instantiates it with :func:`bench.fmi.instantiate`, and
the stepping loop uses :class:`bench.fmi.fast.PortCalls` (prebuilt calls on the block's own
``u``/``y`` memory; one foreign call per tick with the C stepper).  This module holds only what
makes an FMU a block: ports, feedthrough, the run's life cycle and checkpoints.

Ports are FMU variables by name with the FMU's declared unit (``"1"`` when none).  By default
the inputs are every scalar numeric input and the outputs every scalar numeric output; Integer,
Enumeration and Boolean variables are carried as float64 signals.  String and Binary outputs are
not ports; :meth:`FMUBlock.read_native` reads them (``bench fmu run`` writes them to the CSV).

Decisions (ours):

- an unconnected input port takes the FMU's start value (the start given to the block wins);
- ``feedthrough`` is True when a chosen output depends on a chosen input in ``<ModelStructure>``;
  an output without a ``dependencies`` attribute depends on every input (FMI default);
- a doStep returning Discard or asking to terminate ends the run cleanly
  (:class:`~bench.cosim.block.StopSimulation`); the outputs at the end of that step are kept when
  the FMU's last successful time reached the step end;
- Model Exchange-only FMUs are refused: the bench's master is a co-simulation master and
  integrating an ME FMU needs a solver choice the test case would have to make explicit.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.blocks.fmu_build import ensure_fmu, stepper_library
from bench.cosim.block import Block, Port, StopSimulation
from bench.errors import BenchError, ConfigError, FMUError, NonFiniteError, nearest
from bench.fmi import apply_start, convert, instantiate, open_fmu, unit_of
from bench.fmi.fast import PortCalls

#: variable types carried as float64 signals (ports)
NUMERIC_TYPES = {"Real", "Float32", "Float64", "Integer", "Enumeration", "Boolean", "Int8", "UInt8",
                 "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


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

    #: use the C stepper (fmus/common/stepper.c) when the ports allow; tests switch it off to
    #: cover the pure-ctypes path
    use_stepper = True

    def __init__(self, name: str, path: str | os.PathLike, *, inputs: list[str] | None = None,
                 outputs: list[str] | None = None, start: dict | None = None, substeps: int = 1,
                 period_ticks: int = 1, logging: bool = False):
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
        self.logging = bool(logging)
        variables = self.archive.variables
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
        for key, value in start.items():
            v = variables.get(key)
            if v is None:
                raise ConfigError(f"{self.path}: start value for unknown variable {key!r}"
                                  f"{nearest(key, variables)}")
            if v.causality in ("independent", "calculatedParameter") or v.variability == "constant" \
                    or v.initial == "calculated":
                raise ConfigError(f"{self.path}: variable {key!r} ({v.causality}, "
                                  f"{v.variability}, initial={v.initial}) cannot be given a start value")
            convert(v, value, f"{self.path}: start value")  # refused now, not at t = 0
        self.start = start

        def default_of(v):
            value = start.get(v.name, v.start)
            try:
                return float(convert(v, value)) if value is not None else 0.0
            except (ConfigError, TypeError, ValueError):
                return 0.0

        self.inputs = tuple(Port(v.name, unit_of(v), v.description or "", default_of(v))
                            for v in self._in_vars)
        self.outputs = tuple(Port(v.name, unit_of(v), v.description or "") for v in self._out_vars)
        in_names = {v.name for v in self._in_vars}
        self.feedthrough = bool(in_names) and any(
            (self.archive.depends.get(v.name, None) is None)
            or bool(self.archive.depends[v.name] & in_names) for v in self._out_vars)
        super().__init__(name, period_ticks=period_ticks)
        if not self.feedthrough:
            # nothing to refresh in the output pass: the master skips the base no-op
            self.output = Block.output.__get__(self)
        self.u[:] = [p.default for p in self.inputs]
        self.fmu = None  # the bench.fmi instance while running
        self._calls = None
        self._step = None

    @property
    def messages(self):
        """The running instance's last log lines (empty when not running)."""
        return self.fmu.messages if self.fmu is not None else ()

    # -- life cycle ------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        """Instantiate the FMU, apply start values and run its initialisation at ``t0`` [s]."""
        self.terminate()
        self.fmu = instantiate(self.archive, self.name, logging=self.logging)
        apply_start(self.fmu, self.start)
        # inputs are not set here: the master gathers them only after every block is initialised,
        # so the FMU initialises with its input start values; output()/step() then pass them on
        self.fmu.enter_initialization_mode(start_time=t0)
        self.fmu.exit_initialization_mode()
        self._calls = PortCalls(self.fmu, self._in_vars, self.u, self._out_vars, self.y,
                                substeps=self.substeps, feedthrough=self.feedthrough,
                                stepper=stepper_library() if self.use_stepper else None)
        self._step = self._calls.step
        if self._calls.get_outputs():
            self._failed(self._calls.problem(), t0)

    def output(self, t: float) -> None:
        """Feedthrough FMUs: pass the inputs at ``t`` and read the outputs at ``t``."""
        if self._calls.io():
            self._failed(self._calls.problem(), t)

    def step(self, t: float, h: float) -> None:
        """doStep(s) from ``t`` to ``t + h`` [s] with the inputs held."""
        if self._step(t, h):
            self._failed(self._calls.problem(), t + h)

    def advance(self, k0: int, n: int, h: float, out: np.ndarray):
        """Run ``n`` ticks of this block ALONE (inputs held) from tick ``k0`` at step ``h`` [s],
        as a one-block system on the master would, writing each tick's outputs into ``out[i]``.

        For ``bench fmu run``: one foreign call for the whole batch with the C stepper.

        Returns
        -------
        (int, Exception or None)
            Rows written, and what ended the batch early: a :class:`StopSimulation` (the FMU
            asked to stop; when its outputs at the step end are valid they are in :attr:`y`), or
            the error to raise once the rows are written (a NaN output, a failed FMI call);
            ``None`` after ``n`` ticks.
        """
        done, code = self._calls.run(k0, n, h, out)
        if code == 0:
            return done, None
        t = (k0 + done + 1) * h
        if code == -2:
            return done, self.nonfinite(t)
        try:
            self._failed(self._calls.problem(), t)
        except (StopSimulation, BenchError) as stop:  # the rows before it are still to be written
            return done, stop
        return done, None  # pragma: no cover - a problem always raises

    def nonfinite(self, t: float) -> NonFiniteError | None:
        """The master's error for a NaN/Inf in :attr:`y` at ``t`` [s], or ``None``."""
        bad = np.flatnonzero(~np.isfinite(self.y))
        if not bad.size:
            return None
        i = int(bad[0])
        return NonFiniteError(f"non-finite value {self.y[i]} at t = {t:.6g} s in "
                              f"{self.name}.{self.outputs[i].name} [{self.outputs[i].unit}]; "
                              "run stopped")

    def _failed(self, problem, end: float) -> None:
        """A tick's calls stopped: raise the FMU's error, or end the run on Discard/terminate."""
        fmu = self.fmu
        if problem.call != "doStep":
            fmu.check(problem.status, f"{problem.call} of block {self.name!r}", end)
        outcome = fmu.outcome(problem.status, problem.t, problem.h, problem.terminate,
                              problem.last_successful_time)
        if outcome.completed:  # a warning in a sub-step: nothing to stop
            return
        step_end = problem.t + problem.h
        reached = _close(outcome.last_successful_time, step_end)
        valid = reached and _close(step_end, end)
        if valid and self._calls.get_outputs():
            valid = False
        raise StopSimulation(f"{outcome.reason} at t = "
                             f"{step_end if reached else problem.t:.6g} s{fmu.last_log()}",
                             final_outputs_valid=valid)

    def terminate(self) -> None:
        """Terminate and free the FMU instance (safe to call more than once)."""
        fmu, self.fmu = self.fmu, None
        self._calls = self._step = None  # their function pointers die with the library
        if fmu is None:
            return
        with fmu:  # terminate (errors after a failure are expected), then free
            pass

    # -- checkpoints ---------------------------------------------------------------------
    @property
    def can_get_state(self) -> bool:
        """The FMU declares ``canGetAndSetFMUState`` (checkpoints with :meth:`get_state`)."""
        return bool(self.archive.md.coSimulation.canGetAndSetFMUstate)

    def get_state(self):
        """Snapshot of the FMU state (``None`` if the FMU cannot get/set its state)."""
        if not self.can_get_state or self.fmu is None:
            return None
        state = self.fmu.get_state()
        self._calls.allow_rollback()  # the importer may now roll back
        return _Snapshot(state, self.y.copy())

    def set_state(self, state) -> None:
        """Restore a snapshot from :meth:`get_state` (outputs included)."""
        if not isinstance(state, _Snapshot):
            raise FMUError(f"block {self.name!r}: not an FMU state snapshot: {type(state).__name__}")
        if self.fmu is None:
            raise FMUError(f"block {self.name!r}: the FMU is not running")
        self.fmu.set_state(state.handle)
        self.y[:] = state.y

    # -- native values -------------------------------------------------------------------
    def read_native(self, names: list[str]) -> list:
        """Current values of ``names`` in their FMI types (str, bytes, bool, int, float)."""
        variables = self.archive.variables
        return [self.fmu.get([variables[n].valueReference], variables[n].type)[0] for n in names]


@dataclass
class _Snapshot:
    handle: object
    y: np.ndarray
