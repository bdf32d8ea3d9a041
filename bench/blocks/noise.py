"""Seeded Gaussian noise added to a signal: ``y = u + mean + sigma * n_k``.

Usage: ``Noise("sensor", variance=2.2e-5, seed=1)`` (a variance, in the signal's unit squared),
or ``{kind: noise, params: {sigma: 0.005}}`` in a system file.

The noise level is given as ``variance`` (the paper's measurement-noise R values in Tables 3-4
are variances) or ``sigma`` (standard deviation), exactly one of them (docs/design.md).  One sample
``n_k ~ N(0, 1)`` is drawn per block update from ``numpy.random.default_rng(seed)``, in chunks
of :data:`CHUNK` (no per-step generator call); the sequence restarts at every
:meth:`~Noise.initialize`, so a rerun with the same seed is identical.  The input defaults to 0
when unconnected, which makes the block a plain noise source.
"""

from __future__ import annotations

import math

import numpy as np

from bench.blocks.params import number, whole
from bench.cosim.block import Block, Port
from bench.errors import ConfigError

#: samples drawn per generator call
CHUNK = 4096


class Noise(Block):
    """Add white Gaussian noise to ``u``.

    Parameters
    ----------
    name : str
    variance : float, optional
        Noise variance [unit of u squared]; exactly one of ``variance`` and ``sigma``.
    sigma : float, optional
        Standard deviation [unit of u].
    mean : float
        Constant bias added as well [unit of u] (default 0).
    seed : int
        Generator seed (default 0).
    """

    inputs = (Port("u", "*", default=0.0),)
    input_views = True
    outputs = (Port("y", "*"),)
    feedthrough = True

    def __init__(self, name: str, *, variance: float | None = None, sigma: float | None = None,
                 mean: float = 0.0, seed: int = 0, period_ticks: int = 1):
        if (variance is None) == (sigma is None):
            raise ConfigError("expected exactly one of variance (the paper's R values) and sigma, "
                              + ("got both" if variance is not None else "got neither"))
        value, what = (variance, "variance") if variance is not None else (sigma, "sigma")
        v = number(what, value, nonneg=True)
        seed = whole("seed", seed, low=0)
        super().__init__(name, period_ticks=period_ticks)
        self.sigma = math.sqrt(v) if what == "variance" else v
        self.mean = number("mean", mean)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._chunk: list[float] = []
        self._i = 0
        self._refill()

    def _refill(self) -> None:
        self._chunk = (self.sigma * self._rng.standard_normal(CHUNK) + self.mean).tolist()
        self._i = 0

    def initialize(self, t0: float) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._refill()

    def output(self, t: float) -> None:
        self.y[0] = self.u[0] + self._chunk[self._i]

    def step(self, t: float, h: float) -> None:
        self._i += 1
        if self._i == CHUNK:
            self._refill()

    def get_state(self):
        return (self._rng.bit_generator.state, list(self._chunk), self._i)

    def set_state(self, state) -> None:
        bg, chunk, i = state
        self._rng.bit_generator.state = bg
        self._chunk, self._i = list(chunk), int(i)
