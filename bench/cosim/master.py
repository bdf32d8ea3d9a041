"""The co-simulation master: integer tick clock, multi-rate Gauss-Seidel stepping.

Time is ``t = k * h`` for integer ``k`` (never accumulated: summing floats drifts and breaks FMUs
that check ``currentCommunicationPoint``).  Every block output lives in one float64 buffer ``Y``;
``block.y`` is a view into it, and a block's inputs are gathered with one ``numpy.take`` from
precomputed indices, so the stepping loop does no name lookups and no allocation.

One tick (see :mod:`bench.cosim.block` for the block side):
output pass in Gauss-Seidel order → observers see ``Y`` at ``t`` → step pass → ``k += 1``.
A block with ``period_ticks = p`` is due when ``k % p == 0`` and steps by ``p * h``; its outputs
are held in between (zero-order hold).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from bench.cosim.block import Block, StopSimulation
from bench.cosim.system import System
from bench.errors import NonFiniteError, SimulationError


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
        # one buffer for all outputs; each block's y is a view into it
        sizes = [len(b.outputs) for b in blocks]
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
        for b, off, n in zip(blocks, offsets[:-1], sizes):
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
        # schedule over one hyperperiod: which blocks are due at k mod L
        self.hyperperiod = math.lcm(*[b.period_ticks for b in blocks]) if blocks else 1
        self.schedule: list[tuple] = []
        for r in range(self.hyperperiod):
            due = [b for b in blocks if r % b.period_ticks == 0]
            self.schedule.append(tuple(
                (b, self.gather[b.name], b.u, b.output, b.step, b.period_ticks * self.h, b.feedthrough)
                for b in due))

    def index(self, address: str) -> int:
        """Position of ``"block.port"`` in the signal buffer."""
        return self.names.index(address)

    def run(self, stop_time: float, *, start_time: float = 0.0, history: bool = True,
            observers: list[Observer] | tuple = (), pacer=None) -> RunResult:
        """Simulate from ``start_time`` to ``stop_time`` [s].

        Parameters
        ----------
        stop_time : float
            End time [s]; rounded to the tick grid (within 1e-9 of a tick, else an error).
        history : bool
            Keep every output at every tick in memory (``RunResult.signals``).
        observers : sequence of Observer
            Called every tick (e.g. the MCAP recorder).
        pacer : callable(k, t), optional
            Called at the start of every tick, before the output pass: a real-time loop (HIL) waits
            for the tick's deadline here.  ``None`` runs as fast as possible.

        Raises
        ------
        NonFiniteError
            A block output became NaN/Inf (names the time, block and port).
        """
        h = self.h
        n_ticks = (stop_time - start_time) / h
        N = round(n_ticks)
        if abs(n_ticks - N) > 1e-6 * max(1.0, abs(n_ticks)):
            raise SimulationError(f"stop time {stop_time:g} s is not a whole number of {h:g} s steps")
        k0 = round(start_time / h)
        Y, buf = self.Y, self._buffer
        hist = np.empty((N + 1, Y.size)) if history else None
        sched, L = self.schedule, self.hyperperiod
        take, isfinite = np.take, np.isfinite
        stopped_by = reason = None
        k = 0
        result = None
        try:
            for b in self.order:
                b.initialize(start_time)
            for b in self.order:
                if len(b.inputs):
                    take(buf, self.gather[b.name], out=b.u)
                b.output(start_time)
            for ob in observers:
                ob.start(self)
            wall0 = _time.perf_counter()
            while True:
                kk = k0 + k
                t = kk * h
                if pacer is not None:
                    pacer(kk, t)
                due = sched[kk % L]
                for b, idx, u, output, _, _, _ in due:
                    if idx.size:
                        take(buf, idx, out=u)
                    output(t)
                if not isfinite(Y.sum()):
                    self._raise_nonfinite(t)
                if hist is not None:
                    hist[k] = Y
                for ob in observers:
                    ob.tick(kk, t, Y)
                if k == N:
                    break
                try:
                    for b, _, _, _, step, hb, _ in due:
                        step(t, hb)
                except StopSimulation as stop:
                    stopped_by, reason = b.name, stop.reason
                    k += 1
                    if stop.final_outputs_valid:
                        t = (k0 + k) * h
                        for b2, idx, u, output, *_ in sched[(k0 + k) % L]:
                            if idx.size:
                                take(buf, idx, out=u)
                            output(t)
                        if hist is not None:
                            hist[k] = Y
                        for ob in observers:
                            ob.tick(k0 + k, t, Y)
                    else:
                        k -= 1
                    break
                k += 1
            wall = _time.perf_counter() - wall0
            n = k + 1
            time_arr = (k0 + np.arange(n)) * h if history else np.empty(0)
            sig = hist[:n].T.copy() if hist is not None else np.empty((Y.size, 0))
            result = RunResult(time_arr, sig, list(self.names), list(self.units),
                               stop_time=(k0 + k) * h, ticks=k, stopped_by=stopped_by,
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

    def _raise_nonfinite(self, t: float) -> None:
        bad = np.flatnonzero(~np.isfinite(self.Y))
        i = int(bad[0])
        raise NonFiniteError(f"non-finite value {self.Y[i]} at t = {t:.6g} s in {self.names[i]} "
                             f"[{self.units[i]}]; run stopped")


def simulate(system: System, stop_time: float, **kwargs) -> RunResult:
    """Validate ``system``, run it to ``stop_time`` [s] and return the :class:`RunResult`."""
    return Master(system).run(stop_time, **kwargs)
