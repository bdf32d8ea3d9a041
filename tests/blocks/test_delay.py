"""Transport delay: whole ticks exactly, the 1e-9 rule, interpolation, loops, multi-rate."""

import numpy as np
import pytest
from blocks_support import run

from bench.blocks.delay import Delay
from bench.blocks.math import Gain, Sum
from bench.blocks.sources import Ramp, Sine, Step
from bench.cosim.system import System
from bench.errors import ValidationErrors


def test_60_ms_delay_is_exactly_60_ticks():
    r = run([Sine("s", frequency_hz=3.0), Delay("d", delay_s=0.06, initial=-7.0)], [("s.y", "d.u")])
    u, y = r["s.y"], r["d.y"]
    np.testing.assert_array_equal(y[60:], u[:-60])
    assert np.all(y[:60] == -7.0)


def test_zero_delay_passes_through_with_feedthrough():
    d = Delay("d", delay_s=0.0)
    r = run([d, Ramp("r", slope_per_s=1.0)], [("r.y", "d.u")], stop=0.01)
    assert d.feedthrough
    np.testing.assert_array_equal(r["d.y"], r["r.y"])


def test_off_grid_delay_is_a_validation_error_naming_the_block():
    s = System(step_s=1e-3).add(Step("s")).add(Delay("dly", delay_s=0.0605))
    s.connect("s.y", "dly.u")
    with pytest.raises(ValidationErrors) as exc:
        s.validate()
    msg = str(exc.value)
    assert "'dly'" in msg and "0.0605" in msg and "interpolate" in msg


def test_within_1e9_of_a_tick_is_accepted():
    d = Delay("d", delay_s=0.06 + 1e-14)
    assert d.bind(1e-3) == [] and d.n == 60


def test_interpolated_delay_is_exact_on_a_ramp():
    r = run([Ramp("r", slope_per_s=2.0), Delay("d", delay_s=0.0104, interpolate=True)],
            [("r.y", "d.u")], stop=0.2)
    t, y = r.time, r["d.y"]
    ok = t >= 0.012
    np.testing.assert_allclose(y[ok], 2.0 * (t[ok] - 0.0104), atol=1e-12)


def test_sub_tick_interpolated_delay_is_feedthrough():
    d = Delay("d", delay_s=0.0004, interpolate=True)
    d.bind(1e-3)
    assert d.feedthrough and d.n == 0 and d.frac == pytest.approx(0.4)


def test_delay_breaks_an_algebraic_loop():
    # e = r - 0.5 * delayed(e): a loop, legal because the delay has no feedthrough
    blocks = [Step("r", time_s=0.0), Sum("e", signs="+-"), Gain("g", k=0.5), Delay("d", delay_s=0.001)]
    r = run(blocks, [("r.y", "e.u1"), ("e.y", "g.u"), ("g.y", "d.u"), ("d.y", "e.u2")], stop=0.05)
    e = r["e.y"]
    expect = [sum((-0.5) ** j for j in range(k + 1)) for k in range(len(e))]
    np.testing.assert_allclose(e, expect, atol=1e-15)


def test_delay_at_its_own_rate_counts_its_own_periods():
    r = run([Ramp("r", slope_per_s=1.0), Delay("d", delay_s=0.03)], [("r.y", "d.u")],
            stop=0.2, rates={"d": 100.0})
    t, y = r.time, r["d.y"]
    # samples every 10 ms, delayed 3 periods, held between updates
    k = np.arange(len(t))
    expect = np.maximum(0.0, (k // 10) * 0.01 - 0.03)
    np.testing.assert_allclose(y, expect, atol=1e-12)


def test_state_roundtrip_restarts_identically():
    d = Delay("d", delay_s=0.003)
    d.bind(1e-3)
    d.initialize(0.0)
    for v in (1.0, 2.0):
        d.u[0] = v
        d.step(0.0, 1e-3)
    snap = d.get_state()
    d.u[0] = 3.0
    d.step(0.0, 1e-3)
    d.output(0.0)
    after = d.y[0]
    d.set_state(snap)
    d.step(0.0, 1e-3)
    d.output(0.0)
    assert d.y[0] == after == 1.0
