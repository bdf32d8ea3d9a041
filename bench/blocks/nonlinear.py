"""Static and rate nonlinearities: saturation and rate limiter (unit-agnostic ports).

Usage: ``Saturation("limit", lower=-0.5, upper=0.5)`` (the controller's ±0.5 cap, Sec. 3.3.1),
``RateLimiter("ramp", rate_per_s=2.0)``; in a system file ``{kind: saturation, params: {lower:
-0.5, upper: 0.5}}``.
"""

from __future__ import annotations

from bench.blocks.params import number
from bench.cosim.block import Block, Port
from bench.errors import ConfigError


class Saturation(Block):
    """Clamp ``u`` to ``[lower, upper]``.

    Outputs ``y`` (the clamped value) and ``sat`` (1.0 while clamped, else 0.0), so that
    saturation metrics (fraction of time at the limit) need no threshold guessing.

    Parameters
    ----------
    lower, upper : float
        Limits [unit of u]; ``lower <= upper``.  ``-.inf`` / ``.inf`` leave a side open.
    """

    inputs = (Port("u", "*"),)
    input_views = True
    outputs = (Port("y", "*"), Port("sat", "1", "1.0 while the input is clamped"))
    feedthrough = True
    stateless = True

    def __init__(self, name: str, *, lower: float, upper: float, period_ticks: int = 1):
        lo = number("lower", lower, allow_inf=True)
        hi = number("upper", upper, allow_inf=True)
        if lo > hi:
            raise ConfigError(f"expected lower <= upper, got lower = {lo:g} > upper = {hi:g}")
        super().__init__(name, period_ticks=period_ticks)
        self.lower, self.upper = lo, hi

    def output(self, t: float) -> None:
        v = self.u[0]
        y = self.y
        if v > self.upper:
            y[0] = self.upper
            y[1] = 1.0
        elif v < self.lower:
            y[0] = self.lower
            y[1] = 1.0
        else:
            y[0] = v  # NaN passes through here, so the master's NaN stop still names the source
            y[1] = 0.0

    def step(self, t: float, h: float) -> None:
        pass


class RateLimiter(Block):
    """Limit how fast ``y`` may follow ``u``: ``|dy/dt| <= rate``.

    Discrete form at the block's period ``h`` (MATLAB's Rate Limiter semantics):
    ``y[k] = y[k-1] + clamp(u[k] - y[k-1], -falling_per_s*h, rate_per_s*h)``.

    Parameters
    ----------
    rate_per_s : float
        Largest rise rate [unit of u per s], > 0.
    falling_per_s : float, optional
        Largest fall rate [unit of u per s], > 0; defaults to ``rate_per_s``.
    initial : float, optional
        Output at the start [unit of u]; ``None`` (default) starts at the first input (no start
        transient).
    """

    inputs = (Port("u", "*"),)
    input_views = True
    outputs = (Port("y", "*"),)
    feedthrough = True

    def __init__(self, name: str, *, rate_per_s: float, falling_per_s: float | None = None,
                 initial: float | None = None, period_ticks: int = 1):
        rise = number("rate_per_s", rate_per_s, positive=True)
        fall = rise if falling_per_s is None else number("falling_per_s", falling_per_s, positive=True)
        super().__init__(name, period_ticks=period_ticks)
        self.rise, self.fall = rise, fall
        self.initial = None if initial is None else number("initial", initial)
        self._prev = 0.0
        self._up = self._down = 0.0
        self._started = False

    def bind(self, period_s: float) -> list[str]:
        problems = super().bind(period_s)
        self._up, self._down = self.rise * period_s, self.fall * period_s
        return problems

    def initialize(self, t0: float) -> None:
        self._started = False
        if self.period_s is not None:
            self._up, self._down = self.rise * self.period_s, self.fall * self.period_s

    def output(self, t: float) -> None:
        v = self.u[0]
        if not self._started:  # output() may run twice at t0: keep it free of side effects
            self.y[0] = v if self.initial is None else self.initial
            return
        prev = self._prev
        d = v - prev
        if d > self._up:
            v = prev + self._up
        elif d < -self._down:
            v = prev - self._down
        self.y[0] = v

    def step(self, t: float, h: float) -> None:
        self._prev = self.y[0]
        self._started = True
