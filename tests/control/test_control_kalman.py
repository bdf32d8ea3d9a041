"""Kalman estimator blocks: discretisation, convergence from a wrong initial state, rates."""

import numpy as np
import pytest
from control_loops import AxisPlant, H, Noise, attitude_loop, step_metrics

from bench.control.kalman import KalmanEstimator
from bench.control.loader import controller_block, estimator_block
from bench.cosim.block import Block, Port
from bench.cosim.master import Master
from bench.cosim.system import System

ROLL_LQG = "controllers/roll_lqg.yaml"


class Sine(Block):
    outputs = (Port("y", "1"),)

    def __init__(self, name, *, amplitude, freq_hz):
        super().__init__(name)
        self.a, self.w = amplitude, 2 * np.pi * freq_hz

    def initialize(self, t0):
        self.output(t0)

    def output(self, t):
        self.y[0] = self.a * np.sin(self.w * t)

    def step(self, t, h):
        pass


@pytest.mark.parametrize("axis,poles", [
    ("roll", [-14.2, -24.6 + 24.4j, -24.6 - 24.4j]),
    ("yaw", [-15.2, -6.9 + 6.7j, -6.9 - 6.7j]),
    ("altitude", [-28.8, -6.9 + 7.4j, -6.9 - 7.4j]),
])
@pytest.mark.parametrize("rate_hz", [50.0, 100.0, 200.0])
def test_discrete_filter_poles_map_to_the_continuous_design(axis, poles, rate_hz):
    Q, R = (3e-3, [3.385e-5, 0.505]) if axis == "altitude" else (1e-2, [2.5e-4, 5e-2])
    kf = KalmanEstimator("kf", axis=axis, Q=Q, R=R, rate_hz=rate_hz)
    cont = np.sort_complex(kf.poles)
    disc = np.sort_complex(kf.discrete_poles())
    # the discrete design keeps the continuous bandwidth at any estimator rate (within 1.5 %)
    for z in cont:
        assert np.min(np.abs(disc - z)) < 0.015 * abs(z)
    for p in poles:  # and the continuous design is the paper's (Tables 3-4, printed digits)
        assert np.min(np.abs(cont - p)) < 0.02 * abs(p)


def _open_loop(kf, *, noise=None, seed=0, amplitude=0.02):
    s = System(step_s=H)
    s.add(Sine("u", amplitude=amplitude, freq_hz=1.0))
    s.add(AxisPlant("plant", axis="roll"))
    s.add(kf)
    s.connect("u.y", "plant.cmd").connect("u.y", "kf.cmd")
    a, r = "plant.angle", "plant.rate"
    if noise is not None:
        s.add(Noise("n", sigmas=noise, units=("rad", "rad/s"), seed=seed))
        s.connect(a, "n.u0").connect(r, "n.u1")
        a, r = "n.y0", "n.y1"
    s.connect(a, "kf.angle").connect(r, "kf.rate")
    return Master(s).run(3.0)


def test_converges_from_a_wrong_initial_state():
    x0 = (0.3, -2.0, 20.0)  # rad, rad/s, rad/s2: far from the plant's zero state
    wrong = _open_loop(KalmanEstimator("kf", axis="roll", x0=x0))
    right = _open_loop(KalmanEstimator("kf", axis="roll"))
    t = wrong.time
    names = ("angle", "rate", "accel")
    # the initial-state error: difference of the two runs (the filter is linear)
    diff = np.vstack([wrong[f"kf.{n}"] - right[f"kf.{n}"] for n in names])
    assert abs(diff[2, 0]) > 10  # it really started wrong
    e = np.linalg.norm(diff, axis=0)
    # decays at least as fast as the slowest Kalman pole (-14.2 rad/s) says, to nothing
    assert e[300] < e[100] * np.exp(-14.2 * 0.2) * 3
    assert np.max(e[t > 1.5]) < 1e-6
    # and the estimate converges to the true state: residual error (the 1 kHz plant vs the
    # 100 Hz sampled command) is < 2 % of each signal's amplitude at the update instants
    sample = (np.arange(t.size) % 10 == 0) & (t > 1.0)
    for n in names:
        truth = wrong[f"plant.{n}"][sample]
        err = wrong[f"kf.{n}"][sample] - truth
        assert np.max(np.abs(err)) < 0.02 * np.max(np.abs(truth)), n


def test_filters_measurement_noise_and_estimates_acceleration():
    sig = (np.sqrt(2.5e-4), np.sqrt(5e-2))
    res = _open_loop(KalmanEstimator("kf", axis="roll"), noise=sig, seed=4, amplitude=0.1)
    late = (res.time > 0.5) & (np.arange(res.time.size) % 10 == 0)  # update instants
    raw = res["n.y1"][late] - res["plant.rate"][late]
    est = res["kf.rate"][late] - res["plant.rate"][late]
    assert np.std(est) < 0.6 * np.std(raw)  # smoother than the raw gyro (paper Fig. 28)
    raw_a = res["n.y0"][late] - res["plant.angle"][late]
    est_a = res["kf.angle"][late] - res["plant.angle"][late]
    assert np.std(est_a) < 0.5 * np.std(raw_a)
    # the unmeasured acceleration is tracked through the noise
    acc_err = res["kf.accel"][late] - res["plant.accel"][late]
    assert np.sqrt(np.mean(acc_err ** 2)) < 0.3 * np.std(res["plant.accel"][late])


@pytest.mark.parametrize("est_rate", [50.0, 200.0])
def test_estimator_rate_differs_from_controller_rate(est_rate):
    ctrl = controller_block("ctrl", ROLL_LQG, step_s=H)
    kf = estimator_block("kf", ROLL_LQG, step_s=H)
    kf_other = KalmanEstimator("kf", axis="roll", rate_hz=est_rate, step_s=H)
    assert kf_other.period_ticks != ctrl.period_ticks == 10
    ref = attitude_loop(ctrl, estimator=kf).run(3.0)
    ctrl2 = controller_block("ctrl", ROLL_LQG, step_s=H)
    res = attitude_loop(ctrl2, estimator=kf_other).run(3.0)
    r = np.deg2rad(10)
    ts, os_, peak = step_metrics(res.time, res["plant.angle"], res["ctrl.cmd"], r)
    assert ts <= 1.0 and os_ < 5.0 and peak < 0.3
    # the estimate is refreshed at its own rate: held for 1000/est_rate ticks
    ang = res["kf.angle"]
    changes = np.flatnonzero(np.diff(ang[100:2000]) != 0)
    assert np.all(np.diff(changes) % round(1000 / est_rate) == 0)
    # and the response stays close to the 100 Hz estimator's
    assert np.max(np.abs(res["plant.angle"] - ref["plant.angle"])) < 0.1 * r


def test_altitude_estimator_ports_and_hover_offset():
    kf = KalmanEstimator("kf", axis="altitude", Q=3e-3, R=[3.385e-5, 0.505])
    assert [p.name for p in kf.inputs] == ["cmd", "height", "acc"]
    assert [p.name for p in kf.outputs] == ["height", "climb_rate", "accel"]
    kf.initialize(0.0)
    # at hover (cmd = mg / 4 b_T, eq. 13) and zero measurements the estimate stays at zero
    kf.u[:] = [kf.offset, 0.0, 0.0]
    for k in range(100):
        kf.output(k * 0.01)
        kf.step(k * 0.01, 0.01)
    assert np.allclose(kf.y, 0.0, atol=1e-12)
    assert kf.offset == pytest.approx(1.789 * 9.81 / (4 * 9.134))
