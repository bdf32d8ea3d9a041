"""Gain and sum: exact arithmetic, signs, feedthrough ordering, bad signs."""

import numpy as np
import pytest

from bench.blocks.math import Gain, Sum
from bench.blocks.sources import Ramp, Sine
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import ConfigError


def run(blocks, connections, stop=0.5):
    s = System(step_s=1e-3)
    for b in blocks:
        s.add(b)
    for a, b in connections:
        s.connect(a, b)
    return Master(s).run(stop)


def test_gain_scales_its_input_in_the_same_tick():
    # declared before its source: the order must still put the source first (feedthrough)
    r = run([Gain("g", k=-2.5), Ramp("r", slope_per_s=1.0)], [("r.y", "g.u")])
    np.testing.assert_array_equal(r["g.y"], -2.5 * r["r.y"])


def test_sum_applies_signs_in_input_order():
    blocks = [Sum("e", signs="+-+"), Ramp("a", slope_per_s=1.0), Sine("b", frequency_hz=2.0),
              Ramp("c", slope_per_s=-3.0, initial=0.5)]
    r = run(blocks, [("a.y", "e.u1"), ("b.y", "e.u2"), ("c.y", "e.u3")])
    np.testing.assert_allclose(r["e.y"], r["a.y"] - r["b.y"] + r["c.y"], atol=1e-15)
    assert [p.name for p in blocks[0].inputs] == ["u1", "u2", "u3"]


def test_two_input_sum_fast_path_matches_general_rule():
    s2 = Sum("s", signs="-+")
    s2.u[:] = [2.0, 5.0]
    s2.output(0.0)
    assert s2.y[0] == 3.0
    s1 = Sum("s", signs="-")
    s1.u[:] = [4.0]
    s1.output(0.0)
    assert s1.y[0] == -4.0


@pytest.mark.parametrize("signs", ["", "+*", "plus", 3])
def test_bad_signs_are_rejected(signs):
    with pytest.raises(ConfigError, match="signs"):
        Sum("s", signs=signs)


def test_gain_needs_a_number():
    with pytest.raises((ConfigError, ValueError)):
        Gain("g", k="big")
