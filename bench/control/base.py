"""Common base of the discrete controller and estimator blocks.

Usage: subclass :class:`RateBlock`, set ``inputs``/``outputs``, compute the command in
``output(t)`` and advance the state by ``self.h`` [s] in ``update()``.

A controller is a feedthrough block (docs/design.md, Block contract): ``output(t)`` computes the
command from the inputs at ``t`` and the held state, ``step(t, h)`` updates the state with the
inputs held.  The block is designed for ``rate_hz`` (its difference equations use
``h = 1 / rate_hz``); a system that steps it at another period is a configuration error, caught at
the first step with one line.
"""

from __future__ import annotations

from bench.cosim.block import Block
from bench.cosim.system import period_ticks_for
from bench.errors import ConfigError


class RateBlock(Block):
    """A block whose discrete law is designed for ``rate_hz``.

    Parameters
    ----------
    name : str
    rate_hz : float
        Update rate [Hz] (default 100 Hz: the paper logged at 100 Hz and gives no loop rate).
    step_s : float, optional
        Master step [s]; when given, ``period_ticks`` is set from it and a rate that is not a whole
        number of master steps is an error here, at construction.
    """

    feedthrough = True

    def __init__(self, name: str, *, rate_hz: float = 100.0, step_s: float | None = None):
        if not rate_hz > 0:
            raise ConfigError(f"rate_hz: expected a positive rate, got {rate_hz!r}")
        ticks = 1
        if step_s is not None:
            ticks = period_ticks_for(rate_hz, step_s)
            if ticks is None:
                raise ConfigError(f"rate_hz: {rate_hz:g} Hz is not a whole number of {step_s:g} s "
                                  f"master steps (period {1 / rate_hz:g} s)")
        super().__init__(name, period_ticks=ticks)
        self.rate_hz = float(rate_hz)
        self.h = 1.0 / self.rate_hz
        self._checked = False

    def bind(self, period_s: float) -> list[str]:
        """Take the period from ``rate_hz``: the block's own rate is authoritative.

        The system may have built the block with any ``period_ticks``; the master step follows
        from ``period_s / period_ticks`` and the period is re-derived from ``rate_hz``.  A rate
        that is not a whole number of master steps is one problem line.
        """
        problems = super().bind(period_s)
        step_s = period_s / max(self.period_ticks, 1)
        ticks = period_ticks_for(self.rate_hz, step_s)
        if ticks is None:
            return problems + [f"rate_hz {self.rate_hz:g} Hz is not a whole number of {step_s:g} s "
                               f"master steps (period {self.h:g} s)"]
        self.period_ticks = ticks
        self.period_s = ticks * step_s
        return problems

    def step(self, t: float, h: float) -> None:
        """Check the period once, then advance the discrete state by one period."""
        if not self._checked:
            self._check_step(h)
            self._checked = True
        self.update()

    def update(self) -> None:
        """Advance the state by ``self.h`` with ``u`` held (subclasses)."""
        raise NotImplementedError

    def _check_step(self, h: float) -> None:
        if abs(h - self.h) > 1e-9 * self.h:
            raise ConfigError(f"block {self.name!r}: designed for rate_hz {self.rate_hz:g} "
                              f"(period {self.h:g} s) but stepped every {h:g} s; set the block's "
                              f"rate to {self.rate_hz:g} Hz in the system")
