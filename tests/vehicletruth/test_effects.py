"""Each hidden effect changes what it should, and nothing else it should not."""

import math

import numpy as np
import pytest

from bench.vehicle import load_vehicle
from benchmarks.vehicletruth import FlightSpec, Maneuver, simulate
from benchmarks.vehicletruth.controller import GAINS
from benchmarks.vehicletruth.flight import open_loop
from benchmarks.vehicletruth.kernel import X_INDEX

V = load_vehicle()
HOVER = V.hover_command


def _hover(effects, duration=30.0, **kw):
    """Mean commands over the last 10 s of a closed-loop hover with ``effects``."""
    kw.setdefault("maneuver", Maneuver(axes=()))
    rec = simulate(FlightSpec(name="h", category="test", seed=11, duration_s=duration,
                              log_rate_hz=200, effects=effects, **kw))
    c = rec.columns
    return {k: c[k][-2000:].mean() for k in c if k.endswith("_cmd")}, rec


@pytest.mark.parametrize("motor", [1, 2, 3, 4])
def test_weak_motor_gives_the_roll_yaw_thrust_ratio_of_the_notes(motor):
    """Trimmed hover with motor i at e: M_i = M_h / e, the others M_h (eq. 10 inverted):
    torque command (M3 - M1)/2 or (M4 - M2)/2 : yaw (M2 + M4 - M1 - M3)/4 : collective excess = 2 : 1 : 1."""
    e = 0.85
    cmd, _ = _hover({"motor_efficiency": {"motor": motor, "efficiency": e}})
    m = [HOVER] * 4
    m[motor - 1] = HOVER / e
    want = {"f_t_cmd": sum(m) / 4, "tau_x_cmd": (m[2] - m[0]) / 2, "tau_y_cmd": (m[3] - m[1]) / 2,
            "tau_z_cmd": (m[1] + m[3] - m[0] - m[2]) / 4}
    scale = abs(HOVER / e - HOVER) / 2
    for k, v in want.items():
        assert cmd[k] == pytest.approx(v, abs=0.02 * scale), k
    pair = "tau_x_cmd" if motor in (1, 3) else "tau_y_cmd"
    assert abs(cmd[pair] / cmd["tau_z_cmd"]) == pytest.approx(2.0, rel=0.03)   # sign: the spin
    assert abs(cmd[pair]) / (cmd["f_t_cmd"] - HOVER) == pytest.approx(2.0, rel=0.03)


def test_cg_offset_gives_a_roll_bias_from_total_thrust_and_no_yaw_bias():
    yc = 0.008
    cmd, _ = _hover({"cg_offset": {"x_m": 0.0, "y_m": yc}})
    # tau_x = y_cg * f_t about the centre of mass, compensated by 2 r b_T tau_x_cmd
    want = -yc * V.mass_kg * V.gravity_m_s2 / (2 * V.arm_length_m * V.thrust_gain_n)
    assert cmd["tau_x_cmd"] == pytest.approx(want, rel=0.03)
    assert abs(cmd["tau_z_cmd"]) < 0.02 * abs(want)
    assert abs(cmd["tau_y_cmd"]) < 0.02 * abs(want)
    assert cmd["f_t_cmd"] == pytest.approx(HOVER, rel=2e-3)


def test_imu_yaw_mount_mixes_pitch_into_the_measured_roll():
    psi_m = math.radians(3)
    spec = FlightSpec(name="m", category="test", seed=1, log_rate_hz=500,
                      effects={"imu_rotation": {"roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": psi_m}})
    # 0.1 s: the 5 ms fusion lag settles on the pitched attitude (no torque: it stays pitched)
    res = open_loop(spec, np.tile([HOVER, 0, 0, 0], (50, 1)), state={"THETA": 0.1})
    phi_meas, theta_meas = res["sensors"][-1, 0:2]
    # the notes: roll_meas ~ phi cos(psi_m) + theta sin(psi_m); exactly atan(tan(theta) sin(psi_m))
    assert phi_meas == pytest.approx(math.atan(math.tan(0.1) * math.sin(psi_m)), rel=1e-3)
    assert theta_meas == pytest.approx(0.1, rel=2e-3)
    base = open_loop(FlightSpec(name="n", category="test", seed=1, log_rate_hz=500),
                     np.tile([HOVER, 0, 0, 0], (50, 1)), state={"THETA": 0.1})
    assert abs(base["sensors"][-1, 0]) < 1e-12


def test_gyro_bias_offsets_the_rate_and_the_fusion_a_little():
    b = 0.01
    _, rec = _hover({"gyro_bias": {"p": b, "q": 0.0, "r": 0.0}})
    p = rec.columns["p"][-2000:]
    assert p.mean() == pytest.approx(b, rel=0.05)
    # the rate loop's integrator makes the measured rate equal the rate setpoint K_o (0 - phi):
    # the measured roll settles at -b / K_o (the true roll is b / w_c lower still)
    assert rec.columns["phi"][-2000:].mean() == pytest.approx(-b / GAINS["roll"]["ko"], rel=0.05)


def test_thrust_drift_makes_the_hover_command_rise():
    rate = -0.002
    rec = simulate(FlightSpec(name="d", category="test", seed=2, duration_s=40, log_rate_hz=100,
                              maneuver=Maneuver(axes=()), effects={"thrust_drift": {"rate_per_s": rate}}))
    t, f = rec.columns["time"], rec.columns["f_t_cmd"]
    m = t >= 5 - 1e-9
    # altitude hold needs f = hover / (1 + rate t)
    np.testing.assert_allclose(f[m].reshape(-1, 100).mean(1),
                               (HOVER / (1 + rate * t[m])).reshape(-1, 100).mean(1), rtol=3e-3)


def test_input_delay_effect_moves_the_response_onset():
    for d in (0.06, 0.09):
        spec = FlightSpec(name="d", category="test", seed=1, log_rate_hz=500,
                          effects={"input_delay": {"axis": "roll", "delay_s": d}} if d != 0.06 else {})
        u = np.tile([HOVER, 0, 0, 0], (100, 1))
        u[:, 1] += 1e-3
        res = open_loop(spec, u)
        p = res["state"][:, X_INDEX["P"]]
        onset = res["time"][np.flatnonzero(p > 0)[0]]
        assert onset == pytest.approx(d, abs=0.0021)


def test_quantization_effect_replaces_the_device_step():
    rec = simulate(FlightSpec(name="q", category="test", seed=5, duration_s=10,
                              effects={"quantization": {"output": "height", "step": 0.01}}))
    h = rec.columns["height"] / 0.01
    assert np.abs(h - np.round(h)).max() < 1e-9


def test_saturation_limits_the_delayed_roll_command():
    spec = FlightSpec(name="s", category="test", seed=1, log_rate_hz=500,
                      effects={"saturation": {"axis": "roll", "limit": 0.01}})
    u = np.tile([HOVER, 0.05, 0, 0], (100, 1))
    res = open_loop(spec, u)
    mc = res["state"][-1, X_INDEX["MC"]:X_INDEX["MC"] + 4]
    assert mc[2] - mc[0] == pytest.approx(0.02)


def test_coulomb_friction_holds_a_stand_below_its_level():
    spec = FlightSpec(name="f", category="test", seed=1, log_rate_hz=500, kind="stand_roll",
                      effects={"coulomb_friction": {"axis": "roll", "level": 1.0}})
    per_cmd = 2 * V.arm_length_m * V.thrust_gain_n / V.ixx_kg_m2      # rad/s^2 per unit command
    for amp, moves in ((0.9 / per_cmd, False), (1.5 / per_cmd, True)):
        u = np.tile([HOVER, amp, 0, 0], (500, 1))
        res = open_loop(spec, u)
        p = res["state"][:, X_INDEX["P"]]
        assert (np.abs(p).max() > 0) == moves
        if moves:
            # the applied acceleration 1.5 (1 - exp(-w tau)), tau after the 60 ms delay, breaks
            # away at tau_b = ln(3) / w, then p' = a - 1: integrate to t = 1 s
            w = V.motor_cutoff_rad_s
            tb, T = math.log(3) / w, 1.0 - 0.06
            want = 0.5 * (T - tb) - 1.5 / w * (math.exp(-w * tb) - math.exp(-w * T))
            assert p[-1] == pytest.approx(want, rel=2e-3)


def test_out_of_catalogue_effects_change_the_flight():
    base = simulate(FlightSpec(name="b", category="test", seed=4, duration_s=30))
    for eff in ({"bent_motor_mount": {"motor": 2, "tilt_rad": 0.03}},
                {"rotor_inertia": {"inertia_kg_m2": 3e-5}},
                {"propeller_flex": {"kappa": 0.4}},
                {"imu_board_mode": {"axis": "roll", "freq_hz": 5.0, "damping": 0.05, "gain": 2.0}},
                {"wind_gusts": {"force_n": 0.4, "torque_nm": 0.01, "bandwidth_rad_s": 3.0}},
                {"inertia_asymmetry": {"iyy_factor": 1.25}}):
        rec = simulate(FlightSpec(name="o", category="test", seed=4, duration_s=30, effects=eff))
        d = max(np.abs(rec.columns[k] - base.columns[k]).max() for k in ("phi", "theta", "psi"))
        dr = max(np.abs(rec.columns[k] - base.columns[k]).max() for k in ("p", "q", "r"))
        assert d > 0.005 or dr > 4 * 5.236e-3, eff   # an angle moved, or a rate beyond 4 sigma


def test_bent_mount_is_a_yaw_torque_r_T_sin_a():
    a = 0.03
    cmd, _ = _hover({"bent_motor_mount": {"motor": 2, "tilt_rad": a}})
    # 4 b_d tau_z + r T2 sin(a) = 0 with T2 = b_T (M_h + tau_z) (M2 = f - tau_y + tau_z, eq. 10)
    rbs = V.arm_length_m * V.thrust_gain_n * math.sin(a)
    want = -rbs * HOVER / (4 * V.drag_gain_nm + rbs)
    assert cmd["tau_z_cmd"] == pytest.approx(want, rel=0.01)


def test_ground_effect_lowers_the_hover_command_near_the_ground():
    lo, _ = _hover({"ground_effect": {"rotor_radius_m": 0.15}}, maneuver=Maneuver(axes=(), base_height_m=0.2))
    gain = 1 / (1 - (0.15 / (4 * 0.2)) ** 2)
    assert lo["f_t_cmd"] == pytest.approx(HOVER / gain, rel=3e-3)
