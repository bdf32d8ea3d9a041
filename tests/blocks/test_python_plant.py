"""Python plant: RK4 order and exactness, sub-steps, subclass and wrapped models, inputs at t."""

import math
from pathlib import Path

import numpy as np
import pytest

from bench.blocks.math import Gain
from bench.blocks.python_plant import PythonPlant, rk4
from bench.blocks.sources import Step
from bench.blocks.trust import Trust, trusting
from bench.cosim.block import Port, ports
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import ConfigError


class Lag(PythonPlant):
    """dx/dt = (u - x) / tau, y = x."""

    inputs = ports(("u", "1"))
    outputs = ports(("y", "1"))
    x0 = (0.0,)

    def __init__(self, name, *, tau=0.5, **kw):
        self.tau = tau
        super().__init__(name, **kw)

    def f(self, t, x, u):
        return (u - x) / self.tau

    def g(self, t, x, u):
        return x


class Oscillator:
    """A plain object (no bench base class): undamped oscillator, y = [position, velocity]."""

    inputs = (Port("force", "N", default=0.0),)  # optional input: 0 N when unconnected
    outputs = (("pos", "m"), ("vel", "m/s"))

    def __init__(self, omega=2.0):
        self.omega = omega
        self.x0 = (1.0, 0.0)

    def f(self, t, x, u):
        return np.array([x[1], -self.omega ** 2 * x[0] + u[0]])

    def g(self, t, x, u):
        return x


def run(blocks, connections, stop=1.0, step=1e-3):
    s = System(step_s=step)
    for b in blocks:
        s.add(b)
    for a, b in connections:
        s.connect(a, b)
    return Master(s).run(stop)


def lag_error(substeps, h=0.1):
    r = run([Step("u", time_s=0.0), Lag("p", substeps=substeps)], [("u.y", "p.u")], stop=2.0, step=h)
    return np.max(np.abs(r["p.y"] - (1.0 - np.exp(-r.time / 0.5))))


def test_rk4_is_fourth_order_in_the_substep():
    e1, e2 = lag_error(1), lag_error(2)
    assert 1e-7 < e1 < 1e-4
    assert e1 / e2 == pytest.approx(16.0, rel=0.1)


def test_lag_at_1khz_matches_the_exponential():
    assert lag_error(4, h=1e-3) < 1e-14


def test_wrapped_object_from_python_and_from_a_module_path():
    a = PythonPlant("osc", model=Oscillator(omega=2.0), substeps=2)
    r = run([a], [], stop=3.0)
    t = r.time
    np.testing.assert_allclose(r["osc.pos"], np.cos(2.0 * t), atol=1e-10)
    np.testing.assert_allclose(r["osc.vel"], -2.0 * np.sin(2.0 * t), atol=1e-10)
    assert [p.unit for p in a.outputs] == ["m", "m/s"] and a.inputs[0].default == 0.0
    with trusting(Trust(str(Path(__file__).parent), (__name__,))):  # this file is the workspace
        b = PythonPlant("osc", model=f"{__name__}:Oscillator", model_params={"omega": 3.0})
    assert b.model.omega == 3.0 and b.x_init.tolist() == [1.0, 0.0]


def test_step_integrates_the_input_at_t_even_when_the_plant_is_ordered_first():
    # plant (no feedthrough) declared before the gain that drives it: the gain's output at t must
    # still be what the plant integrates over [t, t+h].  x' = u, u = -k x  =>  x_k = (1 - k h)^k
    class Integrator(PythonPlant):
        inputs = ports("u")
        outputs = ports("y")
        x0 = (1.0,)

        def f(self, t, x, u):
            return u

        def g(self, t, x, u):
            return x

    k, h = 5.0, 1e-3
    r = run([Integrator("p"), Gain("g", k=-k)], [("p.y", "g.u"), ("g.y", "p.u")], stop=0.5, step=h)
    n = np.arange(len(r.time))
    np.testing.assert_allclose(r["p.y"], (1.0 - k * h) ** n, rtol=1e-12)


def test_state_roundtrip_and_substep_validation():
    p = Lag("p", substeps=3)
    p.initialize(0.0)
    p.u[0] = 1.0
    p.step(0.0, 0.01)
    snap = p.get_state()
    p.step(0.01, 0.01)
    after = p.get_state()
    p.set_state(snap)
    p.step(0.01, 0.01)
    np.testing.assert_array_equal(p.get_state(), after)
    with pytest.raises(ConfigError, match="substeps"):
        Lag("p", substeps=0)
    with pytest.raises(ConfigError, match="no method"):
        PythonPlant("p", model=object())
    with pytest.raises(ConfigError, match="'no_such_module_xyz' is not trusted, so it is not imported"):
        PythonPlant("p", model="no_such_module_xyz:Thing")


def test_rk4_function_matches_the_documented_formula():
    f = lambda t, x, u: np.array([t * x[0] + u[0]])  # noqa: E731 - time-varying on purpose
    x, u, t, h = np.array([0.7]), np.array([0.3]), 0.2, 0.05
    k1 = f(t, x, u)
    k2 = f(t + h / 2, x + h / 2 * k1, u)
    k3 = f(t + h / 2, x + h / 2 * k2, u)
    k4 = f(t + h, x + h * k3, u)
    np.testing.assert_array_equal(rk4(f, t, x, u, h), x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    assert math.isfinite(rk4(f, t, x, u, h, substeps=5)[0])
