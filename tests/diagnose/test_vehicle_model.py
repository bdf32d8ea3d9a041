"""The vehicle model the whole-vehicle diagnosis replays is bench's quadrotor (eq. 1-11), and a
vehicle card flies it as a Block."""

import numpy as np
import pytest

from bench.plants import vehicle_model as vm
from bench.plants.cards import ModelCard, card_block
from bench.plants.quadrotor import QuadrotorBlock
from bench.vehicle import load_vehicle

NAMES = list(vm.OUTPUTS)


def _commands(n, h):
    t = np.arange(n) * h
    veh = load_vehicle()
    u = np.zeros((4, n))
    u[0] = veh.hover_command + 0.02 * np.sin(0.7 * t)
    u[1] = 0.01 * np.sign(np.sin(1.3 * t))
    u[2] = 0.008 * np.sin(2.1 * t)
    u[3] = 0.02 * np.sign(np.sin(0.5 * t + 1))
    return u


@pytest.mark.parametrize("rig", ["free", "roll", "yaw", "altitude"])
def test_batch_model_equals_the_python_plant(rig):
    """Exact motor lag + RK4 per sample against the plant at 50 RK4 sub-steps: the same physics."""
    veh = load_vehicle(None, {"delay_s": {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}})
    h, n = 0.005, 1200
    u = _commands(n, h)
    blk = QuadrotorBlock("p", rig=rig, substeps=50)
    blk.initialize(0.0)
    idx = [blk.output_index(o) for o in NAMES]
    ref = [blk.y[idx].copy()]
    for k in range(n):
        for j, port in enumerate(vm.COMMAND_PORTS):
            blk.u[blk.input_index(port)] = u[j, k]
        blk.step(k * h, h)
        ref.append(blk.y[idx].copy())
    ref = np.array(ref).T
    fx = vm.Effects()
    T, Th = vm.motor_thrusts(u, h, veh, fx, thrust0=np.full(4, veh.mass_kg * veh.gravity_m_s2 / 4))
    body = vm.Body(veh, rig, vm.Rows.of([fx]))
    S, D = vm.body_simulate(np.zeros((12, 1)), T[:, :, None], Th[:, :, None], h, body)
    z3 = np.zeros((1, 3))
    out = vm.sensor_outputs(S, D, T[:, :, None], veh, rig, z3, z3, z3, np.zeros((1, 2)), NAMES)
    err = np.max(np.abs(out[:, :, 0] - ref), axis=1)
    scale = np.maximum(np.max(np.abs(ref), axis=1), 1.0)
    assert np.all(err / scale < 1e-7), dict(zip(NAMES, err))


def test_vehicle_card_flies_like_the_plant_and_its_weak_motor_like_a_fault():
    plain = card_block("plant", ModelCard(kind="vehicle", output=NAMES))
    weak = card_block("plant", ModelCard(kind="vehicle", output=NAMES, effects=[
        {"name": "motor_efficiency", "parameters": {"motor": 2, "efficiency": 0.9}}]))
    qa, qb = QuadrotorBlock("plant"), QuadrotorBlock("plant")
    blocks = (plain, weak, qa, qb)
    for b in blocks:
        b.initialize(0.0)
    h = 0.001
    worst = [0.0, 0.0]
    for k in range(2000):
        t = k * h
        for b in blocks:
            b.u[b.input_index("tau_x_cmd")] = 0.01 * np.sin(3 * t)
            b.u[b.input_index("tau_z_cmd")] = 0.01
            b.u[b.input_index("f_t_cmd")] = 0.5
        qb.u[qb.input_index("eff_2")] = 0.9  # the plant's fault input: the same physics
        for b in blocks:
            b.step(t, h)
        scale = np.maximum(np.abs(qa.y), 1.0)
        worst[0] = max(worst[0], np.max(np.abs(plain.y - qa.y) / scale))
        worst[1] = max(worst[1], np.max(np.abs(weak.y - qb.y) / np.maximum(np.abs(qb.y), 1.0)))
    # two integration schemes of one physics (exact motor lag vs RK4 on it): rounding level
    assert worst[0] < 1e-7 and worst[1] < 1e-6
    assert np.max(np.abs(weak.y - plain.y)) > 1e-2  # and the weak motor does matter


def test_vehicle_card_sensor_effects_reach_the_outputs():
    card = ModelCard(kind="vehicle", output=NAMES, sensors={"phi": {"quantization": 0.01}},
                     effects=[{"name": "gyro_bias", "parameters": {"p": 0.02, "q": 0.0, "r": 0.0}},
                              {"name": "imu_rotation",
                               "parameters": {"roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": 0.1}}])
    b = card_block("plant", card)
    b.initialize(0.0)
    for k in range(800):
        b.u[b.input_index("tau_y_cmd")] = 0.004
        b.step(k * 0.001, 0.001)
    phi, theta, p = (b.y[b.output_index(n)] for n in ("phi", "theta", "p"))
    assert abs(phi / 0.01 - round(phi / 0.01)) < 1e-9  # on the quantiser's steps
    # a pitch seen by an IMU yawed 0.1 rad reads partly as a roll (the body itself does not roll)
    assert theta > 0.15 and abs(phi - np.sin(0.1) * theta) <= 0.0051
    assert p > 0.015  # the gyro bias


def test_vehicle_card_errors_name_the_field():
    with pytest.raises(ValueError, match="motor must be one of 1, 2, 3, 4"):
        ModelCard(kind="vehicle", output=["phi"], effects=[
            {"name": "motor_efficiency", "parameters": {"motor": 5, "efficiency": 0.9}}])
    with pytest.raises(ValueError, match="needs an axis"):
        ModelCard(kind="vehicle", output=["phi"], effects=[
            {"name": "input_delay", "parameters": {"delay_s": 0.05}}])
    with pytest.raises(ValueError, match="belongs on a vehicle card"):
        ModelCard(kind="transfer_function", input="u", output="y", num=[1], den=[1, 1], effects=[
            {"name": "cg_offset", "parameters": {"x_m": 0.01, "y_m": 0.0}}])
    with pytest.raises(ValueError, match="vehicle output 'roll'"):
        ModelCard(kind="vehicle", output=["roll"])


def test_a_stands_bearing_holds_below_its_friction_and_brakes_above_it():
    """Karnopp friction on a roll stand: a roll torque within the level leaves the body exactly
    still (a smoothed sign would let it creep); above it the body accelerates by the excess, and
    when it reverses it stops and sticks again."""
    veh = load_vehicle()
    level = 0.5  # rad/s^2, per unit inertia
    rows = vm.Rows(np.zeros((2, 2)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)),
                   np.array([[level, 0.0, 0.0]] * 2))
    body = vm.Body(veh, "roll", rows, horizontal=False)
    h, n = 0.005, 400
    hover = veh.mass_kg * veh.gravity_m_s2 / 4.0
    # row 0: torque 0.8 x the friction; row 1: 2 x the friction, reversed half-way
    tq = np.array([0.8, 2.0]) * level * veh.ixx_kg_m2
    dT = tq / (2.0 * veh.arm_length_m)  # tau_x = r (T3 - T1)
    sign = np.where(np.arange(n + 1) < n // 2, 1.0, -1.0)
    T = np.empty((n + 1, 4, 2))
    T[:] = hover
    T[:, 0] -= sign[:, None] * dT
    T[:, 2] += sign[:, None] * dT
    Th = 0.5 * (T[:-1] + T[1:])
    S, _ = vm.body_simulate(np.zeros((12, 2)), T, Th, h, body)
    p = S[:, 9]
    assert np.all(p[:, 0] == 0.0)  # held: not a creep of any size
    k = np.arange(5, n // 2 - 5)
    excess = (2.0 - 1.0) * level
    assert np.allclose(np.diff(p[k, 1]) / h, excess, rtol=1e-6)  # slides with the excess
    # reversed at n/2: the deceleration (torque + friction) brings it to rest, and it sticks
    # only if the reversed torque is within the level -- here it is not, so it slides back
    assert p[n // 2 - 1, 1] > 0 and p[-1, 1] < 0
    assert np.any(p[n // 2:, 1] == 0.0)  # it stopped on the way (a reversal sticks)
