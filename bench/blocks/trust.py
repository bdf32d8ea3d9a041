"""Which Python code a bench file may name: the one trust check every path goes through.

Usage::

    plant_class = resolve_plant("my_plants.lag:Lag")     # ConfigError unless trusted
    with trusting(Trust.from_environment(["my_plants"])):  # what ``bench --trust my_plants`` does
        ...

A file bench reads (a system, a case, a model card, a ``hil: emulated:`` section, a task on a Dask
worker) can name Python code only as a ``python_plant`` model, ``"package.module:Class"`` or an
entry-point name.  :func:`resolve_plant` decides, *before importing anything*, whether that code is
trusted, and returns the class only when it is:

* **shipped**: a module of the ``bench`` package itself;
* **installed as a plant**: an entry point of the group ``bench.plants`` (``model: NAME`` names
  it; ``model: pkg.mod:Class`` is trusted when an entry point points exactly there), declared by
  a package the user installed::

      [project.entry-points."bench.plants"]
      my_lag = "my_plants.lag:Lag"

* **a workspace module the user trusts**: a ``.py`` file (or package) inside the workspace folder
  (the current directory) whose module name, or a parent package's, is listed by
  ``bench --trust MODULE ...``, by ``BENCH_TRUST=mod1,mod2`` in the environment, or in the
  workspace's ``pyproject.toml``::

      [tool.bench]
      trust = ["my_plants"]

Anything else is refused with one line, and nothing of it is imported.  The target must then be a
class of the plant contract (methods ``f(t, x, u)`` and ``g(t, x, u)``), checked on the class
before it is instantiated or called.

The decision is a :class:`Trust` value: :func:`current` gives the one in force (set by
:func:`trusting`, else built from the environment); tasks sent to other processes carry it and the
worker re-checks with it (:func:`trusting` around the task).  ``Trust.run_plant_code`` is
``False`` under ``bench run --check``: a plant class is checked (and a trusted module imported)
but never instantiated or called.

Decisions
---------
* Only the workspace folder itself is searched for trusted modules (``<workspace>/my_plants.py``,
  ``<workspace>/my_plants/__init__.py``), and the folder is on ``sys.path`` only while that
  import runs: a file in the workspace that merely shadows an installed module's name is never
  imported by accident.  A module of that name already imported from elsewhere is refused.
* The environment variable is how the trust given by ``--trust`` reaches the processes bench
  starts itself (the emulated rig, local regression workers); anyone who can set a user's
  environment can already run code as that user (``PYTHONPATH``), so it widens nothing.
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import inspect
import os
import re
import sys
import tomllib
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

from bench.errors import ConfigError

#: entry-point group of installed plant classes
GROUP = "bench.plants"
#: environment variable: comma-separated trusted workspace modules
ENV = "BENCH_TRUST"
#: packages whose code ships with bench
SHIPPED = ("bench",)

_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_ATTR = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Trust:
    """What code a file may name (picklable: it travels with a task to a worker).

    Attributes
    ----------
    workspace : str
        Absolute path of the workspace folder trusted modules must live in.
    modules : tuple of str
        Trusted workspace module names (a package covers its submodules).
    run_plant_code : bool
        ``False``: plant classes are checked, never instantiated or called (``--check``).
    """

    workspace: str
    modules: tuple[str, ...] = ()
    run_plant_code: bool = True

    @classmethod
    def from_environment(cls, extra=(), *, workspace: str | Path | None = None) -> "Trust":
        """Trust from ``extra`` (``--trust``), ``$BENCH_TRUST`` and the workspace's
        ``pyproject.toml`` ``[tool.bench] trust``; the workspace is the current directory."""
        ws = Path(workspace if workspace is not None else os.getcwd()).resolve()
        names = list(extra)
        names += [m.strip() for m in os.environ.get(ENV, "").split(",") if m.strip()]
        names += _workspace_setting(ws)
        for name in names:
            if not _MODULE.match(name):
                raise ConfigError(f"trusted module: expected a module name like my_plants.lag, "
                                  f"got {name[:80]!r}")
        return cls(str(ws), tuple(dict.fromkeys(names)))

    def trusts_module(self, module: str) -> bool:
        return any(module == m or module.startswith(m + ".") for m in self.modules)

    def checking_only(self) -> "Trust":
        """The same trust with plant code never run (``bench run --check``)."""
        return replace(self, run_plant_code=False)


def _workspace_setting(ws: Path) -> list[str]:
    f = ws / "pyproject.toml"
    if not f.is_file():
        return []
    try:
        data = tomllib.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{f}: cannot read [tool.bench]: {str(exc)[:120]}") from None
    trust = data.get("tool", {}).get("bench", {}).get("trust", [])
    if not (isinstance(trust, list) and all(isinstance(m, str) for m in trust)):
        raise ConfigError(f"{f}: [tool.bench] trust: expected a list of module names")
    return trust


_current: contextvars.ContextVar[Trust | None] = contextvars.ContextVar("bench_trust", default=None)


def current() -> Trust:
    """The trust in force: the innermost :func:`trusting`, else :meth:`Trust.from_environment`."""
    t = _current.get()
    return t if t is not None else Trust.from_environment()


@contextlib.contextmanager
def trusting(trust: Trust):
    """Make ``trust`` the one in force inside the ``with`` block (this thread/context)."""
    token = _current.set(trust)
    try:
        yield trust
    finally:
        _current.reset(token)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=GROUP)}


def resolve_plant(spec: str, trust: Trust | None = None) -> type:
    """The plant class ``spec`` names, if trusted (see the module docstring).

    Parameters
    ----------
    spec : str
        ``"package.module:Class"`` or the name of a ``bench.plants`` entry point.
    trust : Trust, optional
        Default: :func:`current`.

    Raises
    ------
    ConfigError
        Malformed, untrusted (nothing imported), not found, or not a plant class.
    """
    trust = trust or current()
    shown = spec if len(spec) <= 80 else spec[:77] + "..."
    eps = _entry_points()
    if ":" not in spec:
        if spec not in eps:
            known = ", ".join(sorted(eps)) or "none installed"
            raise ConfigError(f"model {shown!r}: expected 'package.module:Class' or the name of a "
                              f"{GROUP} entry point ({known})")
        return _plant_class(_load_entry_point(eps[spec], shown), shown)
    module, _, attr = spec.partition(":")
    if not _MODULE.match(module) or not all(_ATTR.match(a) for a in attr.split(".")):
        raise ConfigError(f"model: expected 'package.module:Class', got {shown!r}")
    installed = next((ep for ep in eps.values() if ep.value.replace(" ", "") == spec), None)
    if module.split(".")[0] in SHIPPED:
        obj = _import_attr(module, attr, shown)
    elif installed is not None:
        obj = _load_entry_point(installed, shown)
    elif trust.trusts_module(module):
        obj = _import_workspace(module, attr, shown, Path(trust.workspace))
    else:
        raise ConfigError(
            f"model {shown!r}: module {module!r} is not trusted, so it is not imported; plant code "
            f"loads only from bench itself, a {GROUP} entry point, or a workspace module you "
            f"trust (bench --trust {module.split('.')[0]} ..., or [tool.bench] trust in "
            f"pyproject.toml)")
    return _plant_class(obj, shown)


def _load_entry_point(ep, shown):
    try:
        return ep.load()
    except Exception as exc:  # noqa: BLE001 - an installed package that fails to import
        raise ConfigError(f"model {shown!r}: entry point {ep.name} = {ep.value} cannot be "
                          f"loaded: {type(exc).__name__}: {str(exc)[:120]}") from None


def _import_attr(module: str, attr: str, shown: str):
    try:
        obj = importlib.import_module(module)
    except ImportError as exc:
        raise ConfigError(f"model {shown!r}: cannot import module {module!r}: "
                          f"{str(exc)[:120]}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(f"model {shown!r}: module {module!r} has no attribute "
                              f"{attr!r}") from None
    return obj


def _workspace_file(ws: Path, module: str) -> Path | None:
    base = ws.joinpath(*module.split("."))
    for f in (base.with_suffix(".py"), base / "__init__.py"):
        if f.is_file():
            return f.resolve()
    return None


def _import_workspace(module: str, attr: str, shown: str, ws: Path):
    parts = module.split(".")
    for i in range(1, len(parts) + 1):  # the module and every parent package: inside the workspace
        name = ".".join(parts[:i])
        f = _workspace_file(ws, name)
        if f is None or not f.is_relative_to(ws):
            raise ConfigError(f"model {shown!r}: trusted module {name!r} is not a file inside "
                              f"the workspace {ws}")
        loaded = sys.modules.get(name)
        if loaded is not None and Path(getattr(loaded, "__file__", "") or "").resolve() != f:
            raise ConfigError(f"model {shown!r}: a module {name!r} from outside the workspace is "
                              f"already imported ({getattr(loaded, '__file__', None)})")
    sys.path.insert(0, str(ws))
    try:
        return _import_attr(module, attr, shown)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's trusted module failed on import
        raise ConfigError(f"model {shown!r}: importing trusted module {module!r} failed: "
                          f"{type(exc).__name__}: {str(exc)[:120]}") from None
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(str(ws))


def _plant_class(obj, shown: str) -> type:
    """``obj`` if it is a class of the plant contract: methods ``f(t, x, u)``, ``g(t, x, u)``."""
    if not inspect.isclass(obj):
        raise ConfigError(f"model {shown!r}: expected a plant class (with methods f(t, x, u) and "
                          f"g(t, x, u)), got a {type(obj).__name__}")
    for name in ("f", "g"):
        fn = inspect.getattr_static(obj, name, None)
        if not inspect.isfunction(fn):
            raise ConfigError(f"model {shown!r}: class {obj.__name__} is not a plant: it has no "
                              f"method {name}(t, x, u)")
        params = list(inspect.signature(fn).parameters.values())
        positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        if len(positional) < 4 and not any(p.kind is p.VAR_POSITIONAL for p in params):
            raise ConfigError(f"model {shown!r}: {obj.__name__}.{name} must take (self, t, x, u)")
    return obj
