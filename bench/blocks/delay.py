"""Transport delay on the tick grid: ``y(t) = u(t - delay_s)``.

Usage: ``Delay("delay", delay_s=0.06)`` (a 60 ms delay; at a 1 ms period, 60 ticks), or in a
system file ``delay: {kind: delay, params: {delay_s: 0.06}}``.

docs/design.md: a delay is a whole number ``n`` of the block's periods (within 1e-9 of one),
otherwise a validation error — unless ``interpolate: true``, which splits a fractional delay
``n + a`` periods into ``(1 - a) * u[k - n] + a * u[k - n - 1]`` (linear interpolation between the
two stored samples; a first-order-hold approximation, exact for ramps).

Implementation: a ring buffer of ``n`` samples (``n + 1`` when interpolating), allocated once in
:meth:`Delay.bind`; :meth:`output` reads the oldest slot, :meth:`step` overwrites it with the held
input and advances the index.  A positive delay has no direct feedthrough (it breaks algebraic
loops); ``delay_s = 0`` passes ``u`` straight through.  Before ``t0 + delay_s`` the output is
``initial``.
"""

from __future__ import annotations

import math

from bench.blocks.params import number
from bench.cosim.block import Block, Port
from bench.errors import ConfigError

#: longest delay [s] and most periods a delay block holds (ours: an hour; a ring buffer of ten
#: million samples is 80 MB)
MAX_DELAY_S = 3600.0
MAX_DELAY_TICKS = 10_000_000
#: how close ``delay_s / period_s`` must be to a whole number (docs/design.md)
TICK_TOLERANCE = 1e-9


class Delay(Block):
    """Pure transport delay of ``delay_s`` seconds.

    Parameters
    ----------
    name : str
    delay_s : float
        Delay [s], >= 0; a whole number of the block's periods unless ``interpolate``.
    initial : float
        Output before the first delayed sample arrives [unit of u].
    interpolate : bool
        Accept a delay that is not a whole number of periods (linear interpolation).
    """

    inputs = (Port("u", "*"),)
    input_views = True
    outputs = (Port("y", "*"),)

    def __init__(self, name: str, *, delay_s: float, initial: float = 0.0,
                 interpolate: bool = False, period_ticks: int = 1):
        d = number("delay_s", delay_s, nonneg=True, high=MAX_DELAY_S)
        super().__init__(name, period_ticks=period_ticks)
        self.delay_s = d
        self.initial = number("initial", initial)
        self.interpolate = bool(interpolate)
        # settled in bind() once the period is known; zero delay is the only feedthrough case
        self.feedthrough = d == 0.0
        self.n = 0
        self.frac = 0.0
        self._buf: list[float] = []
        self._i = 0

    def bind(self, period_s: float) -> list[str]:
        problems = super().bind(period_s)
        ticks = self.delay_s / period_s
        if ticks > MAX_DELAY_TICKS:  # the ring buffer holds one sample per period
            return problems + [f"delay_s = {self.delay_s:g} s is {ticks:.3g} periods of "
                               f"{period_s:g} s; at most {MAX_DELAY_TICKS:,}"]
        n = round(ticks)
        if abs(ticks - n) <= TICK_TOLERANCE:
            self.n, self.frac = int(n), 0.0
        elif self.interpolate:
            self.n = int(math.floor(ticks))
            self.frac = ticks - self.n
        else:
            lo, hi = math.floor(ticks), math.ceil(ticks)
            problems.append(
                f"delay_s = {self.delay_s:g} s is not a whole number of the block's {period_s:g} s "
                f"periods ({ticks:.6g} periods; nearest {lo * period_s:g} s or {hi * period_s:g} s); "
                f"set interpolate: true to interpolate between samples")
            self.n, self.frac = int(max(n, 0)), 0.0
        # y depends on u(t) only for a zero whole delay, or a fractional delay under one period
        self.feedthrough = self.n == 0
        size = self.n + (1 if self.frac else 0)
        self._buf = [self.initial] * size
        # a whole delay of n > 0 periods: the step writes the next output itself, so there is
        # nothing to refresh at t and the master skips the call (one call per tick, not two)
        self.__dict__.pop("output", None)
        if self.n and not self.frac:
            self.output = Block.output.__get__(self)
        return problems

    def initialize(self, t0: float) -> None:
        if self.period_s is None:
            raise ConfigError(f"delay {self.name!r}: its period is unknown; run it in a validated "
                              f"System (or call bind(period_s) first)")
        for i in range(len(self._buf)):
            self._buf[i] = self.initial
        self._i = 0
        if self._buf and not self.frac:
            self.y[0] = self.initial

    def output(self, t: float) -> None:
        buf = self._buf
        if not self.frac:
            self.y[0] = buf[self._i] if buf else self.u[0]
            return
        # fractional: newest-but-n sample is buf[i-1 ... ], see step(); size = n + 1
        size = len(buf)
        a = self.frac
        # sample u[k-n] (k-n = current when n == 0) and u[k-n-1]
        newer = self.u[0] if self.n == 0 else buf[(self._i + 1) % size]
        older = buf[self._i]
        self.y[0] = (1.0 - a) * newer + a * older

    def step(self, t: float, h: float) -> None:
        buf = self._buf
        if buf:
            i = self._i
            buf[i] = self.u[0]
            i += 1
            if i == len(buf):
                i = 0
            self._i = i
            if not self.frac:
                self.y[0] = buf[i]  # the output at t + h

    def get_state(self):
        return (list(self._buf), self._i)

    def set_state(self, state) -> None:
        buf, i = state
        self._buf[:] = buf
        self._i = int(i)
        if self._buf and not self.frac:
            self.y[0] = self._buf[self._i]
