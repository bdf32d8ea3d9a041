"""Seeded noise: variance or sigma (exactly one), statistics, reproducibility, rates."""

import numpy as np
import pytest
from blocks_support import run

from bench.blocks.noise import Noise
from bench.blocks.sources import Constant
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import ConfigError


def test_variance_is_a_variance_and_adds_to_the_input():
    # Table 3 R(2,2) = 5.0e-2 is a variance: sigma = sqrt(0.05)
    r = run([Constant("c", value=1.5), Noise("n", variance=5.0e-2, seed=3)], [("c.y", "n.u")], stop=20.0)
    e = r["n.y"] - 1.5
    assert abs(e.mean()) < 0.01
    assert e.var() == pytest.approx(5.0e-2, rel=0.05)


def test_variance_and_sigma_give_the_same_stream():
    a = run([Noise("n", variance=0.04, seed=9)], [], stop=0.5)["n.y"]
    b = run([Noise("n", sigma=0.2, seed=9)], [], stop=0.5)["n.y"]
    np.testing.assert_allclose(a, b, rtol=1e-15)


def test_seeded_runs_repeat_and_seeds_differ():
    n = Noise("n", sigma=1.0, seed=1)
    s = System(step_s=1e-3).add(n)
    m = Master(s)
    a, b = m.run(5.0)["n.y"], m.run(5.0)["n.y"]   # longer than one draw chunk
    np.testing.assert_array_equal(a, b)
    c = run([Noise("n", sigma=1.0, seed=2)], [], stop=5.0)["n.y"]
    assert not np.allclose(a, c)
    assert len(np.unique(a)) == len(a)            # a fresh sample every tick


def test_one_sample_per_update_held_between():
    r = run([Noise("n", sigma=1.0, mean=2.0, seed=0)], [], stop=0.1, rates={"n": 100.0})
    y = r["n.y"][:100].reshape(10, 10)
    assert np.all(y == y[:, :1]) and len(np.unique(y[:, 0])) == 10


@pytest.mark.parametrize("kw,match", [
    ({}, "got neither"),
    ({"variance": 1.0, "sigma": 1.0}, "got both"),
    ({"variance": -1.0}, "variance"),
    ({"sigma": float("nan")}, "sigma"),
    ({"sigma": 1.0, "seed": -2}, "seed"),
])
def test_exactly_one_valid_noise_level(kw, match):
    with pytest.raises(ConfigError, match=match):
        Noise("n", **kw)
