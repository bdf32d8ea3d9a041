"""Shared by the block tests: build a System from blocks and wires, run it."""

from bench.cosim.master import Master
from bench.cosim.system import System


def run(blocks, connections, stop=1.0, step=1e-3, rates=None):
    """Run ``blocks`` wired by ``connections`` (``(src, dst)`` pairs) to ``stop`` [s]."""
    s = System(step_s=step)
    for b in blocks:
        s.add(b, rate_hz=(rates or {}).get(b.name))
    for a, b in connections:
        s.connect(a, b)
    return Master(s).run(stop)
