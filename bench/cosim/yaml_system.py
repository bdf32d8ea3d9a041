"""A system written in YAML: blocks, their parameters and rates, connections, base step.

Usage: ``system = load_system("testcases/systems/example.yaml")`` (``bench sim`` runs it).

Format (see the annotated ``testcases/systems/example.yaml``)::

    description: first-order lag under a step          # optional
    step_s: 0.001                                      # master step h [s]
    stop_time_s: 5.0                                   # optional default for `bench sim`
    blocks:
      ref:   {kind: step, params: {time_s: 0.5, final: 1.0}}
      lag:   {kind: lti, params: {num: [1], den: [0.2, 1]}}
      ctrl:  {kind: gain, params: {k: 2.0}, rate_hz: 100}   # runs every 10 ticks, held between
    connections:
      - ref.y -> lag.u                                 # "src.port -> dst.port"
      - [lag.y, ctrl.u]                                # or a [src, dst] pair

``kind`` is a name from :data:`bench.cosim.registry.KINDS`; ``params`` are the block class's
keyword arguments.  A relative path in a parameter named ``path`` or ending in ``_path`` or
``_file`` is taken relative to the YAML file's folder when the file exists there (else as
written, relative to the working directory).

Everything is checked before anything runs and *every* problem is reported at once, each with
``file:line`` and the field: schema errors (unknown keys with the nearest valid one, wrong
types), unknown block kinds, unknown/missing/invalid parameters, malformed connections, and all
of :meth:`bench.cosim.system.System.validate` (unknown ports, unconnected inputs, unit
mismatches, rates that are not whole ticks, delays off the tick grid, algebraic loops).
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bench.cosim.registry import block_class
from bench.cosim.system import System, period_ticks_for
from bench.errors import BenchError, ConfigError, ValidationErrors, nearest
from bench.yamlio import LocDict, LocList, bounded, format_errors, load_yaml


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class BlockSpec(_Strict):
    """One block: its kind, constructor parameters and optional rate."""

    kind: str = Field(description="block kind (bench.cosim.registry.KINDS)")
    params: dict[str, Any] = Field(default_factory=dict, description="constructor keyword arguments")
    rate_hz: bounded(0.0, 1e6, "Hz", low_open=True) | None = Field(
        None, description="update rate [Hz]; 1/(rate_hz*step_s) must be a whole number of ticks")
    description: str = ""


#: longest run [s] and most master steps of a system run (ours; as a test case's, see
#: bench.cases.schema: the history of ten million steps of a few signals fits in memory)
MAX_RUN_S = 1e6
MAX_STEPS = 10_000_000


def check_run_length(stop_time_s: float, step_s: float, *, what: str = "stop time") -> float:
    """``stop_time_s`` if it is a finite positive time of at most :data:`MAX_STEPS` steps of
    ``step_s``, else :class:`ConfigError` naming ``what`` (``--stop-time``, ``stop_time_s``)."""
    from bench.yamlio import in_range

    t = in_range(what, stop_time_s, 0.0, MAX_RUN_S, unit="s", low_open=True)
    if t / step_s > MAX_STEPS:
        raise ConfigError(f"{what}: {t:g} s is {t / step_s:.3g} steps of {step_s:g} s; at most "
                          f"{MAX_STEPS:,} per run")
    return t


class SystemFile(_Strict):
    """A system YAML file (``bench sim``; embedded by test cases)."""

    description: str = ""
    step_s: bounded(1e-6, 1.0, "s") = Field(description="master communication step h [s]")
    stop_time_s: bounded(0.0, MAX_RUN_S, "s", low_open=True) | None = Field(
        None, description="default run length [s]")
    blocks: dict[str, BlockSpec] = Field(description="block name -> block")
    connections: list[str | tuple[str, str]] = Field(
        default_factory=list, description="'src.port -> dst.port' strings or [src, dst] pairs")


_ARROW = re.compile(r"^\s*(\S+)\s*->\s*(\S+)\s*$")
_PATH_PARAM = re.compile(r"(^path$|_path$|_file$)")


def load_system(path: str | Path) -> System:
    """Read, check and build the system in ``path``.

    Returns
    -------
    System
        Validated (``System.validate`` passed); ``metadata`` holds ``stop_time_s``,
        ``description`` and ``source``.

    Raises
    ------
    ConfigError
        Unreadable file or not YAML.
    ValidationErrors
        Every problem in the file at once, each with ``file:line``.
    """
    p = Path(path)
    return system_from_dict(load_yaml(p), source=str(p), base_dir=p.parent)


def system_from_dict(data: Any, *, source: str, base_dir: str | Path | None = None) -> System:
    """Build and validate a :class:`System` from already-loaded YAML ``data``.

    Parameters
    ----------
    data : dict
        The mapping of a system (ideally line-tracked, from :func:`bench.yamlio.load_yaml`, as
        a whole document or a sub-mapping of one, e.g. a test case's ``system:``).
    source : str
        File name used in messages.
    base_dir : path, optional
        Folder relative file parameters are resolved against (default: as written).

    Raises
    ------
    ValidationErrors
        With every problem found.
    """
    if not isinstance(data, dict):
        got = "an empty document" if data is None else type(data).__name__
        raise ConfigError(f"{source}: expected a mapping with step_s, blocks and connections, "
                          f"got {got}")
    problems: list[str] = []
    try:
        spec = SystemFile.model_validate(data)
    except ValidationError as exc:
        spec = None
        problems += format_errors(_ItemsOwnErrors(exc), source=source, data=data, model=SystemFile)

    # a bad step_s is reported above; build on with a stand-in but skip the rate checks
    step_ok = spec is not None or _valid(data.get("step_s"))
    step_s = spec.step_s if spec else (float(data["step_s"]) if step_ok else 1e-3)
    system = System(step_s=step_s)
    system.metadata.update(source=source, description=str(data.get("description", "") or ""),
                           stop_time_s=spec.stop_time_s if spec else None)
    failed = _add_blocks(system, data, spec, problems, source=source, base_dir=base_dir,
                         check_rates=step_ok)
    covered = _add_connections(system, data, failed, problems, source=source)
    try:
        system.validate()
    except ValidationErrors as exc:
        problems += [p for p in exc.problems if not _about_failed(p, failed, covered)]
    if problems:
        raise ValidationErrors(sorted(problems, key=_line_key(source)), what=source)
    return system


def _at(source: str, line) -> str:
    return f"{source}:{line}" if line else source


def _add_blocks(system: System, data, spec: SystemFile | None, problems: list[str], *,
                source: str, base_dir, check_rates: bool) -> set[str]:
    """Build and add every block that can be built; return the names of those that cannot."""
    blocks = data.get("blocks") if isinstance(data.get("blocks"), dict) else {}
    failed: set[str] = set()
    for name, raw in blocks.items():
        bline = blocks.lines.get(name) if isinstance(blocks, LocDict) else None
        try:
            bspec = spec.blocks[name] if spec else BlockSpec.model_validate(raw)
        except ValidationError:  # already reported by the whole-file validation
            failed.add(name)
            continue
        block, errs = _build_block(str(name), bspec, raw, where=_at(source, bline),
                                   source=source, base_dir=base_dir)
        problems += errs
        if block is None:
            failed.add(name)
            continue
        if bspec.rate_hz is not None and check_rates:
            # checked here rather than by System.add so the message points at the rate_hz line
            ticks = period_ticks_for(bspec.rate_hz, system.step_s)
            if ticks is None:
                rline = raw.lines.get("rate_hz", bline) if isinstance(raw, LocDict) else bline
                problems.append(f"{_at(source, rline)}: block {name!r}: rate_hz: "
                                f"{bspec.rate_hz:g} Hz is not a whole number of "
                                f"{system.step_s:g} s master steps (period {1 / bspec.rate_hz:g} s)")
            else:
                block.period_ticks = ticks
        system.add(block, where=_at(source, bline))
    return failed


def _add_connections(system: System, data, failed: set[str], problems: list[str], *,
                     source: str) -> set[str]:
    """Connect every well-formed wire between built blocks; return the inputs wired to a block
    that failed to build (so they are not also reported as unconnected)."""
    covered: set[str] = set()
    conns = data.get("connections")
    if not isinstance(conns, list):
        return covered
    for i, item in enumerate(conns):
        cline = conns.lines[i] if isinstance(conns, LocList) else getattr(data, "lines", {}).get(
            "connections")
        pair = _parse_connection(item)
        if pair is None:
            problems.append(f"{_at(source, cline)}: connections[{i}]: expected 'src.port -> "
                            f"dst.port' or a [src, dst] pair, got {item!r}")
            continue
        src, dst = pair
        if src.partition(".")[0] in failed or dst.partition(".")[0] in failed:
            # that block's own problem is reported; still check the end that did build
            problems += _check_half(system, src, dst, failed, covered, where=_at(source, cline))
            continue
        system.connect(src, dst, where=_at(source, cline))
    return covered


def _line_key(source: str):
    """Sort key putting problems in file order (those without a line first, stable otherwise)."""
    pat = re.compile(re.escape(source) + r":(\d+):")

    def key(problem: str) -> int:
        m = pat.match(problem)
        return int(m.group(1)) if m else 0

    return key


class _ItemsOwnErrors:
    """A pydantic error list without per-connection errors: the str-or-pair union would give
    two confusing lines per bad item; the connection parser reports each one in one line."""

    def __init__(self, exc: ValidationError):
        self._errors = [e for e in exc.errors()
                        if not (len(e["loc"]) >= 2 and e["loc"][0] == "connections")]

    def errors(self):
        return self._errors


def _valid(step) -> bool:
    return isinstance(step, (int, float)) and not isinstance(step, bool) and 1e-6 <= step <= 1.0


def _parse_connection(item) -> tuple[str, str] | None:
    if isinstance(item, str):
        m = _ARROW.match(item)
        return (m.group(1), m.group(2)) if m else None
    if isinstance(item, (list, tuple)) and len(item) == 2 and all(isinstance(x, str) for x in item):
        return item[0].strip(), item[1].strip()
    return None


def _about_failed(problem: str, failed: set[str], covered: set[str]) -> bool:
    """Whether a System.validate problem only restates that a failed block is missing."""
    return (any(f"unknown block {name!r}" in problem for name in failed)
            or any(f"input {addr} [" in problem and problem.endswith("is not connected")
                   for addr in covered))


def _check_half(system: System, src: str, dst: str, failed: set[str], covered: set[str], *,
                where: str) -> list[str]:
    """Check the built end of a connection whose other block failed to build."""
    problems = []
    for addr, side in ((src, "output"), (dst, "input")):
        block, _, port = addr.partition(".")
        b = system.blocks.get(block)
        if block in failed or b is None:
            continue
        names = [p.name for p in (b.outputs if side == "output" else b.inputs)]
        if port not in names:
            problems.append(f"{where}: connection {src} -> {dst}: block {block!r} has no {side} "
                            f"{port!r}{nearest(port, names)}; {side}s: {', '.join(names) or 'none'}")
        elif side == "input":
            covered.add(addr)
    return problems


def _build_block(name: str, spec: BlockSpec, raw, *, where: str, source: str,
                 base_dir) -> tuple[object | None, list[str]]:
    """Check the parameters of one block against its class and build it; (block, problems)."""
    try:
        cls = block_class(spec.kind)
    except ConfigError as exc:
        kline = raw.lines.get("kind") if isinstance(raw, LocDict) else None
        return None, [f"{source + ':' + str(kline) if kline else where}: block {name!r}: kind: {exc}"]
    raw_params = raw.get("params") if isinstance(raw, dict) else None
    plines = raw_params.lines if isinstance(raw_params, LocDict) else {}

    def pwhere(key) -> str:
        return f"{source}:{plines[key]}" if key in plines else where

    sig = inspect.signature(cls)
    accepted = {p.name: p for p in sig.parameters.values()
                if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name != "name"}
    takes_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    problems = []
    if not takes_any:
        for key in spec.params:
            if key not in accepted:
                problems.append(f"{pwhere(key)}: block {name!r} ({spec.kind}): unknown parameter "
                                f"{key!r}{nearest(str(key), accepted)}; parameters: "
                                f"{', '.join(sorted(accepted))}")
    for p in accepted.values():
        if p.default is inspect.Parameter.empty and p.name not in spec.params:
            problems.append(f"{where}: block {name!r} ({spec.kind}): missing parameter {p.name!r}")
    if problems:
        return None, problems
    params = {k: _resolve(k, v, base_dir) for k, v in spec.params.items()}
    try:
        return cls(name, **params), []
    except (BenchError, TypeError, ValueError, OSError) as exc:
        msg = str(exc).split("\n")[0] if not isinstance(exc, ValidationErrors) else "; ".join(exc.problems)
        key = msg.partition(":")[0].strip()
        loc = pwhere(key) if key in plines else where
        return None, [f"{loc}: block {name!r} ({spec.kind}): {msg}"]


def _resolve(key: str, value, base_dir):
    if base_dir is None or not isinstance(value, str) or not _PATH_PARAM.search(key):
        return value
    p = Path(value)
    if p.is_absolute():
        return value
    candidate = Path(base_dir) / p
    return str(candidate) if candidate.exists() else value
