"""Physics of the vehicle truth checked against the paper's equations (Hong et al. 2023).

Each test would fail if the truth's rigid body, motors, mixing or kinematics were wrong.
"""

import math

import numpy as np
import pytest
from scipy import signal

from bench.vehicle import load_vehicle
from benchmarks.vehicletruth import FlightSpec, Maneuver, simulate
from benchmarks.vehicletruth.flight import open_loop
from benchmarks.vehicletruth.kernel import X_INDEX

V = load_vehicle()
HOVER = V.mass_kg * V.gravity_m_s2 / (4 * V.thrust_gain_n)   # eq. 13


def _spec(**kw):
    kw.setdefault("log_rate_hz", 500)
    return FlightSpec(name="t", category="test", seed=1, **kw)


def _col(res, name):
    return res["state"][:, X_INDEX[name]]


def test_hover_trim_holds_the_vehicle_still():
    u = np.tile([HOVER, 0, 0, 0], (1000, 1))          # 2 s at m g / (4 b_T) per motor
    res = open_loop(_spec(), u)
    assert HOVER == pytest.approx(0.4803, abs=1e-4)
    for name in ("U", "V", "W", "P", "Q", "R"):
        assert np.abs(_col(res, name)).max() < 1e-12
    assert np.abs(_col(res, "Z") + 1.0).max() < 1e-12
    # 1 % more collective climbs at 4 b_T * 0.01 * HOVER / m (after the motor lag)
    res = open_loop(_spec(), np.tile([HOVER * 1.01, 0, 0, 0], (1000, 1)))
    a = 4 * V.thrust_gain_n * 0.01 * HOVER / V.mass_kg
    assert -_col(res, "W")[-1] == pytest.approx(a * (2.0 - 1 / V.motor_cutoff_rad_s), rel=2e-3)


def test_closed_loop_hover_commands_the_trim():
    rec = simulate(_spec(duration_s=20, log_rate_hz=200, maneuver=Maneuver(axes=())))
    f = rec.columns["f_t_cmd"][-2000:]
    assert f.mean() == pytest.approx(HOVER, rel=2e-3)


def _linear_response(K, t, amp, delay):
    """amp * K / (s^2 (s + w_m)) step response, delayed (eq. 28-31)."""
    sys = signal.lti([K], [1, V.motor_cutoff_rad_s, 0, 0])
    y = np.zeros_like(t)
    m = t >= delay
    _, y[m], _ = signal.lsim(sys, np.ones(m.sum()), t[m] - delay)
    return amp * y


@pytest.mark.parametrize("axis,col,state,K,sign", [
    ("roll", 1, "PHI", 2687.0, 1), ("pitch", 2, "THETA", 2687.0, 1), ("yaw", 3, "PSI", 220.6, 1),
    ("altitude", 0, "Z", 313.7, -1)])
def test_small_signal_step_matches_eq_28_to_31(axis, col, state, K, sign):
    """A small command step on a free 6-DOF vehicle in hover follows K / (s^2 (s + 15.36))."""
    n = 400                                           # 0.8 s at 500 Hz
    amp = 2e-4 if axis != "altitude" else 2e-3
    u = np.tile([HOVER, 0, 0, 0], (n, 1))
    u[:, col] += amp
    res = open_loop(_spec(), u)
    t = res["time"]
    y = _col(res, state)
    if axis == "altitude":
        y = y + 1.0                                    # z from hover at 1 m
    delay = 0.0 if axis == "altitude" else 0.06
    # the command is held from its tick (t = 0) on; the delay shifts it by 60 ms
    ref = _linear_response(K, t, amp, delay) * sign
    assert np.abs(y - ref).max() < 0.01 * np.abs(ref).max()
    if delay:
        assert np.abs(y[t < delay - 0.002]).max() < 1e-15   # nothing before the delay


def test_paper_gains_from_the_vehicle_file():
    w = V.motor_cutoff_rad_s
    assert 2 * V.arm_length_m * V.thrust_gain_n * w / V.ixx_kg_m2 == pytest.approx(2687, rel=1e-3)
    assert 4 * V.drag_gain_nm * w / V.izz_kg_m2 == pytest.approx(220.6, rel=1e-3)
    assert 4 * V.thrust_gain_n * w / V.mass_kg == pytest.approx(313.7, rel=1e-3)


def test_gyroscopic_coupling_sign_and_magnitude():
    """p' = (I_yy - I_zz) / I_xx * q r with no torque (eq. 4)."""
    q0, r0 = 0.8, -1.1
    u = np.tile([HOVER, 0, 0, 0], (5, 1))
    res = open_loop(_spec(), u, state={"Q": q0, "R": r0})
    dt = res["time"][1]
    p1 = _col(res, "P")[1]
    coeff = (V.iyy_kg_m2 - V.izz_kg_m2) / V.ixx_kg_m2
    assert coeff == pytest.approx(-0.54, abs=0.01)
    assert p1 / dt == pytest.approx(coeff * q0 * r0, rel=1e-3)
    assert p1 > 0   # (-0.54) * 0.8 * (-1.1) > 0


def test_euler_kinematics_at_a_tilted_attitude():
    """Euler rates of body rates at phi = 0.3, theta = 0.2 (eq. 2's T matrix)."""
    phi, th = 0.3, 0.2
    p, q, r = 0.1, -0.2, 0.3
    u = np.tile([HOVER, 0, 0, 0], (3, 1))
    st = {"PHI": phi, "THETA": th, "P": p, "Q": q, "R": r}
    res = open_loop(_spec(), u, state=st)
    dt = res["time"][1]
    # rates from one 2 ms tick (no torque acts; the rates barely change over it)
    d = (res["state"][1] - res["state"][0]) / dt
    s, c, t = math.sin(phi), math.cos(phi), math.tan(th)
    assert d[X_INDEX["PHI"]] == pytest.approx(p + s * t * q + c * t * r, rel=5e-3)
    assert d[X_INDEX["THETA"]] == pytest.approx(c * q - s * r, rel=5e-3)
    assert d[X_INDEX["PSI"]] == pytest.approx((s * q + c * r) / math.cos(th), rel=5e-3)


def test_mixing_clamps_each_motor_to_unit_range():
    """eq. 10 with each M_cmd clamped to [0, 1]: a huge roll command saturates M1 at 0, M3 at 1."""
    u = np.tile([HOVER, 0.9, 0, 0], (100, 1))      # past the 60 ms roll delay
    res = open_loop(_spec(), u)
    mc = res["state"][-1, X_INDEX["MC"]:X_INDEX["MC"] + 4]
    assert mc.tolist() == pytest.approx([0.0, HOVER, 1.0, HOVER])
