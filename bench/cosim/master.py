"""The co-simulation master: integer tick clock, multi-rate Gauss-Seidel stepping.

Usage::

    from bench.cosim.master import Master, simulate
    result = Master(system).run(5.0)              # 5 s of simulated time, from t = 0
    result["lag.y"]                               # one output at every tick (its port's unit)
    result.write_csv("run.csv")                   # or simulate(system, 5.0)

Time is ``t = k * h`` for integer ``k`` (never accumulated: summing floats drifts and breaks FMUs
that check ``currentCommunicationPoint``).  Every block output lives in one float64 buffer ``Y``;
``block.y`` is a view into it.  A block's inputs are copied in from precomputed buffer indices
(one scalar copy, or one ``ndarray.take``), or, for blocks that declare ``input_views`` and whose
sources sit side by side, ``block.u`` *is* a view into the buffer and nothing is copied.  The
stepping loop does no name lookups and no allocation; the schedule of due blocks is tabulated
over one hyperperiod.

One tick (see :mod:`bench.cosim.block` for the block side):
publish held outputs → output pass in Gauss-Seidel order → NaN/Inf check → observers see ``Y`` at
``t`` → step pass → ``k += 1``.  A block with ``period_ticks = p`` is due when ``k % p == 0`` and
steps by ``p * h``; its outputs are held in between (zero-order hold).  For a block without
feedthrough and p > 1 the value its step at tick k computes (the output at ``t + p*h``) is
published at tick k + p, when the block is next due -- never earlier (the master gives such a
block a private ``y``).  Every step integrates the inputs *at t*: blocks without feedthrough copy
their inputs just before the step pass, a feedthrough block whose source comes later in the order
copies again, and the step pass runs a block that reads its inputs in place (``input_views``)
before the blocks that write what it reads.  Blocks marked ``stateless`` are not stepped, and a
block whose ``output`` is :meth:`Block.output` is not called in the output pass.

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
#: up to this many driven inputs are copied one by one (cheaper than ndarray.take below ~5)
_MAX_SCALAR_COPIES = 4


class _Entry(NamedTuple):
    """What the stepping loop needs of one block, resolved once (no attribute lookups per tick)."""

    block: Block
    gather: tuple | None   # (buffer indices or None, destination of u, scalar copies), or None
    output: object         # bound output(t), or None when there is nothing to refresh
    step: object           # bound step(t, h)
    h: float               # the block's own step: period_ticks * master step [s]
    private: np.ndarray | None  # the block's own y while the master holds its outputs (ZOH)


def _publishing(output, dst: np.ndarray, src: np.ndarray):
    """``output`` of a zero-order-hold block, then its (private) outputs copied to the buffer."""
    def call(t):
        output(t)
        dst[:] = src
    return call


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
        """Simulated time per wall-clock time of the stepping loop (``inf`` for an instant run)."""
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
        self._plan(blocks, src_index, n_out)
        # schedule over one hyperperiod: which blocks are due at k mod L, in Gauss-Seidel order
        periods = [b.period_ticks for b in blocks]
        self.hyperperiod = math.lcm(*periods) if blocks else 1
        if self.hyperperiod > _MAX_SCHEDULE:  # co-prime periods: fall back to testing each tick
            self.schedule = None
        else:
            self.schedule = [self._due(r) for r in range(self.hyperperiod)]

    def _plan(self, blocks: list[Block], src_index: dict, n_out: int) -> None:
        """Resolve, once, what each block needs per tick (no lookups or allocation in the loop).

        * inputs: only those driven by another block are copied per tick (unconnected inputs read
          constant default slots, copied once by the first output pass); a feedthrough block
          gathers in the output pass (and again before the step pass when a source comes later in
          the order), a block without feedthrough only before the step pass (its outputs at t
          cannot depend on its inputs at t, and every source is at t by then);
        * ``input_views``: ``u`` is a view into the buffer when the inputs sit side by side and no
          stepping block could overwrite them before this block's step reads them (the step pass
          runs such a block before its sources; where that is impossible it copies instead);
        * zero-order hold: a block without feedthrough and ``period_ticks = p > 1`` steps into a
          private ``y``; the master publishes it at the next due tick, so ticks k+1 .. k+p-1 still
          see the value of tick k (docs/design.md: ZOH between updates).  p = 1 blocks write in place;
        * a block whose ``output`` is :meth:`Block.output` (nothing to refresh) is not called.
        """
        import heapq

        pos = {b.name: i for i, b in enumerate(blocks)}
        consts = set(range(n_out, self._buffer.size))
        owner = {}
        for b in blocks:
            off = self.offset[b.name]
            for i in range(len(b.outputs)):
                owner[off + i] = b
            if b.stateless and not b.inputs and getattr(b.output, "__func__", None) is Block.output:
                # set by initialize and never refreshed (a Constant): copied once, like a default
                consts.update(range(off, off + len(b.outputs)))
        stepping = [b for b in blocks if not b.stateless]
        self._zoh = {b.name: np.zeros(len(b.outputs)) for b in stepping
                     if not b.feedthrough and b.period_ticks > 1 and len(b.outputs)}
        writers = {b.name for b in stepping if b.name not in self._zoh}  # steps may write Y
        # view candidates and the stepping blocks that must step after them (their sources)
        view_src: dict[str, set[str]] = {}
        for b in blocks:
            idx = self.gather[b.name]
            if idx.size and b.input_views and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
                view_src[b.name] = {owner[int(i)].name for i in idx if int(i) in owner} & writers
        while True:  # order the step pass: a view reader before the writers it reads
            after = {b.name: set() for b in stepping}  # name -> blocks that must step first
            for name, srcs in view_src.items():
                if name in after:
                    for src in srcs:
                        after[src].add(name)
            if any(name in srcs for name, srcs in view_src.items()):  # reads its own output
                for name in [n for n, srcs in view_src.items() if n in srcs]:
                    del view_src[name]
                continue
            indeg = {n: len(v) for n, v in after.items()}
            users = {n: [m for m, v in after.items() if n in v] for n in after}
            ready = [(pos[n], n) for n, d in indeg.items() if d == 0]
            heapq.heapify(ready)
            step_order = []
            while ready:
                _, n = heapq.heappop(ready)
                step_order.append(n)
                for m in users[n]:
                    indeg[m] -= 1
                    if indeg[m] == 0:
                        heapq.heappush(ready, (pos[m], m))
            if len(step_order) == len(stepping):
                break
            # a cycle of view readers: the first one stuck copies its inputs instead
            stuck = min((n for n in after if n not in step_order and n in view_src), key=pos.get)
            del view_src[stuck]
        self._step_rank = {n: i for i, n in enumerate(step_order)}
        # a feedthrough block whose input comes from a block at or after it in the order read
        # that input before the source refreshed it at t: it gathers again before the step pass
        # so that its step integrates the inputs at t
        self._late = {c.dst_block for c in self.system.connections
                      if pos[c.src_block] >= pos[c.dst_block]}
        self._entries = {}
        for b in blocks:
            idx = self.gather[b.name]
            view = b.name in view_src
            if view:
                b.u = self._buffer[int(idx[0]):int(idx[0]) + idx.size]
            # per-tick copy: only the driven inputs; a contiguous run of them is one take()
            # (a few scalar copies, ~0.2 us each, beat one ndarray.take(out=), ~1 us)
            dyn = [i for i, j in enumerate(idx) if int(j) not in consts] if not view else []
            if 0 < len(dyn) <= _MAX_SCALAR_COPIES:
                gather = (None, None, tuple((b.u, i, int(idx[i])) for i in dyn))
            elif dyn and dyn == list(range(dyn[0], dyn[-1] + 1)):
                gather = (idx[dyn[0]:dyn[-1] + 1].copy(), b.u[dyn[0]:dyn[-1] + 1], ())
            elif dyn:
                gather = (idx, b.u, ())
            else:
                gather = None
            output = None if getattr(b.output, "__func__", None) is Block.output else b.output
            private = self._zoh.get(b.name)
            if private is not None:
                off = self.offset[b.name]
                b.y = private
                private[:] = self.Y[off:off + private.size]
                if output is not None:
                    output = _publishing(output, self.Y[off:off + private.size], private)
            self._entries[b.name] = _Entry(b, gather, output, b.step, b.period_ticks * self.h,
                                           private)

    def _due(self, k: int) -> tuple[tuple, tuple, tuple, tuple]:
        """What tick ``k`` does: (ZOH values to publish, output calls, gathers before the step
        pass, steps), each in the order the loop runs them."""
        due = [e for e in self._entries.values() if k % e.block.period_ticks == 0]
        publish = tuple((self.Y[self.offset[e.block.name]:][:e.private.size], e.private)
                        for e in due if e.private is not None)
        outs = tuple((e.block, *(e.gather if e.gather is not None and e.block.feedthrough
                                 else (None, None, ())), e.output)
                     for e in due if e.output is not None or (e.gather is not None and e.block.feedthrough))
        stepping = sorted((e for e in due if not e.block.stateless),
                          key=lambda e: self._step_rank[e.block.name])
        pre = [e.gather for e in stepping if e.gather is not None
               and (not e.block.feedthrough or e.block.name in self._late)]
        gathers = (tuple((g[0], g[1]) for g in pre if g[0] is not None),
                   tuple(c for g in pre for c in g[2]))
        steps = tuple((e.block, e.step, e.h) for e in stepping)
        return publish, outs, gathers, steps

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
        k0, N = self.tick_range(start_time, stop_time)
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
            self._output_pass(start_time)
            for ob in observers:
                ob.start(self)
            wall0 = _time.perf_counter()
            blk = sb = None  # the block being called, to name it if it fails with a plain bug
            try:
                while True:
                    kk = k0 + k
                    t = kk * h  # never accumulated (FMUs check currentCommunicationPoint)
                    if pacer is not None:
                        pacer(kk, t)
                    publish, outs, gathers, steps = sched[kk % L] if sched is not None else due_at(kk)
                    for dst, src in publish:  # held outputs computed p ticks ago become visible
                        dst[:] = src
                    # output pass, Gauss-Seidel order (tuple unpacking: the cheapest field access)
                    for blk, idx, u, copies, output in outs:
                        if idx is not None:
                            take(idx, out=u)
                        for a, d, i in copies:
                            a[d] = buf[i]
                        if output is not None:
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
                    takes, copies = gathers  # inputs at t of the blocks without feedthrough
                    for idx, u in takes:
                        take(idx, out=u)
                    for a, d, i in copies:
                        a[d] = buf[i]
                    try:
                        for sb, step, hb in steps:  # each due block advances by its own step
                            step(t, hb)
                        sb = None
                    except StopSimulation as stop:
                        stopped_by, reason = sb.name, stop.reason
                        valid = stop.final_outputs_valid
                        # the others still advance to t + h, so the final outputs are consistent
                        done = [s_[0] for s_ in steps].index(sb)
                        for sb, step, hb in steps[done + 1:]:
                            try:
                                step(t, hb)
                            except StopSimulation:
                                pass
                        sb = None
                        if valid:
                            k += 1
                            kk = k0 + k
                            t = kk * h
                            self._output_pass(t, due=(sched[kk % L] if sched is not None else due_at(kk)))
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
                        else f"block {sb.name!r} step" if sb is not None else "an observer")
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

    def tick_range(self, start_time: float, stop_time: float) -> tuple[int, int]:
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

    def _output_pass(self, t: float, due=None) -> None:
        """One output pass outside the loop: every block at the start (all inputs copied,
        constants included), or the blocks ``due`` (a schedule slot) at a final tick."""
        if due is None:
            buf = self._buffer
            for e in self._entries.values():
                if e.private is not None:
                    self.Y[self.offset[e.block.name]:][:e.private.size] = e.private
                idx = self.gather[e.block.name]
                if idx.size and not np.shares_memory(e.block.u, buf):
                    buf.take(idx, out=e.block.u)
                if e.output is not None:
                    e.output(t)
            return
        publish, outs, _, _ = due
        for dst, src in publish:
            dst[:] = src
        for _, idx, u, copies, output in outs:
            if idx is not None:
                self._buffer.take(idx, out=u)
            for a, d, i in copies:
                a[d] = self._buffer[i]
            if output is not None:
                output(t)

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
