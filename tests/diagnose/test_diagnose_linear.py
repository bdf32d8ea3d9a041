"""Replay machinery against independent references (fine-grid ZOH simulation, plain loops)."""

import numpy as np
import pytest
from scipy import linalg, signal

from bench.plants import lti
from bench.plants.effects import apply_static, backlash, rate_limit, rate_limit_mean

ROLL = ([2687.0], [1.0, 15.36, 0.0, 0.0])  # paper eq. 28


def _fine_reference(u, h, sub, delay_ticks, num, den):
    """ZOH input at h, simulated on a grid h/sub with an integer delay of fine ticks."""
    uf = np.repeat(u, sub)
    uf = np.concatenate([np.full(delay_ticks, u[0]), uf[:uf.size - delay_ticks]])
    sysd = signal.cont2discrete(signal.tf2ss(num, den), h / sub, method="zoh")
    _, y, _ = signal.dlsim(sysd[:4] + (h / sub,), uf)
    return y[::sub, 0]


@pytest.mark.parametrize("delay", [0.0, 0.005, 0.0125, 0.06, 0.0615])
def test_fractional_delay_matches_fine_grid(delay):
    rng = np.random.default_rng(5)
    h, sub = 0.005, 20
    u = rng.normal(0, 0.01, 400)
    ref = _fine_reference(u, h, sub, int(round(delay / (h / sub))), *ROLL)
    got = lti.discrete_tf(lti.from_tf(*ROLL), h, delay).simulate(u)[0]
    assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_actuator_lag_and_damping_transfer_functions():
    m = lti.from_tf(*ROLL)
    lag = lti.with_actuator_lag(m, 15.0)
    num, den = lti.to_tf(lag)
    # 2687*15 / (s^2 (s+15.36)(s+15))
    expect_den = np.polymul([1, 15.36, 0, 0], [1, 15.0])
    assert np.allclose(den / den[0], expect_den, atol=1e-6)
    assert np.isclose(num[-1] / den[0], 2687 * 15)
    damp = lti.with_damping(m, 3.0)
    num, den = lti.to_tf(damp)
    # G s/(s+c) = 2687 / (s (s+15.36)(s+3)): one integrator cancelled
    assert np.allclose(np.trim_zeros(den / den[0], "f"), np.polymul([1, 15.36, 0], [1, 3.0]), atol=1e-8)
    assert damp.order == 2


def test_pole_error_moves_the_motor_pole_and_keeps_its_unit_dc_gain():
    m = lti.from_tf(*ROLL)
    assert lti.nominal_pole(m) == pytest.approx(15.36)
    moved = lti.with_pole_factor(m, 0.5)
    num, den = lti.to_tf(moved)
    # 2687/(s^2 (s+15.36)) = (2687/15.36) * 15.36/(s+15.36) / s^2 -> (2687/15.36) * 7.68/(s+7.68) / s^2
    assert np.allclose(den / den[0], [1, 7.68, 0, 0], atol=1e-9)
    assert np.isclose(num[-1] / den[0], 2687 * 0.5)
    assert moved.order == 2
    assert lti.nominal_pole(lti.from_tf([1.0], [1.0, 0.0, 0.0])) is None  # no such pole


def test_expm_small_matches_scipy():
    M = np.array([[0, 1, 0, 0], [0, -3, 1, 0], [0, 0, -15.36, 2687], [0, 0, 0, 0]]) * 0.0037
    assert np.allclose(lti.expm_small(M), linalg.expm(M), rtol=1e-12, atol=1e-12)


def _loop_backlash(u, w):
    y, out = u[0], []
    for x in u:
        y = min(max(y, x - w / 2), x + w / 2)
        out.append(y)
    return np.array(out)


def _loop_rate(u, step):
    y, out = u[0], []
    for x in u:
        y += min(max(x - y, -step), step)
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("w", [1e-3, 0.02, 0.2])
def test_backlash_scan_equals_loop(w):
    u = np.cumsum(np.random.default_rng(1).normal(0, 0.01, 3000))
    assert np.array_equal(backlash(u, w), _loop_backlash(u, w))


@pytest.mark.parametrize("step", [1e-3, 0.01, 1.0])
def test_rate_limit_equals_loop(step):
    u = np.random.default_rng(2).normal(0, 0.03, 3000)
    assert np.allclose(rate_limit(u, step), _loop_rate(u, step), atol=1e-12, rtol=0)


def test_rate_limit_mean_is_the_ramp_average():
    # a step of 1 through a limiter of 0.4 per sample: ramps 0 -> 0.4 -> 0.8 -> 1.0 (meets at 1/2 sample)
    u = np.array([0.0, 1.0, 1.0, 1.0, 1.0])
    m = rate_limit_mean(u, 0.4)
    assert np.allclose(m, [0.0, 0.2, 0.6, 1.0 - 0.2 * 0.2 / 0.8, 1.0])


def test_deadzone_and_quantization():
    u = np.array([-0.3, -0.05, 0.0, 0.04, 0.2])
    assert np.allclose(apply_static("deadzone", 0.05, u, 0.005), [-0.25, 0, 0, 0, 0.15])
    assert np.allclose(apply_static("quantization", 0.1, u, 0.005), [-0.3, -0.0, 0, 0, 0.2])


def test_truth_simulator_does_not_import_the_diagnosis():
    """The concealed data must come from an independent implementation (issue 9)."""
    import ast
    from pathlib import Path

    files = sorted((Path(__file__).parents[2] / "benchmarks" / "truthsim").glob("*.py"))
    assert len(files) >= 3
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            # the diagnosis's model code lives in bench.diagnose and, since issue 17, in the
            # card modules of bench.plants
            model_code = ("bench.diagnose", "bench.plants.cards", "bench.plants.card_block",
                          "bench.plants.lti", "bench.plants.effects", "bench.plants.friction")
            assert not any(m.startswith(model_code) for m in mods), f"{f.name} imports {mods}"


def test_friction_kernel_equals_the_python_loop_and_sticks():
    from bench.plants.friction import friction_sim

    rng = np.random.default_rng(3)
    a = rng.normal(0, 10, 4000) * np.repeat(rng.uniform(0, 1, 40), 100)
    c_out = friction_sim(a, 5.0, 0.3, 0.005)
    py_out = friction_sim(a, 5.0, 0.3, 0.005, compiled=False)
    assert np.array_equal(c_out, py_out)
    # from rest, a push below the friction level is held exactly; above it, friction is -level
    held = friction_sim(np.full(50, 4.0), 5.0, 0.0, 0.005)
    assert np.array_equal(held, np.full(50, -4.0))
    slide = friction_sim(np.full(50, 8.0), 5.0, 0.0, 0.005)
    assert np.allclose(slide, -5.0)
    # released after sliding: the body decelerates at the friction level, stops, and sticks
    push = np.concatenate([np.full(20, 8.0), np.zeros(60)])
    f = friction_sim(push, 5.0, 0.0, 0.005)
    v = np.cumsum((push + f) * 0.005)
    assert v[19] == pytest.approx(20 * 0.005 * 3.0)
    stop = int(np.argmax(np.abs(v[20:]) < 1e-12)) + 20
    assert stop == pytest.approx(20 + 0.3 / (5.0 * 0.005), abs=1) and np.all(np.abs(v[stop:]) < 1e-12)
