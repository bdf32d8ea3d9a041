"""Run-time synthesis without python-control: the same gains as python-control.

bench's LQR and Kalman gains come from scipy.linalg directly (python-control costs 1.5-1.9 s to
import); these tests hold every shipped design to python-control's ``lqr``/``lqe``.  That a run
imports no python-control is checked in test_perf_gains_cache.py.
"""

from pathlib import Path

import control
import numpy as np
import pytest

from bench.control import design as d
from bench.control.loader import read_controller, synthesize

ROOT = Path(__file__).resolve().parents[2]
LQ_FILES = sorted(p for p in (ROOT / "controllers").glob("*.yaml")
                  if read_controller(p)[0].type in ("lqr", "lqg"))


def close(a, b, tol=1e-9):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b)))


def by_value(poles):
    return np.sort_complex(np.asarray(poles, complex).ravel())


def test_every_lq_file_is_found():
    assert len(LQ_FILES) >= 8  # roll/pitch/yaw LQR and LQG, altitude and position LQG


@pytest.mark.parametrize("path", LQ_FILES, ids=lambda p: p.stem)
def test_lqr_gains_equal_python_control(path):
    cfg, data = read_controller(path)
    dsg = synthesize(cfg, where_data=data)
    Q = np.diag(np.asarray(cfg.lq.Q, float))
    K, _, poles = control.lqr(dsg.Aa, dsg.Ba, Q, np.atleast_2d(cfg.lq.R))
    assert close(dsg.K, K)
    assert close(by_value(dsg.poles), by_value(poles))


@pytest.mark.parametrize("path", [p for p in LQ_FILES if read_controller(p)[0].type == "lqg"],
                         ids=lambda p: p.stem)
def test_kalman_gains_equal_python_control(path):
    cfg, data = read_controller(path)
    dsg = synthesize(cfg, where_data=data)
    Q, R = dsg.extra["est_Q"], dsg.extra["est_R"]
    L, _, poles = control.lqe(dsg.est_A, dsg.est_B, dsg.est_C, np.atleast_2d(Q), np.diag(R))
    assert close(dsg.est_L, L)
    assert close(by_value(dsg.est_poles), by_value(poles))


def test_controllability_and_observability_equal_python_control():
    rng = np.random.default_rng(4)
    A, B, C = rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), rng.normal(size=(3, 4))
    assert close(d.controllability(A, B), control.ctrb(A, B), 1e-12)
    assert close(d.observability(A, C), control.obsv(A, C), 1e-12)


def test_an_uncontrollable_model_is_still_refused():
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0], [0.0]])  # the second mode is not reached
    with pytest.raises(Exception, match="not controllable"):
        d.lqr_gain(A, B, [1.0, 1.0], 1.0)


@pytest.mark.parametrize("axis,motor,h", [("roll", True, 0.001), ("roll", False, 0.001),
                                          ("altitude", True, 0.01), ("yaw", False, 0.002)])
def test_linear_axis_plant_discretisation_is_python_controls(axis, motor, h):
    from bench.plants.linear import LinearAxisBlock, axis_ss

    blk = LinearAxisBlock("p", axis=axis, motor=motor)
    blk._discretise(h)
    ref = control.c2d(axis_ss(axis=axis, motor=motor), h, method="zoh")
    assert np.array_equal(blk._Ad, ref.A) and np.array_equal(blk._Bd, np.asarray(ref.B)[:, 0])
