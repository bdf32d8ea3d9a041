"""Thrust and drag stand fits (Sec. 3.1.3, eq. 5-9)."""

import numpy as np
import pytest
from sysid_records import OTHER, PAPER, stand_points

from bench.errors import DataError
from bench.sysid.thrust import consistency_percent, fit_static

COMMANDS = np.linspace(0.3, 0.9, 13)  # M*_cmd steps on the stand (ours)


def test_consistency_reproduces_the_papers_4_34_percent():
    # Sec. 3.1.3: b_omega = 756.6, K_T = 14.769e-6 give 8.4546 against the direct fit 8.8381
    assert 756.6 ** 2 * 14.769e-6 == pytest.approx(8.4546, abs=5e-4)  # rounded inputs
    assert consistency_percent(756.6, 14.769e-6, 8.8381) == pytest.approx(4.34, abs=0.005)
    # drag: b_omega^2 K_d = 0.12455 against 0.12973, "a 4% error"
    assert consistency_percent(756.6, 2.1758e-7, 0.12973) == pytest.approx(4.0, abs=0.05)


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
@pytest.mark.parametrize("seed", [0, 1])
def test_thrust_stand(v, seed):
    rng = np.random.default_rng(seed)
    speed, thrust = stand_points(v, COMMANDS, rng=rng)
    fit = fit_static(COMMANDS, speed, thrust)
    assert fit.b_omega == pytest.approx(v["b_omega"], rel=0.01)
    assert fit.coeff == pytest.approx(v["k_t"], rel=0.06)
    # the generator is consistent: b_T = b_omega^2 K_T
    assert fit.gain == pytest.approx(v["b_omega"] ** 2 * v["k_t"], rel=0.05)
    assert fit.consistency_percent < 6
    assert 0.95 < fit.r2 <= 1


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
def test_drag_stand_and_modified_commands(v):
    rng = np.random.default_rng(7)
    speed, torque = stand_points(v, COMMANDS, load="drag", rng=rng)
    fit = fit_static(COMMANDS, speed, torque, kind="drag")
    assert fit.coeff == pytest.approx(v["k_d"], rel=0.06)
    # the same points given as M_cmd = (M*)^2 with --modified give the same answer
    fit2 = fit_static(COMMANDS ** 2, speed, torque, kind="drag", modified=True)
    assert fit2.gain == pytest.approx(fit.gain, rel=1e-9)
    assert fit2.b_omega == pytest.approx(fit.b_omega, rel=1e-9)


def test_pwm_commands_are_squared():
    # exact data: thrust = b_T M_cmd with M_cmd = (M*)^2, speed = b_omega M*
    m_star = COMMANDS
    fit = fit_static(m_star, 756.6 * m_star, 9.134 * m_star ** 2)
    assert fit.gain == pytest.approx(9.134, rel=1e-9)
    assert fit.coeff == pytest.approx(9.134 / 756.6 ** 2, rel=1e-9)
    assert fit.consistency_percent == pytest.approx(0.0, abs=1e-9)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("args, match", [
    (([0.3, 0.5], [200, 300], [1, 2]), "at least 3 points, got 2"),
    (([0.5] * 5, [300] * 5, [2] * 5), "command: expected a varying"),
    (([0.3, 0.5, 0.7], [200, np.nan, 500], [1, 2, 3]), "speed: expected finite"),
    (([0.3, 0.5, 1.7], [200, 300, 500], [1, 2, 3]), r"in \[0, 1\]"),
])
def test_bad_input(args, match):
    with pytest.raises(DataError, match=match):
        fit_static(*args)
