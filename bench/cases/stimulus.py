"""References, faults and disturbances of a case as source blocks, plus the step events to measure.

Usage: ``changes, events = reference_changes(case.stimulus, case.duration_s)``; each
``Schedule(name, changes=changes[signal])`` plays one reference, and each event is measured.

Piecewise-constant signals (steps, doublets, the 1 m square, fault and disturbance schedules) use one
small block, :class:`Schedule`; the chirp uses the registry's ``chirp`` source (paper Table 2).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from bench.cosim.block import Block, Port


class Schedule(Block):
    """A piecewise-constant source: ``value`` from ``initial``, changing at the listed times.

    Parameters
    ----------
    name : str
    changes : list of (time_s, value)
        Sorted by time; the value holds from that time on.
    initial : float
        Value before the first change [``unit``].
    unit : str
        Unit of the output port ``y``.
    """

    def __init__(self, name: str, *, changes: list[tuple[float, float]], initial: float = 0.0,
                 unit: str = "*"):
        self.outputs = (Port("y", unit),)
        super().__init__(name)
        self.times = [float(t) for t, _ in changes]
        if self.times != sorted(self.times):
            raise ValueError("schedule change times must be sorted")
        self.values = [float(initial)] + [float(v) for _, v in changes]

    # no output(): y at t was written by the step to t (or by initialize); the master then does
    # not call it.  Hot path: one float comparison per step, a search only at a change.
    def initialize(self, t0: float) -> None:
        self._at(t0)

    def _at(self, t: float) -> None:
        # a change at time_s applies from the tick at time_s on (tolerance: half a microsecond)
        i = bisect.bisect_right(self.times, t + 5e-7)
        self.y[0] = self.values[i]
        self._next = self.times[i] - 5e-7 if i < len(self.times) else math.inf

    def step(self, t: float, h: float) -> None:
        if t + h >= self._next:
            self._at(t + h)


@dataclass
class StepEvent:
    """A reference step to measure: at ``t0`` from ``r0`` to ``r1`` until ``t_end`` on ``signal``."""

    signal: str  # "roll", "x", ...
    t0: float
    r0: float
    r1: float
    t_end: float


def reference_changes(stim, duration_s: float, *, position: bool = False
                      ) -> tuple[dict[str, list[tuple[float, float]]], list[StepEvent]]:
    """Schedules per reference signal and the step events they create.

    Parameters
    ----------
    position : bool
        A position case: steps and doublets move the x (north) reference.

    Returns
    -------
    changes : dict
        ``{"ref": [...]}`` for one axis, ``{"x": [...], "y": [...]}`` for the square trajectory.
    events : list of StepEvent
    """
    changes, events = _reference_changes(stim, duration_s)
    if position and "ref" in changes:  # a position step or doublet moves north (x); y holds 0
        changes = {"x": changes["ref"], "y": []}
        for ev in events:
            ev.signal = "x"
    if stim.window_s is not None:
        for ev in events:
            ev.t_end = min(ev.t_end, ev.t0 + stim.window_s)
    return changes, events


def _reference_changes(stim, duration_s: float):
    a, t1 = stim.amplitude_si, stim.time_s
    if stim.kind == "step":
        return {"ref": [(t1, a)]}, [StepEvent("ref", t1, 0.0, a, duration_s)]
    if stim.kind == "doublet":
        t2, t3 = t1 + stim.width_s, t1 + 2 * stim.width_s
        ch = [(t1, a), (t2, -a)] + ([(t3, 0.0)] if t3 < duration_s else [])
        ev = [StepEvent("ref", t1, 0.0, a, min(t2, duration_s))]
        if t2 < duration_s:
            ev.append(StepEvent("ref", t2, a, -a, min(t3, duration_s)))
        return {"ref": ch}, ev
    if stim.kind == "square":
        # 1 m square (Sec. 3.4.2): north, east, south, west, one leg each
        s, L = stim.side_m, stim.leg_s
        corners = [(s, 0.0), (s, s), (0.0, s), (0.0, 0.0)]
        cx, cy, ev = [], [], []
        px, py = 0.0, 0.0
        for i, (x, y) in enumerate(corners):
            t = t1 + i * L
            if t >= duration_s:
                break
            end = min(t + L, duration_s)
            if x != px:
                cx.append((t, x))
                ev.append(StepEvent("x", t, px, x, end))
            if y != py:
                cy.append((t, y))
                ev.append(StepEvent("y", t, py, y, end))
            px, py = x, y
        return {"x": cx, "y": cy}, ev
    return {}, []  # chirp: no step events (frequency-domain checks only)
