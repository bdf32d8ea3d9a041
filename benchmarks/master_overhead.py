"""Master and basic-block cost per tick: ``python benchmarks/master_overhead.py [--repeat 5]``.

Three figures, in this process, loading and validation excluded (``RunResult.wall_s`` and CPU
time of ``Master.run`` only), best of ``--repeat`` runs of ``--stop-time`` s at 1 kHz:

1. a typical 8-block closed loop (step reference, error sum, gain, ±0.5 saturation, 60 ms delay,
   the eq. (28) roll model 2687/(s²(s+15.36)) as an LTI block, sensor noise, first-order filter),
   without and with the in-memory history;
2. 8 no-op blocks in a ring: the master's own cost (scheduling, input copies, NaN check);
3. each block kind alone: ``output`` + ``step`` per update (timeit), to see where a tick goes.

The project's target is >= 200x real time for a closed loop of ~8 blocks at 1 kHz, i.e. a few µs
per tick in total.  Prints; never asserts (timings on a shared machine vary).
"""

from __future__ import annotations

import argparse
import sys
import time
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.cosim.block import Block, Port  # noqa: E402
from bench.cosim.master import Master  # noqa: E402
from bench.cosim.registry import make_block  # noqa: E402
from bench.cosim.system import System  # noqa: E402

CHAIN = [
    ("step", "ref", {"time_s": 0.1, "final": 0.17}),
    ("sum", "err", {"signs": "+-"}),
    ("gain", "kp", {"k": 0.5}),
    ("saturation", "sat", {"lower": -0.5, "upper": 0.5}),
    ("delay", "dly", {"delay_s": 0.06}),
    ("lti", "plant", {"num": [2687.0], "den": [1.0, 15.36, 0.0, 0.0]}),
    ("noise", "meas", {"variance": 1e-6, "seed": 1}),
    ("lti", "filt", {"num": [1.0], "den": [0.01, 1.0]}),
]
WIRES = [("ref.y", "err.u1"), ("filt.y", "err.u2"), ("err.y", "kp.u"), ("kp.y", "sat.u"),
         ("sat.y", "dly.u"), ("dly.y", "plant.u"), ("plant.y", "meas.u"), ("meas.y", "filt.u")]


class Nop(Block):
    inputs = (Port("u", "*"),)
    outputs = (Port("y", "*"),)
    feedthrough = True
    input_views = True

    def output(self, t):
        pass

    def step(self, t, h):
        pass


def chain() -> System:
    s = System(step_s=1e-3)
    for kind, name, params in CHAIN:
        s.add(make_block(kind, name, params))
    for a, b in WIRES:
        s.connect(a, b)
    return s


def ring(n: int = 8) -> System:
    s = System(step_s=1e-3)
    for i in range(n):
        s.add(Nop(f"b{i}"))
    for i in range(n):
        s.connect(f"b{i}.y", f"b{(i + 1) % n}.u")
    s.blocks["b0"].feedthrough = False  # break the loop
    return s


def per_tick(system: System, stop: float, repeat: int, **kw) -> tuple[float, float]:
    """Best wall and CPU time per tick [s]."""
    m = Master(system)
    n = round(stop / system.step_s)
    wall = cpu = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        r = m.run(stop, **kw)
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, r.wall_s)
    return wall / n, cpu / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--stop-time", type=float, default=5.0)
    args = ap.parse_args(argv)
    us = 1e6
    print(f"{'case':42s} {'wall us/tick':>12s} {'cpu us/tick':>12s} {'x real time':>12s}")
    for label, system, kw in (("8-block closed loop, no history", chain(), {"history": False}),
                              ("8-block closed loop, history", chain(), {"history": True}),
                              ("8 no-op blocks (master overhead)", ring(), {"history": False})):
        wall, cpu = per_tick(system, args.stop_time, args.repeat, **kw)
        print(f"{label:42s} {wall * us:12.2f} {cpu * us:12.2f} {1e-3 / wall:12.0f}")
    print("\nper block kind, output + step per update (timeit, best of 5):")
    s = chain()
    s.validate()  # binds periods (LTI discretisation, delay ring)
    for b in s.blocks.values():
        b.initialize(0.0)
        n = 20000
        cost = min(timeit.repeat(lambda: (b.output(0.5), b.step(0.5, 1e-3)), number=n, repeat=5)) / n
        print(f"  {b.name:6s} {type(b).__name__:12s} {cost * us:6.2f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
