"""LTI block: zoh-exact continuous models, eq. (28), discrete models, feedthrough, multi-rate."""

import math

import control
import numpy as np
import pytest
from blocks_support import run

from bench.blocks.lti import LTI
from bench.blocks.sources import Sine, Step
from bench.cosim.system import System
from bench.errors import ConfigError, ValidationErrors


def test_first_order_lag_matches_the_exponential_exactly():
    r = run([Step("u", time_s=0.0), LTI("lag", num=[1.0], den=[0.2, 1.0])], [("u.y", "lag.u")])
    np.testing.assert_allclose(r["lag.y"], 1.0 - np.exp(-r.time / 0.2), rtol=0, atol=1e-12)


def test_roll_model_eq28_step_response_is_exact_at_the_samples():
    K, a = 2687.0, 15.36  # eq. (28): 2687 / (s^2 (s + 15.36))
    b = LTI("roll", num=[K], den=[1.0, a, 0.0, 0.0], input_unit="1", output_unit="rad")
    r = run([Step("u", time_s=0.0, final=0.01), b], [("u.y", "roll.u")], stop=0.5)
    t = r.time
    exact = 0.01 * K * (t ** 2 / (2 * a) - t / a ** 2 + (1 - np.exp(-a * t)) / a ** 3)
    np.testing.assert_allclose(r["roll.y"], exact, rtol=1e-9, atol=1e-12)
    assert not b.feedthrough
    assert [p.unit for p in b.outputs] == ["rad"]


def test_feedthrough_follows_the_discretised_d():
    tustin = LTI("t", num=[1.0], den=[0.2, 1.0], method="tustin")
    tustin.bind(1e-3)
    assert tustin.feedthrough        # the bilinear map gives Dd != 0
    lead = LTI("l", num=[2.0, 1.0], den=[0.1, 1.0])
    lead.bind(1e-3)
    assert lead.feedthrough          # D = 20 already in continuous time
    r = run([Step("u", time_s=0.0), LTI("l", num=[2.0, 1.0], den=[0.1, 1.0])], [("u.y", "l.u")], stop=0.01)
    assert r["l.y"][0] == pytest.approx(20.0)  # responds in the tick of the step


def test_discrete_model_runs_as_given_and_dt_must_match_the_rate():
    # y[k+1] = 0.5 y[k] + u[k]  (z-domain: 1 / (z - 0.5)), sampled at 10 ms
    b = LTI("d", num=[1.0], den=[1.0, -0.5], dt_s=0.01)
    r = run([Step("u", time_s=0.0), b], [("u.y", "d.u")], stop=0.1, rates={"d": 100.0})
    y = r["d.y"][::10]
    expect = [sum(0.5 ** j for j in range(k)) for k in range(len(y))]
    np.testing.assert_allclose(y, expect, atol=1e-14)
    s = System(step_s=1e-3).add(Step("u")).add(LTI("d", num=[1.0], den=[1.0, -0.5], dt_s=0.01))
    s.connect("u.y", "d.u")
    with pytest.raises(ValidationErrors, match="dt_s = 0.01 s but the block runs every 0.001 s"):
        s.validate()


def test_continuous_model_is_discretised_at_its_own_rate():
    r = run([Step("u", time_s=0.0), LTI("lag", num=[1.0], den=[0.2, 1.0])], [("u.y", "lag.u")],
            stop=0.2, rates={"lag": 100.0})
    t, y = r.time, r["lag.y"]
    held = 0.01 * np.floor(np.round(t / 0.01, 9))  # value of the last update, held 10 ticks
    np.testing.assert_allclose(y, 1.0 - np.exp(-held / 0.2), atol=1e-12)


def test_mimo_state_space_with_named_ports_matches_python_control():
    A = [[0.0, 1.0], [-4.0, -0.4]]
    B = [[0.0, 0.0], [1.0, 0.5]]
    C = [[1.0, 0.0], [0.0, 1.0]]
    b = LTI("ss", A=A, B=B, C=C, input_names=["f", "d"], output_names=["pos", "vel"])
    blocks = [Sine("f", frequency_hz=1.0), Step("d", time_s=0.3), b]
    r = run(blocks, [("f.y", "ss.f"), ("d.y", "ss.d")], stop=2.0)
    sysd = control.c2d(control.ss(A, B, C, np.zeros((2, 2))), 1e-3, "zoh")
    U = np.vstack([r["f.y"], r["d.y"]])
    ref = control.forced_response(sysd, T=r.time, U=U)
    np.testing.assert_allclose(np.vstack([r["ss.pos"], r["ss.vel"]]), ref.outputs, atol=1e-12)


def test_initial_state_and_state_roundtrip():
    b = LTI("x", A=[[-1.0]], B=[[1.0]], C=[[1.0]], x0=[2.0])
    r = run([Step("u", time_s=10.0), b], [("u.y", "x.u")], stop=1.0)
    np.testing.assert_allclose(r["x.y"], 2.0 * np.exp(-r.time), atol=1e-12)
    snap = b.get_state()
    b.u[0] = 1.0
    b.step(0.0, 1e-3)
    moved = b.get_state().copy()
    b.set_state(snap)
    b.step(0.0, 1e-3)
    np.testing.assert_array_equal(b.get_state(), moved)


@pytest.mark.parametrize("kw,match", [
    ({}, "got neither"),
    ({"num": [1], "den": [1, 1], "A": [[1]], "B": [[1]], "C": [[1]]}, "got both"),
    ({"num": [1, 2, 3], "den": [1, 1]}, "improper"),
    ({"num": [1], "den": [0, 1]}, "leading"),
    ({"num": [1], "den": [1, 1], "method": "magic"}, "method"),
    ({"num": [1], "den": [1, 1], "x0": [1, 2]}, "x0"),
    ({"num": [1], "den": [1, 1], "dt_s": -1}, "dt_s"),
    ({"A": [[1, 2]], "B": [[1]], "C": [[1]]}, "not a valid linear model"),
])
def test_bad_models_are_one_clear_error(kw, match):
    with pytest.raises(ConfigError, match=match):
        LTI("b", **kw)


def test_continuous_model_outside_a_system_needs_its_period():
    b = LTI("b", num=[1.0], den=[1.0, 1.0])
    with pytest.raises(ConfigError, match="period"):
        b.initialize(0.0)
    assert math.isclose(float(b.continuous.dcgain()), 1.0)
