"""A system: named blocks, connections between their ports, and a base communication step.

Usage::

    system = System(step_s=1e-3)                       # master step h = 1 ms
    system.add(Step("ref", time_s=0.5)).add(LTI("lag", num=[1], den=[0.2, 1]), rate_hz=100)
    system.connect("ref.y", "lag.u")
    order = system.validate()                          # every problem at once, else the order

A system is also read from YAML (:mod:`bench.cosim.yaml_system`).  :meth:`System.validate` reports
*every* problem at once (duplicate names, unknown ports, unconnected inputs, unit mismatches,
periods that are not whole ticks, algebraic loops) before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bench.cosim.block import Block
from bench.errors import AlgebraicLoopError, ValidationErrors, nearest


@dataclass(frozen=True)
class Connection:
    """``src_block.src_port`` drives ``dst_block.dst_port``; ``where`` locates it in a file."""

    src_block: str
    src_port: str
    dst_block: str
    dst_port: str
    where: str = ""

    @property
    def src(self) -> str:
        """The driving output, ``"block.port"``."""
        return f"{self.src_block}.{self.src_port}"

    @property
    def dst(self) -> str:
        """The driven input, ``"block.port"``."""
        return f"{self.dst_block}.{self.dst_port}"


def split_address(address: str) -> tuple[str, str]:
    """Split ``"block.port"`` at the first dot (port names may not contain one, blocks neither)."""
    block, sep, port = address.partition(".")
    if not sep or not block or not port:
        raise ValueError(f"expected 'block.port', got {address!r}")
    return block, port


@dataclass
class System:
    """Blocks plus connections at a fixed base step.

    Parameters
    ----------
    step_s : float
        Master communication step h [s].
    """

    step_s: float = 1e-3
    blocks: dict[str, Block] = field(default_factory=dict)
    connections: list[Connection] = field(default_factory=list)
    #: problems found while building (e.g. duplicate names); reported by :meth:`validate`
    problems: list[str] = field(default_factory=list)
    #: where each block was declared (``file:line``), for messages
    block_where: dict[str, str] = field(default_factory=dict)
    #: rate requested per block [Hz] (None: period_ticks as constructed)
    metadata: dict = field(default_factory=dict)

    def add(self, block: Block, *, rate_hz: float | None = None, where: str = "") -> "System":
        """Add ``block``; with ``rate_hz`` its period becomes ``1 / (rate_hz * step_s)`` ticks."""
        loc = f"{where}: " if where else ""
        if block.name in self.blocks:
            self.problems.append(f"{loc}duplicate block name {block.name!r}")
            return self
        if not block.name or "." in block.name:
            self.problems.append(f"{loc}block name {block.name!r}: expected a non-empty name without '.'")
        if rate_hz is not None:
            ticks = period_ticks_for(rate_hz, self.step_s)
            if ticks is None:
                self.problems.append(
                    f"{loc}block {block.name!r}: rate {rate_hz:g} Hz is not a whole number of "
                    f"{self.step_s:g} s master steps (period {1 / rate_hz:g} s)")
            else:
                block.period_ticks = ticks
        self.blocks[block.name] = block
        self.block_where[block.name] = where
        return self

    def connect(self, src: str, dst: str, *, where: str = "") -> "System":
        """Connect output ``src`` (``"block.port"``) to input ``dst``."""
        loc = f"{where}: " if where else ""
        try:
            sb, sp = split_address(src)
            db, dp = split_address(dst)
        except ValueError as exc:
            self.problems.append(f"{loc}connection {src!r} -> {dst!r}: {exc}")
            return self
        self.connections.append(Connection(sb, sp, db, dp, where))
        return self

    # -- validation --------------------------------------------------------------------------
    def validate(self) -> list[Block]:
        """Check the whole system; return the blocks in Gauss-Seidel order.

        Raises
        ------
        ValidationErrors
            With every problem found (not just the first).
        """
        problems = list(self.problems)
        driven: dict[tuple[str, str], Connection] = {}
        for c in self.connections:
            loc = f"{c.where}: " if c.where else ""
            src_b = self.blocks.get(c.src_block)
            dst_b = self.blocks.get(c.dst_block)
            if src_b is None:
                problems.append(f"{loc}connection {c.src} -> {c.dst}: unknown block "
                                f"{c.src_block!r}{nearest(c.src_block, self.blocks)}")
            if dst_b is None:
                problems.append(f"{loc}connection {c.src} -> {c.dst}: unknown block "
                                f"{c.dst_block!r}{nearest(c.dst_block, self.blocks)}")
            if src_b is None or dst_b is None:
                if dst_b is not None:  # its input is wired (to a bad source): not also "unconnected"
                    driven.setdefault((c.dst_block, c.dst_port), c)
                continue
            out = {p.name: p for p in src_b.outputs}
            inp = {p.name: p for p in dst_b.inputs}
            ok = True
            if c.src_port not in out:
                problems.append(f"{loc}connection {c.src} -> {c.dst}: block {c.src_block!r} has no "
                                f"output {c.src_port!r}{nearest(c.src_port, out)}; outputs: "
                                f"{', '.join(out) or 'none'}")
                ok = False
            if c.dst_port not in inp:
                problems.append(f"{loc}connection {c.src} -> {c.dst}: block {c.dst_block!r} has no "
                                f"input {c.dst_port!r}{nearest(c.dst_port, inp)}; inputs: "
                                f"{', '.join(inp) or 'none'}")
                ok = False
            if not ok:
                continue
            su, du = out[c.src_port].unit, inp[c.dst_port].unit
            if su != du and "*" not in (su, du):
                problems.append(f"{loc}connection {c.src} -> {c.dst}: unit mismatch, "
                                f"input expects {du!r}, output gives {su!r}")
            key = (c.dst_block, c.dst_port)
            if key in driven:
                problems.append(f"{loc}input {c.dst} is driven twice (also by {driven[key].src})")
            driven[key] = c
        for name, b in self.blocks.items():
            loc = f"{self.block_where.get(name)}: " if self.block_where.get(name) else ""
            if b.period_ticks < 1:
                problems.append(f"{loc}block {name!r}: period_ticks must be >= 1, got {b.period_ticks}")
            else:
                problems += [f"{loc}block {name!r}: {p}" for p in b.bind(b.period_ticks * self.step_s)]
            for p in b.inputs:
                if (name, p.name) not in driven and p.default is None:
                    problems.append(f"{loc}input {name}.{p.name} [{p.unit}] is not connected")
        order = None
        try:
            order = self.order()
        except AlgebraicLoopError as exc:
            problems.append(str(exc))
        if problems:
            raise ValidationErrors(problems)
        return order

    def order(self) -> list[Block]:
        """Gauss-Seidel order: a feedthrough block comes after every block that drives it.

        Raises
        ------
        AlgebraicLoopError
            Naming the blocks of a cycle made only of feedthrough dependencies.
        """
        deps: dict[str, set[str]] = {n: set() for n in self.blocks}
        for c in self.connections:
            dst = self.blocks.get(c.dst_block)
            # inputs a block reads only in step() (e.g. an estimator's command) do not order it
            if dst is not None and c.src_block in self.blocks and dst.feedthrough \
                    and c.dst_port not in getattr(dst, "step_only_inputs", ()):
                deps[c.dst_block].add(c.src_block)
        order: list[str] = []
        state: dict[str, int] = {}  # 1 = on stack, 2 = done

        def visit(n: str, stack: list[str]) -> None:
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                # the stack runs against the signal flow (a block, then what drives it): reverse it
                cycle = (stack[stack.index(n):] + [n])[::-1]
                raise AlgebraicLoopError(
                    "algebraic loop through direct-feedthrough blocks: " + " -> ".join(cycle)
                    + " (break it with a delay or a block without feedthrough)")
            state[n] = 1
            stack.append(n)
            for d in sorted(deps[n]):
                visit(d, stack)
            stack.pop()
            state[n] = 2
            order.append(n)

        for n in self.blocks:  # insertion order keeps the result stable and readable
            visit(n, [])
        return [self.blocks[n] for n in order]


def period_ticks_for(rate_hz: float, step_s: float) -> int | None:
    """Whole number of master ticks in one period of ``rate_hz``, or ``None`` if not whole."""
    if rate_hz <= 0:
        return None
    ticks = 1.0 / (rate_hz * step_s)
    n = round(ticks)
    if n < 1 or abs(ticks - n) > 1e-9 * max(1.0, ticks):
        return None
    return n
