"""The co-simulation master: integer tick clock, multi-rate Gauss-Seidel stepping.

Time is ``t = k * h`` for integer ``k`` (never accumulated: summing floats drifts and breaks FMUs
that check ``currentCommunicationPoint``).  Every block output lives in one float64 buffer ``Y``;
``block.y`` is a view into it.  A block's inputs are copied in from precomputed buffer indices
(one scalar copy, or one ``ndarray.take``), or, for blocks that declare ``input_views`` and whose
sources sit side by side, ``block.u`` *is* a view into the buffer and nothing is copied.  The
stepping loop does no name lookups and no allocation; the schedule of due blocks is tabulated
over one hyperperiod.

One tick (see :mod:`bench.cosim.block` for the block side):
output pass in Gauss-Seidel order → NaN/Inf check → observers see ``Y`` at ``t`` → step pass →
``k += 1``.  A block with ``period_ticks = p`` is due when ``k % p == 0`` and steps by ``p * h``;
its outputs are held in between (zero-order hold).  Every step integrates the inputs *at t*: a
block that reads a source placed after it in the order gathers its inputs again before stepping.
Blocks marked ``stateless`` are not stepped.

A system is run by one master at a time (the master rebinds the blocks' ``y`` and some ``u``).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from bench.cosim.block import Block, StopSimulation
from bench.cosim.system import System
from bench.errors import BenchError, NonFiniteError, SimulationError


#: longest hyperperiod [ticks] tabulated in advance (beyond it, due blocks are found per tick)
_MAX_SCHEDULE = 100_000


class _Entry(NamedTuple):
    """What the stepping loop needs of one block, resolved once (no attribute lookups per tick)."""

    block: Block
    n_in: int          # number of inputs to copy in (0: none, or u is a view into the buffer)
    i0: int            # buffer index of the only input (n_in == 1), else -1
    idx: np.ndarray    # buffer indices of all inputs
    u: np.ndarray      # the block's input array (filled in place)
    output: object     # bound output(t)
    step: object       # bound step(t, h)
    h: float           # the block's own step: period_ticks * master step [s]
    regather: bool     # gather inputs again before step (a source comes later in the order)


class Observer:
    """Sees the signal buffer every tick (recorder, in-memory history, progress bar).

    ``start`` is called once after initialisation, ``tick`` after each output pass (``Y`` holds
    every output at ``t``; do not modify it), ``finish`` once at the end, also after an error.
    """

    def start(self, master: "Master") -> None: ...

    def tick(self, k: int, t: float, Y: np.ndarray) -> None: ...

    def finish(self, result: "RunResult | None") -> None: ...


@dataclass
class RunResult:
    """Outcome of :meth:`Master.run`.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Time of every recorded tick [s] (empty when ``history=False``).
    signals : ndarray, shape (n_signals, n)
        Every output at every tick (rows are signals, python-control's convention).
    names : list of str
        ``block.port`` of each row of ``signals``.
    units : list of str
        Unit of each row.
    stop_time : float
        Time the run ended [s].
    stopped_by : str or None
        Block that asked to terminate (FMU ``terminateSimulation``), if any.
    stop_reason : str or None
        Its reason.
    wall_s : float
        Wall-clock time of the stepping loop [s].
    """

    time: np.ndarray
    signals: np.ndarray
    names: list[str]
    units: list[str]
    stop_time: float
    ticks: int
    stopped_by: str | None = None
    stop_reason: str | None = None
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)

    def __getitem__(self, address: str) -> np.ndarray:
        """The history of ``"block.port"``."""
        try:
            return self.signals[self.names.index(address)]
        except ValueError:
            raise KeyError(f"no signal {address!r}; signals: {', '.join(self.names)}") from None

    def write_csv(self, out) -> None:
        """Write ``time`` and one column per signal (``block.port``) as CSV.

        Parameters
        ----------
        out : path or text stream
            Numbers are written in Python's shortest round-trip form (``repr``), so reading the
            file back gives the same float64 values.
        """
        import csv

        def write(fh):
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["time", *self.names])
            rows = np.vstack([self.time, self.signals]).T.tolist() if self.time.size else []
            w.writerows([repr(v) for v in row] for row in rows)

        if hasattr(out, "write"):
            write(out)
        else:
            with open(out, "w", newline="", encoding="utf-8") as fh:
                write(fh)

    @property
    def realtime_factor(self) -> float:
        return self.stop_time / self.wall_s if self.wall_s > 0 else math.inf


class Master:
    """Runs a validated :class:`System`.

    Parameters
    ----------
    system : System
        The blocks and connections; validated here (all problems at once).
    """

    def __init__(self, system: System):
        self.system = system
        self.h = float(system.step_s)
        self.order: list[Block] = system.validate()
        blocks = self.order
        # one buffer for all outputs; each block's y is a view into it.  Laid out in declaration
        # order (not execution order) so that histories and CSV columns read as the file does
        declared = list(system.blocks.values())
        sizes = [len(b.outputs) for b in declared]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        n_out = int(offsets[-1])
        # unconnected inputs with a default read from constant slots after the outputs
        driven = {(c.dst_block, c.dst_port) for c in system.connections}
        defaults = [(b.name, p.name, p.default) for b in blocks for p in b.inputs
                    if (b.name, p.name) not in driven]
        self._buffer = np.zeros(n_out + len(defaults))
        self.Y = self._buffer[:n_out]
        self.names: list[str] = []
        self.units: list[str] = []
        self.offset: dict[str, int] = {}
        for b, off, n in zip(declared, offsets[:-1], sizes):
            old = b.y
            b.y = self.Y[off:off + n]
            b.y[:] = old
            self.offset[b.name] = int(off)
            self.names += [f"{b.name}.{p.name}" for p in b.outputs]
            self.units += [p.unit for p in b.outputs]
        src_index = {}
        for b in blocks:
            for i, p in enumerate(b.outputs):
                src_index[(b.name, p.name)] = self.offset[b.name] + i
        for j, (bname, pname, value) in enumerate(defaults):
            self._buffer[n_out + j] = value
            src_index[("", f"{bname}.{pname}")] = n_out + j
        self.gather: dict[str, np.ndarray] = {}
        for b in blocks:
            idx = np.zeros(len(b.inputs), dtype=np.intp)
            for i, p in enumerate(b.inputs):
                idx[i] = src_index.get(("", f"{b.name}.{p.name}"), -1)
            for c in system.connections:
                if c.dst_block == b.name:
                    idx[b.input_index(c.dst_port)] = src_index[(c.src_block, c.src_port)]
            self.gather[b.name] = idx
        # a block whose input comes from a block at or after it in the order read that input
        # before the source refreshed it at t; such blocks gather again before their step so the
        # step always integrates the inputs at t (else a non-feedthrough plant would lag a tick)
        pos = {b.name: i for i, b in enumerate(blocks)}
        late = {c.dst_block for c in system.connections if pos[c.src_block] >= pos[c.dst_block]}
        self._entries = {}
        for b in blocks:
            idx = self.gather[b.name]
            n_in = int(idx.size)
            if n_in and b.input_views and np.array_equal(idx, np.arange(idx[0], idx[0] + n_in)):
                # the inputs sit side by side in the buffer: read them in place, copy nothing
                b.u = self._buffer[int(idx[0]):int(idx[0]) + n_in]
                n_in = 0
            self._entries[b.name] = _Entry(b, n_in, int(idx[0]) if n_in == 1 else -1, idx, b.u,
                                           b.output, b.step, b.period_ticks * self.h,
                                           b.name in late and n_in > 0)
        # schedule over one hyperperiod: which blocks are due at k mod L, in Gauss-Seidel order
        periods = [b.period_ticks for b in blocks]
        self.hyperperiod = math.lcm(*periods) if blocks else 1
        if self.hyperperiod > _MAX_SCHEDULE:  # co-prime periods: fall back to testing each tick
            self.schedule = None
        else:
            self.schedule = [self._due(r) for r in range(self.hyperperiod)]

    def _due(self, k: int) -> tuple[tuple, tuple]:
        """Entries due at tick ``k``: (all of them, those with a step to take)."""
        due = tuple(e for e in self._entries.values() if k % e.block.period_ticks == 0)
        return due, tuple(e for e in due if not e.block.stateless)

    def index(self, address: str) -> int:
        """Position of ``"block.port"`` in the signal buffer."""
        return self.names.index(address)

    def run(self, stop_time: float, *, start_time: float = 0.0, history: bool = True,
            observers: list[Observer] | tuple = (), pacer=None) -> RunResult:
        """Simulate from ``start_time`` to ``stop_time`` [s].

        Parameters
        ----------
        stop_time : float
            End time [s]; must lie on the tick grid (within 1e-6 of a tick).
        start_time : float
            Start time [s], on the tick grid.
        history : bool
            Keep every output at every tick in memory (``RunResult.signals``).
        observers : sequence of Observer
            Called every tick (e.g. the MCAP recorder).
        pacer : callable(k, t), optional
            Called at the start of every tick, before the output pass: a real-time loop (HIL) waits
            for the tick's deadline here.  ``None`` runs as fast as possible.

        Returns
        -------
        RunResult
            Ends early, normally, when a block raises :class:`StopSimulation` (``stopped_by``).

        Raises
        ------
        NonFiniteError
            A block output became NaN/Inf (names the time, block and port).
        SimulationError
            A stop or start time off the tick grid.
        """
        h = self.h
        k0, N = self._ticks(start_time, stop_time)
        Y, buf = self.Y, self._buffer
        hist = np.empty((N + 1, Y.size)) if history else None
        sched, L, due_at = self.schedule, self.hyperperiod, self._due
        # NaN/Inf anywhere makes the dot product non-finite; cheaper than Y.sum() on small arrays
        take, isfinite, ydot, ones = buf.take, math.isfinite, Y.dot, np.ones(Y.size)
        stopped_by = reason = None
        k = 0
        result = None
        try:
            for b in self.order:
                b.initialize(start_time)
            self._output_pass(self._entries.values(), start_time)
            for ob in observers:
                ob.start(self)
            wall0 = _time.perf_counter()
            blk = e = None  # the block being called, to name it if it fails with a plain bug
            try:
                while True:
                    kk = k0 + k
                    t = kk * h  # never accumulated (FMUs check currentCommunicationPoint)
                    if pacer is not None:
                        pacer(kk, t)
                    due, stepping = sched[kk % L] if sched is not None else due_at(kk)
                    # output pass, Gauss-Seidel order (tuple unpacking: the cheapest field access)
                    for blk, n, i0, idx, u, output, _, _, _ in due:
                        if n == 1:
                            u[0] = buf[i0]
                        elif n:
                            take(idx, out=u)
                        output(t)
                    blk = None
                    if not isfinite(ydot(ones)):
                        self._raise_nonfinite(t)
                    if hist is not None:
                        hist[k] = Y
                    for ob in observers:
                        ob.tick(kk, t, Y)
                    if k == N:
                        break
                    try:
                        for e in stepping:  # step pass: each due block advances by its own step
                            _, _, _, idx, u, _, step, hb, regather = e
                            if regather:
                                take(idx, out=u)
                            step(t, hb)
                        e = None
                    except StopSimulation as stop:
                        stopped_by, reason = e.block.name, stop.reason
                        valid = stop.final_outputs_valid
                        # the others still advance to t + h, so the final outputs are consistent
                        for e in stepping[stepping.index(e) + 1:]:
                            try:
                                if e.regather:
                                    take(e.idx, out=e.u)
                                e.step(t, e.h)
                            except StopSimulation:
                                pass
                        e = None
                        if valid:
                            k += 1
                            kk = k0 + k
                            t = kk * h
                            self._output_pass((sched[kk % L] if sched is not None else due_at(kk))[0], t)
                            if not isfinite(ydot(ones)):
                                self._raise_nonfinite(t)
                            if hist is not None:
                                hist[k] = Y
                            for ob in observers:
                                ob.tick(kk, t, Y)
                        break
                    k += 1
            except StopSimulation as stop:  # raised from an output (a HIL link giving up, ...)
                if blk is None:
                    raise SimulationError(f"t = {(k0 + k) * h:.6g} s: StopSimulation raised "
                                          f"outside a block ({stop.reason})") from stop
                # tick k is incomplete: the run ends with the last whole tick
                stopped_by, reason = blk.name, stop.reason
                k -= 1
            except BenchError:
                raise
            except Exception as exc:  # a bug in a block: say which block, when, and what
                what = (f"block {blk.name!r} output" if blk is not None
                        else f"block {e.block.name!r} step" if e is not None else "an observer")
                raise SimulationError(f"t = {(k0 + k) * h:.6g} s: {what} failed: "
                                      f"{type(exc).__name__}: {exc}") from exc
            wall = _time.perf_counter() - wall0
            n = k + 1  # rows recorded (0 when the very first output pass asked to stop)
            time_arr = (k0 + np.arange(n)) * h if history else np.empty(0)
            sig = hist[:n].T.copy() if hist is not None else np.empty((Y.size, 0))
            result = RunResult(time_arr, sig, list(self.names), list(self.units),
                               stop_time=(k0 + max(k, 0)) * h, ticks=max(k, 0),
                               stopped_by=stopped_by,
                               stop_reason=reason, wall_s=wall)
            return result
        finally:
            for ob in observers:
                try:
                    ob.finish(result)
                except Exception:  # an observer failing at the end must not mask the real error
                    if result is not None:
                        raise
            for b in self.order:
                b.terminate()

    def _ticks(self, start_time: float, stop_time: float) -> tuple[int, int]:
        """First tick and number of ticks for a run; both times must be on the tick grid."""
        h = self.h
        for name, value in (("start time", start_time), ("stop time", stop_time)):
            ticks = value / h
            if not math.isfinite(ticks) or abs(ticks - round(ticks)) > 1e-6 * max(1.0, abs(ticks)):
                raise SimulationError(f"{name} {value:g} s is not a whole number of {h:g} s steps")
        k0, k1 = round(start_time / h), round(stop_time / h)
        if k1 < k0:
            raise SimulationError(f"stop time {stop_time:g} s is before the start time "
                                  f"{start_time:g} s")
        return k0, k1 - k0

    def _output_pass(self, entries, t: float) -> None:
        buf = self._buffer
        for e in entries:
            if e.n_in:
                buf.take(e.idx, out=e.u)
            e.output(t)

    def _raise_nonfinite(self, t: float) -> None:
        bad = np.flatnonzero(~np.isfinite(self.Y))
        if not bad.size:  # finite values whose sum overflowed: nothing to stop for
            return
        i = int(bad[0])
        raise NonFiniteError(f"non-finite value {self.Y[i]} at t = {t:.6g} s in {self.names[i]} "
                             f"[{self.units[i]}]; run stopped")


def simulate(system: System, stop_time: float, **kwargs) -> RunResult:
    """Validate ``system``, run it to ``stop_time`` [s] and return the :class:`RunResult`."""
    return Master(system).run(stop_time, **kwargs)
