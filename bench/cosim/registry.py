"""Registry of block kinds: YAML ``kind:`` name -> (module, class), imported on first use.

Usage::

    from bench.cosim.registry import make_block
    lag = make_block("lti", "lag", {"num": [1], "den": [0.2, 1]}, where="sys.yaml:7")

A new block kind is one module in ``bench/blocks/`` (or its area's folder), one line here and one
test file.  Blocks are built as ``cls(name, **params)``; the constructor's keyword arguments *are*
the YAML parameters, so an unknown parameter is reported with the nearest valid one.

Decisions
---------
The registry lives in the simulation core and names every kind's module as a string: the YAML
system loader (:mod:`bench.cosim.yaml_system`) turns a kind into a class without importing the
layers above it, and a kind's module is imported only when a file uses it.
"""

from __future__ import annotations

import importlib
import inspect

from bench.errors import ConfigError, nearest

#: kind -> (module, class name)
KINDS: dict[str, tuple[str, str]] = {
    # sources (paper Table 2 for the chirps)
    "constant": ("bench.blocks.sources", "Constant"),
    "step": ("bench.blocks.sources", "Step"),
    "ramp": ("bench.blocks.sources", "Ramp"),
    "sine": ("bench.blocks.sources", "Sine"),
    "chirp": ("bench.blocks.sources", "Chirp"),
    "square_chirp": ("bench.blocks.sources", "SquareChirp"),
    "prbs": ("bench.blocks.sources", "PRBS"),
    "table": ("bench.blocks.sources", "Table"),
    # math and nonlinearities
    "gain": ("bench.blocks.math", "Gain"),
    "sum": ("bench.blocks.math", "Sum"),
    "saturation": ("bench.blocks.nonlinear", "Saturation"),
    "rate_limiter": ("bench.blocks.nonlinear", "RateLimiter"),
    # dynamics
    "delay": ("bench.blocks.delay", "Delay"),
    "lti": ("bench.blocks.lti", "LTI"),
    "noise": ("bench.blocks.noise", "Noise"),
    "python_plant": ("bench.blocks.python_plant", "PythonPlant"),
    "fmu": ("bench.blocks.fmu", "FMUBlock"),
    # plants
    "quadrotor": ("bench.plants.quadrotor", "QuadrotorBlock"),
    "linear_axis": ("bench.plants.linear", "LinearAxisBlock"),
    # control and estimation
    "pid_cascade": ("bench.control.pid", "CascadePID"),
    "compensator_cascade": ("bench.control.compensator", "CascadeCompensator"),
    "lq_servo": ("bench.control.lq", "LQServo"),
    "kalman": ("bench.control.kalman", "KalmanEstimator"),
    "controller": ("bench.control.loader", "controller_block"),
    # hardware in the loop
    "hil_bridge": ("bench.hil.bridge", "HILBridge"),
}


def block_class(kind: str):
    """The class (or factory) registered for ``kind``.

    Raises
    ------
    ConfigError
        For an unknown kind (with the nearest known one) or a kind whose module is missing.
    """
    if kind not in KINDS:
        raise ConfigError(f"unknown block kind {kind!r}{nearest(kind, KINDS)}; "
                          f"known kinds: {', '.join(sorted(KINDS))}")
    module, attr = KINDS[kind]
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"block kind {kind!r} is registered as {module}.{attr} but cannot be "
                          f"loaded: {exc}") from exc


def make_block(kind: str, name: str, params: dict | None = None, *, where: str = ""):
    """Build a block of ``kind`` named ``name`` from YAML-style ``params``.

    Unknown or missing parameters raise :class:`ConfigError` naming ``where`` (file:line), the
    parameter and the nearest valid name.
    """
    cls = block_class(kind)
    params = dict(params or {})
    loc = f"{where}: " if where else ""
    sig = inspect.signature(cls)
    accepted = [p for p in sig.parameters.values() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    names = {p.name for p in accepted} - {"name"}
    takes_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    if not takes_any:
        for key in params:
            if key not in names:
                raise ConfigError(f"{loc}block {name!r} ({kind}): unknown parameter {key!r}"
                                  f"{nearest(key, names)}; parameters: {', '.join(sorted(names))}")
    for p in accepted:
        if p.name != "name" and p.default is inspect.Parameter.empty and p.name not in params:
            raise ConfigError(f"{loc}block {name!r} ({kind}): missing parameter {p.name!r}")
    try:
        return cls(name, **params)
    except ConfigError as exc:
        raise ConfigError(f"{loc}block {name!r} ({kind}): {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{loc}block {name!r} ({kind}): {exc}") from exc
