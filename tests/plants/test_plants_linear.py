"""Linear axis models of eq. (28)-(31) as design models and as plant blocks."""

from __future__ import annotations

import control
import numpy as np
import pytest

from bench.cosim.block import Block, Port
from bench.cosim.master import simulate
from bench.cosim.registry import make_block
from bench.cosim.system import System
from bench.errors import ConfigError, ValidationErrors
from bench.plants.linear import PAPER_GAINS, LinearAxisBlock, axis_discrete, axis_ss, axis_tf
from bench.plants.quadrotor import QuadrotorBlock
from bench.vehicle import load_vehicle

V = load_vehicle()


class Source(Block):
    """u(t) from a Python function (test only)."""

    def __init__(self, name, fn, port="u"):
        self.outputs = (Port(port, "1"),)
        super().__init__(name)
        self.fn = fn

    def output(self, t):
        self.y[0] = self.fn(t)

    def step(self, t, h):
        pass


@pytest.mark.parametrize("axis", ["roll", "pitch", "yaw", "altitude"])
def test_transfer_functions_reproduce_eq_28_to_31(axis):
    g = axis_tf(V, axis)
    num, den = np.ravel(g.num[0][0]), np.ravel(g.den[0][0])
    assert num[-1] == pytest.approx(PAPER_GAINS[axis], rel=0.01)
    assert np.allclose(den, [1.0, 15.36, 0.0, 0.0])
    assert np.allclose(np.sort_complex(g.poles()), [-15.36, 0, 0])


def test_simple_model_without_motor_is_a_double_integrator():
    g = axis_tf(V, "roll", motor=False)
    assert np.ravel(g.num[0][0])[-1] == pytest.approx(V.axis_gain("roll") / V.motor_cutoff_rad_s)
    assert np.allclose(np.ravel(g.den[0][0]), [1.0, 0.0, 0.0])
    # same low-frequency behaviour as the motor model: K/w / s^2
    w = 0.05
    full = control.evalfr(axis_tf(V, "roll"), 1j * w)
    simple = control.evalfr(g, 1j * w)
    assert abs(full / simple - 1) < 0.01


def test_state_space_matches_transfer_function():
    s = axis_ss(V, "yaw")
    assert s.state_labels == ["psi", "r", "motor"]
    g = control.ss2tf(s)
    assert np.ravel(g.num[0][0])[-1] == pytest.approx(V.axis_gain("yaw"))


def test_delay_as_pade_and_as_sample_delays():
    g = axis_tf(V, "roll", delay=True, pade_order=2)
    # Pade(2) adds two poles and two zeros; the phase lag at 1 rad/s grows by ~ 0.06 rad
    assert len(g.poles()) == 5
    extra = np.angle(control.evalfr(axis_tf(V, "roll"), 1j)) - np.angle(control.evalfr(g, 1j))
    assert extra == pytest.approx(0.06, rel=0.01)
    d = axis_discrete(V, "roll", 0.01, delay=True)
    assert d.nstates == 3 + 6  # 60 ms at 10 ms = 6 sample delays
    # the impulse reaches the output 6 samples later than without the delay
    d0 = axis_discrete(V, "roll", 0.01)
    _, y = control.impulse_response(d, T=np.arange(0, 0.3, 0.01))
    _, y0 = control.impulse_response(d0, T=np.arange(0, 0.3, 0.01))
    assert np.allclose(np.ravel(y)[6:], np.ravel(y0)[:-6])
    with pytest.raises(ConfigError, match="not a whole number"):
        axis_discrete(V, "roll", 0.007, delay=True)


def test_linear_block_matches_the_nonlinear_roll_rig():
    # on the roll rig the nonlinear model is exactly linear (no saturation): both must agree
    u = lambda t: 0.003 if 0.1 <= t < 0.4 else (-0.003 if 0.4 <= t < 0.7 else 0.0)  # noqa: E731
    s = System(step_s=1e-3)
    s.add(Source("src", u, "cmd"))
    s.add(LinearAxisBlock("lin", axis="roll"))
    s.add(QuadrotorBlock("quad", rig="roll"))
    s.connect("src.cmd", "lin.tau_x_cmd").connect("src.cmd", "quad.tau_x_cmd")
    r = simulate(s, 1.0)
    assert np.ptp(r["quad.phi"]) > 0.04
    assert np.allclose(r["lin.phi"], r["quad.phi"], rtol=1e-7, atol=1e-10)
    assert np.allclose(r["lin.p"], r["quad.p"], rtol=1e-7, atol=1e-10)


def test_linear_altitude_block_takes_the_absolute_command():
    b = LinearAxisBlock("alt", axis="altitude")
    assert b.inputs[0].name == "f_t_cmd" and b.inputs[0].default == pytest.approx(V.hover_command)
    s = System(step_s=1e-3).add(b)
    r = simulate(s, 1.0)  # unconnected: hover, stays put
    assert np.all(r["alt.height"] == 0.0)
    s = System(step_s=1e-3)
    s.add(Source("src", lambda t: V.hover_command + 0.01, "cmd")).add(LinearAxisBlock("alt", axis="altitude"))
    s.connect("src.cmd", "alt.f_t_cmd")
    r = simulate(s, 1.0)
    K, w, t, du = V.axis_gain("altitude"), V.motor_cutoff_rad_s, 1.0, 0.01
    z = K * du * (t * t / (2 * w) - t / w**2 + (1 - np.exp(-w * t)) / w**3)
    assert r["alt.z"][-1] == pytest.approx(z, rel=1e-9)
    assert r["alt.height"][-1] == pytest.approx(-z, rel=1e-9)


def test_linear_block_delay_shifts_the_response():
    def run(delay):
        s = System(step_s=1e-3)
        s.add(Source("src", lambda t: 0.01 if t >= 0.1 else 0.0, "cmd"))
        s.add(LinearAxisBlock("lin", axis="yaw", delay=delay))
        s.connect("src.cmd", "lin.tau_z_cmd")
        return simulate(s, 0.5)["lin.psi"]
    base, late = run(False), run(True)
    assert np.allclose(late[60:], base[:-60])
    assert np.all(late[:160] == 0.0)


def test_linear_block_rejects_a_delay_off_the_tick_grid():
    s = System(step_s=1e-3).add(LinearAxisBlock("lin", axis="roll", delay=0.0605))
    with pytest.raises(ValidationErrors, match="not a whole number"):
        simulate(s, 0.1)


def test_linear_block_from_the_registry():
    b = make_block("linear_axis", "lin", {"axis": "pitch", "motor": False, "position0": 0.1})
    assert [p.name for p in b.outputs] == ["theta", "q"]
    r = simulate(System(step_s=1e-3).add(b), 0.2)
    assert np.all(r["lin.theta"] == 0.1)
    with pytest.raises(ConfigError, match="axis: expected one of roll"):
        make_block("linear_axis", "lin", {"axis": "heave"})
