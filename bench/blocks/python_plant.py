"""Generic Python plant: continuous dynamics ``dx/dt = f(t, x, u)``, outputs ``y = g(t, x, u)``.

Integrated per communication step by classical fixed-step Runge-Kutta 4 with ``substeps`` equal
sub-steps of ``h_s = h / substeps``, inputs held constant over the step (FMI co-simulation
semantics).  One sub-step, written in the exact order of operations the C FMU framework must use
so that a Python plant and its C twin agree to rounding::

    k1 = f(t,          x)
    k2 = f(t + h_s/2,  x + (h_s/2)*k1)
    k3 = f(t + h_s/2,  x + (h_s/2)*k2)
    k4 = f(t + h_s,    x + h_s*k3)
    x  = x + (h_s/6)*(k1 + 2*k2 + 2*k3 + k4)

with sub-step ``i`` starting at ``t + i*h_s`` (never an accumulated sum).

Two ways to use it:

* **subclass** :class:`PythonPlant`, declare ``inputs``, ``outputs``, ``x0`` and implement
  :meth:`PythonPlant.f` and :meth:`PythonPlant.g` (set ``feedthrough = True`` when ``g`` reads
  ``u``)::

      class Lag(PythonPlant):
          inputs = ports(("u", "1"))
          outputs = ports(("y", "1"))
          x0 = (0.0,)
          def f(self, t, x, u):
              return (u - x) / 0.5
          def g(self, t, x, u):
              return x

* **wrap any object** that has ``f(t, x, u)`` and ``g(t, x, u)`` methods (and optionally
  ``inputs``, ``outputs``, ``x0``, ``feedthrough`` attributes), from Python
  (``PythonPlant("p", model=obj)``) or YAML (``kind: python_plant``, ``params: {model:
  "package.module:Class", model_params: {...}}``; the class is instantiated with ``model_params``).
  A model named by a string loads only if trusted (:func:`bench.blocks.trust.resolve_plant`:
  bench itself, a ``bench.plants`` entry point, or a workspace module the user trusts) and must
  be a class with ``f`` and ``g``; declare its ``inputs``/``outputs`` as class attributes so
  ``bench run --check`` can check the wiring without instantiating it.

``f`` returns the state derivative (array-like, shape (n,)); ``g`` returns the outputs
(array-like, shape (n_outputs,)).  ``x`` and ``u`` are float64 arrays the plant must not keep
references to between calls.
"""

from __future__ import annotations

import numpy as np

from bench.blocks.trust import current, resolve_plant
from bench.cosim.block import Block, Port, ports
from bench.errors import ConfigError, SimulationError


class _Unrun:
    """A plant class under ``--check``: its class attributes, and ``f``/``g`` that refuse to run."""

    def __init__(self, cls):
        self.cls = cls
        for attr in ("inputs", "outputs", "x0", "feedthrough"):
            if hasattr(cls, attr):
                setattr(self, attr, getattr(cls, attr))

    def f(self, t, x, u):
        raise SimulationError(f"plant {self.cls.__name__}: not run under --check")

    g = f


def _port_list(value) -> tuple[Port, ...]:
    if value and isinstance(value[0], Port):
        return tuple(value)
    return ports(*[tuple(v) if isinstance(v, (list, tuple)) else v for v in value])


class PythonPlant(Block):
    """A continuous plant integrated by fixed-step RK4 with sub-steps.

    Parameters
    ----------
    name : str
        Block name.
    model : object or str, optional
        Object providing ``f(t, x, u)`` and ``g(t, x, u)`` (and optionally ``inputs``, ``outputs``,
        ``x0``, ``feedthrough``), or ``"package.module:Class"`` / a ``bench.plants`` entry-point
        name naming a trusted plant class (instantiated with ``model_params``; under ``--check``
        checked but not instantiated).  ``None``: the subclass itself provides them.
    model_params : dict, optional
        Keyword arguments for the model class named by a string ``model``.
    substeps : int
        RK4 sub-steps per communication step (>= 1).
    x0 : sequence of float, optional
        Initial state; overrides the class/model ``x0``.
    inputs, outputs : sequence, optional
        Port names or ``[name, unit]`` pairs; override the class/model ports.
    feedthrough : bool, optional
        Whether ``g`` depends on ``u``; overrides the class/model attribute.
    period_ticks : int
        Update period in master ticks.
    """

    #: initial state; subclasses set it (class attribute or in ``__init__`` before ``super()``)
    x0: tuple[float, ...] | np.ndarray = ()

    def __init__(self, name: str, *, model=None, model_params: dict | None = None,
                 substeps: int = 1, x0=None, inputs=None, outputs=None,
                 feedthrough: bool | None = None, period_ticks: int = 1):
        if isinstance(model, str):
            cls = resolve_plant(model)  # refuses untrusted code before importing it
            if current().run_plant_code:
                try:
                    model = cls(**(model_params or {}))
                except TypeError as exc:
                    raise ConfigError(f"model_params: {cls.__name__}: {str(exc)[:160]}") from None
            else:  # --check: the class's declared ports stand in for an instance
                model = _Unrun(cls)
        elif model_params:
            raise ConfigError("model_params is only used with a model given as 'module:Name'")
        self.model = model
        src = model if model is not None else self
        if model is not None:
            for attr in ("f", "g"):
                if not callable(getattr(model, attr, None)):
                    raise ConfigError(f"model {type(model).__name__} has no method {attr}(t, x, u)")
            self._f, self._g = model.f, model.g
        else:
            self._f, self._g = self.f, self.g
        if inputs is not None:
            self.inputs = _port_list(inputs)
        elif model is not None:
            self.inputs = _port_list(getattr(model, "inputs", ()))
        if outputs is not None:
            self.outputs = _port_list(outputs)
        elif model is not None:
            self.outputs = _port_list(getattr(model, "outputs", ()))
        if feedthrough is not None:
            self.feedthrough = bool(feedthrough)
        elif model is not None:
            self.feedthrough = bool(getattr(model, "feedthrough", False))
        x_init = x0 if x0 is not None else getattr(src, "x0", ())
        self.x_init = np.array(x_init, dtype=float).reshape(-1)
        if int(substeps) != substeps or substeps < 1:
            raise ConfigError(f"substeps: expected a whole number >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        super().__init__(name, period_ticks=period_ticks)
        self.x = self.x_init.copy()

    # -- the model (override in a subclass, or pass ``model=``) -------------------------------
    def f(self, t: float, x: np.ndarray, u: np.ndarray):
        """State derivative dx/dt at ``t`` [s] (shape (n,))."""
        raise NotImplementedError(f"{type(self).__name__}.f(t, x, u)")

    def g(self, t: float, x: np.ndarray, u: np.ndarray):
        """Outputs at ``t`` [s] (shape (n_outputs,))."""
        raise NotImplementedError(f"{type(self).__name__}.g(t, x, u)")

    # -- Block hooks -------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        self.x = self.x_init.copy()
        if len(self.outputs):
            self.y[:] = self._g(t0, self.x, self.u)

    def output(self, t: float) -> None:
        if len(self.outputs):
            self.y[:] = self._g(t, self.x, self.u)

    def step(self, t: float, h: float) -> None:
        self.x = rk4(self._f, t, self.x, self.u, h, self.substeps)

    def get_state(self):
        return self.x.copy()

    def set_state(self, state) -> None:
        self.x = np.array(state, dtype=float).reshape(self.x_init.shape)


def rk4(f, t: float, x: np.ndarray, u: np.ndarray, h: float, substeps: int = 1) -> np.ndarray:
    """Advance ``x`` from ``t`` to ``t + h`` [s] by ``substeps`` classical RK4 steps, ``u`` held.

    Returns a new array (``x`` is not modified).  See the module docstring for the exact formula.
    """
    hs = h / substeps
    half = 0.5 * hs
    sixth = hs / 6.0
    x = np.asarray(x, dtype=float)
    for i in range(substeps):
        ts = t + i * hs
        k1 = np.asarray(f(ts, x, u), dtype=float)
        k2 = np.asarray(f(ts + half, x + half * k1, u), dtype=float)
        k3 = np.asarray(f(ts + half, x + half * k2, u), dtype=float)
        k4 = np.asarray(f(ts + hs, x + hs * k3, u), dtype=float)
        x = x + sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
