"""Static math blocks: gain and sum (direct feedthrough, unit-agnostic ports).

Usage: ``Gain("k", k=2.0)``, ``Sum("err", signs="+-")`` (``err.y = err.u1 - err.u2``); in a
system file ``{kind: gain, params: {k: 2.0}}``, ``{kind: sum, params: {signs: "+-"}}``.

Hot path: plain float math on the scalar ports (``self.u[0]``) — for one or two scalars numpy
ufunc call overhead would dominate.
"""

from __future__ import annotations

from bench.blocks.params import number
from bench.cosim.block import Block, Port
from bench.errors import ConfigError


class Gain(Block):
    """``y = k * u``.

    Parameters
    ----------
    name : str
    k : float
        Gain [unit of y per unit of u].
    """

    inputs = (Port("u", "*"),)
    input_views = True
    outputs = (Port("y", "*"),)
    feedthrough = True
    stateless = True

    def __init__(self, name: str, *, k: float, period_ticks: int = 1):
        super().__init__(name, period_ticks=period_ticks)
        self.k = number("k", k)

    def output(self, t: float) -> None:
        self.y[0] = self.k * self.u[0]

    def step(self, t: float, h: float) -> None:
        pass


class Sum(Block):
    """``y = s_1 u1 + s_2 u2 + ...`` with signs from a string such as ``"+-"``.

    Parameters
    ----------
    name : str
    signs : str
        One ``+`` or ``-`` per input; inputs are named ``u1``, ``u2``, ... in that order.
        ``"+-"`` gives ``y = u1 - u2`` (reference minus measurement).
    """

    input_views = True
    outputs = (Port("y", "*"),)
    feedthrough = True
    stateless = True

    def __init__(self, name: str, *, signs: str = "++", period_ticks: int = 1):
        signs = str(signs).replace(" ", "")
        if not signs or set(signs) - {"+", "-"}:
            raise ConfigError(f"signs: expected a string of '+' and '-' such as '+-', got {signs!r}")
        self.signs = signs
        self.inputs = tuple(Port(f"u{i + 1}", "*") for i in range(len(signs)))
        super().__init__(name, period_ticks=period_ticks)
        self._coef = [1.0 if s == "+" else -1.0 for s in signs]
        self._two = self._coef if len(signs) == 2 else None

    def output(self, t: float) -> None:
        u = self.u
        if self._two is not None:  # the common error = ref - meas case, unrolled
            a, b = self._two
            self.y[0] = a * u[0] + b * u[1]
            return
        acc = 0.0
        for c, v in zip(self._coef, u.tolist()):
            acc += c * v
        self.y[0] = acc

    def step(self, t: float, h: float) -> None:
        pass
