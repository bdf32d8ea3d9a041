"""Linear time-invariant block: transfer function or state space, continuous or discrete.

Usage: ``LTI("plant", num=[2687], den=[1, 15.36, 0, 0])`` (the paper's roll axis, eq. 28), or
in a system file ``plant: {kind: lti, params: {num: [2687], den: [1, 15.36, 0, 0]}}``.

Given as ``num``/``den`` (SISO transfer function, coefficients in descending powers of s or z)
or ``A``, ``B``, ``C``, ``D`` (state space), both through python-control.  A *continuous* model
(``dt_s`` unset) is discretised at the block's own period ``h`` (``period_ticks * step_s``) when
the system is validated, by ``control.c2d(sys, h, method)``; the default method ``"zoh"`` is exact
for the master's zero-order-hold inputs (the state at the sample instants equals the continuous
solution), ``"tustin"``, ``"foh"``, ``"euler"``, ``"backward_diff"`` are the alternatives.  A
*discrete* model (``dt_s`` set) must have ``dt_s`` equal to the block's period.

Per update: ``y[k] = Cd x[k] + Dd u[k]`` (output pass), ``x[k+1] = Ad x[k] + Bd u[k]`` (step).
``feedthrough`` is ``Dd != 0`` of the discretised model (``"tustin"`` makes a strictly proper
model feedthrough; ``"zoh"`` does not).

Hot path: state and input share one preallocated buffer ``z = [x; u]`` (``u`` is a view into
it), so an update is one ``numpy.dot`` into a preallocated array for ``y`` and one for ``x`` —
no allocation per step.  First-order and static SISO models run on Python floats instead.
"""

from __future__ import annotations

import numpy as np

from bench.cosim.block import Block, Port
from bench.errors import ConfigError

METHODS = ("zoh", "foh", "tustin", "bilinear", "euler", "backward_diff")


def _matrix(name: str, value, shape=None) -> np.ndarray:
    try:
        m = np.atleast_2d(np.array(value, dtype=float))
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a matrix of numbers (list of rows), got {value!r}") from None
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"{name}: expected finite numbers, got {value!r}")
    return m


class LTI(Block):
    """A linear block ``tf(num, den)`` or ``ss(A, B, C, D)``.

    Parameters
    ----------
    name : str
    num, den : sequence of float, optional
        Transfer-function coefficients, descending powers (``[2687]``, ``[1, 15.36, 0, 0]``).
    A, B, C, D : matrix, optional
        State-space matrices (lists of rows); ``D`` defaults to zeros.
    dt_s : float, optional
        Sample time [s] of a discrete model; ``None`` (default) = continuous, discretised at the
        block's period.
    method : str
        Discretisation method for continuous models (see module docstring), default ``"zoh"``.
    x0 : sequence of float, optional
        Initial state (of the state-space realisation; for ``num``/``den`` the realisation of
        ``control.ss(control.tf(num, den))``), default zeros.
    input_names, output_names : sequence of str, optional
        Port names; default ``u``/``y`` for one signal, ``u1, u2, ...``/``y1, ...`` for several.
    input_unit, output_unit : str
        Units of all inputs / outputs (``"*"``: unchecked).
    """

    def __init__(self, name: str, *, num=None, den=None, A=None, B=None, C=None, D=None,
                 dt_s: float | None = None, method: str = "zoh", x0=None,
                 input_names=None, output_names=None, input_unit: str = "*",
                 output_unit: str = "*", period_ticks: int = 1):
        import control

        tf_given = num is not None or den is not None
        ss_given = any(m is not None for m in (A, B, C, D))
        if tf_given == ss_given:
            raise ConfigError("expected either num and den (transfer function) or A, B, C, D "
                              "(state space), " + ("got both" if tf_given else "got neither"))
        if method not in METHODS:
            raise ConfigError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if dt_s is not None and not (isinstance(dt_s, (int, float)) and dt_s > 0):
            raise ConfigError(f"dt_s: expected a sample time > 0 s (or none for a continuous "
                              f"model), got {dt_s!r}")
        try:
            if tf_given:
                if num is None or den is None:
                    raise ConfigError("a transfer function needs both num and den")
                n_ = np.atleast_1d(np.array(num, dtype=float))
                d_ = np.atleast_1d(np.array(den, dtype=float))
                if d_.ndim != 1 or n_.ndim != 1 or not d_.size or d_[0] == 0:
                    raise ConfigError(f"den: expected a 1-D list with a non-zero leading "
                                      f"coefficient, got {den!r}")
                if n_.size > d_.size:
                    raise ConfigError(f"num has degree {n_.size - 1} > den degree {d_.size - 1}: "
                                      f"the transfer function is improper")
                sys = control.ss(control.tf(n_, d_))
            else:
                if A is None or B is None or C is None:
                    raise ConfigError("a state-space model needs A, B and C (D defaults to 0)")
                a, b, c = _matrix("A", A), _matrix("B", B), _matrix("C", C)
                d = _matrix("D", D) if D is not None else np.zeros((c.shape[0], b.shape[1]))
                sys = control.ss(a, b, c, d)
        except ConfigError:
            raise
        except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
            raise ConfigError(f"not a valid linear model: {exc}") from None
        self.continuous = sys
        self.dt_s = None if dt_s is None else float(dt_s)
        self.method = method
        m, p = sys.ninputs, sys.noutputs
        in_names = list(input_names) if input_names is not None else (
            ["u"] if m == 1 else [f"u{i + 1}" for i in range(m)])
        out_names = list(output_names) if output_names is not None else (
            ["y"] if p == 1 else [f"y{i + 1}" for i in range(p)])
        if len(in_names) != m or len(out_names) != p:
            raise ConfigError(f"input_names/output_names: the model has {m} input(s) and {p} "
                              f"output(s), got {len(in_names)} and {len(out_names)} names")
        self.inputs = tuple(Port(n, input_unit) for n in in_names)
        self.outputs = tuple(Port(n, output_unit) for n in out_names)
        super().__init__(name, period_ticks=period_ticks)
        nx = sys.nstates
        self.x0 = np.zeros(nx) if x0 is None else np.array(x0, dtype=float).reshape(-1)
        if self.x0.size != nx:
            raise ConfigError(f"x0: expected {nx} value(s) (the model's order), got {self.x0.size}")
        self.x = self.x0.copy()
        self.feedthrough = bool(np.any(np.asarray(sys.D) != 0))
        self.Ad = self.Bd = self.Cd = self.Dd = None
        self._scalar = False
        if self.dt_s is not None:  # discrete as given
            self._set_discrete(np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C),
                               np.asarray(sys.D))

    # -- discretisation ----------------------------------------------------------------------
    def bind(self, period_s: float) -> list[str]:
        problems = super().bind(period_s)
        if self.dt_s is not None:
            if abs(self.dt_s - period_s) > 1e-9 * period_s:
                problems.append(f"dt_s = {self.dt_s:g} s but the block runs every {period_s:g} s; "
                                f"set its rate_hz to {1 / self.dt_s:g} or give a continuous model")
            return problems
        import control

        d = control.c2d(self.continuous, period_s, method=self.method)
        self._set_discrete(np.asarray(d.A), np.asarray(d.B), np.asarray(d.C), np.asarray(d.D))
        return problems

    def _set_discrete(self, Ad, Bd, Cd, Dd) -> None:
        self.Ad, self.Bd, self.Cd, self.Dd = (np.ascontiguousarray(m, dtype=float)
                                              for m in (Ad, Bd, Cd, Dd))
        self.feedthrough = bool(np.any(self.Dd != 0))
        n = self.Ad.shape[0]
        # one buffer z = [x; u]: u is a view into it (the master fills u in place), so each update
        # is a single matrix-vector product, [Ad Bd] z for the state and [Cd Dd] z for the output
        self._z = np.zeros(n + self.Bd.shape[1])
        self._z[:n] = self.x0
        self.u = self._z[n:]
        self.x = self._z[:n]
        self._M = np.ascontiguousarray(np.hstack([self.Ad, self.Bd]))
        self._Mo = np.ascontiguousarray(np.hstack([self.Cd, self.Dd]))
        self._next = np.zeros(n)
        # first-order (or static) SISO models - lags, sensor filters - are the common case: run
        # them on Python floats, about 4x cheaper than two numpy calls for a 1x1 product
        self._scalar = n <= 1 and self.Bd.shape[1] == 1 and self.Cd.shape[0] == 1
        if self._scalar:
            f = (lambda m: float(m[0, 0]) if m.size else 0.0)
            self._a, self._b, self._c, self._d = f(self.Ad), f(self.Bd), f(self.Cd), f(self.Dd)
            self._xs = float(self.x0[0]) if n else 0.0
            self.output, self.step = self._output_scalar, self._step_scalar
        else:
            self.__dict__.pop("output", None)
            self.__dict__.pop("step", None)

    # -- Block hooks -------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        if self.Ad is None:
            raise ConfigError(f"LTI {self.name!r}: a continuous model needs its period; run it in "
                              f"a validated System (or call bind(period_s) first)")
        self.x[:] = self.x0
        if self._scalar:
            self._xs = float(self.x0[0]) if self.x0.size else 0.0

    def _output_scalar(self, t: float) -> None:
        self.y[0] = self._c * self._xs + self._d * self.u[0]

    def _step_scalar(self, t: float, h: float) -> None:
        self._xs = self._a * self._xs + self._b * self.u[0]

    def output(self, t: float) -> None:
        # without feedthrough Dd is zero, so [Cd Dd] z reads u harmlessly
        np.dot(self._Mo, self._z, out=self.y)

    def step(self, t: float, h: float) -> None:
        np.dot(self._M, self._z, out=self._next)
        self.x[:] = self._next

    def get_state(self):
        if self._scalar:
            return np.array([self._xs]) if self.x.size else np.zeros(0)
        return self.x.copy()

    def set_state(self, state) -> None:
        s = np.array(state, dtype=float).reshape(-1)
        if self._scalar:
            self._xs = float(s[0]) if s.size else 0.0
        else:
            self.x[:] = s
