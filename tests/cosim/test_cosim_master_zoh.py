"""Master: zero-order hold of slow blocks without feedthrough, and step-pass input consistency."""

import numpy as np
import pytest

from bench.blocks.delay import Delay
from bench.blocks.math import Gain
from bench.cosim.block import Block, ports
from bench.cosim.master import Master
from bench.cosim.system import System


class Counter(Block):
    """No feedthrough; each step writes y(t + h) = number of steps taken (like an FMU does)."""

    outputs = ports(("n", "1"))

    def __init__(self, name="count", **kw):
        super().__init__(name, **kw)
        self.steps = []

    def initialize(self, t0):
        self.y[0] = 0.0
        self.steps.clear()

    def step(self, t, h):
        self.steps.append(round(t / 1e-3))
        self.y[0] = len(self.steps)


def test_slow_block_output_appears_when_next_due_not_at_once():
    count = Counter(period_ticks=10)
    s = System(step_s=1e-3).add(count).add(Gain("seen", k=1.0))
    s.connect("count.n", "seen.u")
    r = Master(s).run(0.05)
    k = np.arange(len(r.time))
    assert count.steps == [0, 10, 20, 30, 40]
    # the step at tick 10j computes the value at 10(j+1); it is visible from tick 10(j+1) on
    np.testing.assert_array_equal(r["count.n"], k // 10)
    np.testing.assert_array_equal(r["seen.y"], k // 10)
    assert r["seen.y"][9] == 0 and r["seen.y"][10] == 1


def test_fast_block_without_feedthrough_still_updates_every_tick():
    count = Counter()
    r = Master(System(step_s=1e-3).add(count)).run(0.01)
    np.testing.assert_array_equal(r["count.n"], np.arange(11))


@pytest.mark.parametrize("declared", [("count", "d"), ("d", "count")])
def test_a_reader_of_a_block_that_writes_in_its_step_sees_inputs_at_t(declared):
    # the delay reads its input in place (input_views) during its step; the counter writes its
    # next output during its own step: whatever the order, the delay must store the value at t
    blocks = {"count": Counter(), "d": Delay("d", delay_s=0.005)}
    s = System(step_s=1e-3)
    for name in declared:
        s.add(blocks[name])
    s.connect("count.n", "d.u")
    r = Master(s).run(0.05)
    np.testing.assert_array_equal(r["d.y"][5:], r["count.n"][:-5])
    np.testing.assert_array_equal(r["d.y"][:5], 0.0)


def test_unconnected_inputs_keep_their_defaults_every_tick():
    class Two(Block):
        inputs = ports(("a", "1"), ("b", "1"))
        outputs = ports(("y", "1"))
        feedthrough = True

        def output(self, t):
            self.y[0] = self.u[0] + 10.0 * self.u[1]

        def step(self, t, h):
            pass

    from bench.cosim.block import Port

    two = Two("two")
    two.inputs = (Port("a", "1"), Port("b", "1", default=2.0))
    s = System(step_s=1e-3).add(Counter()).add(two)
    s.connect("count.n", "two.a")
    r = Master(s).run(0.01)
    np.testing.assert_array_equal(r["two.y"], np.arange(11) + 20.0)
