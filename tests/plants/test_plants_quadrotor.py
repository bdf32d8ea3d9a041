"""Physics of the nonlinear quadrotor (eq. 1-11): hover, mixing signs, rigs, disturbances,
efficiency, saturation, parameters -- on the Python plant in a bench System, and on the FMU
where the behaviour lives in the C code (bad parameters)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plants_support import FMUPlant, PyPlant

from bench.cosim.block import Block, Port
from bench.cosim.master import simulate
from bench.cosim.registry import make_block
from bench.cosim.system import System
from bench.errors import ConfigError
from bench.plants.quadrotor import OUTPUT_GROUPS, OUTPUT_NAMES, QuadrotorBlock
from bench.vehicle import load_vehicle

V = load_vehicle()
HOVER = V.hover_command


class Hold(Block):
    """Constant outputs (a test source; ``values`` name -> value)."""

    def __init__(self, name, values):
        self.outputs = tuple(Port(k, "*") for k in values)
        super().__init__(name)
        self.y[:] = list(values.values())

    def step(self, t, h):
        pass


def fly(plant: QuadrotorBlock, stop_s: float, **held):
    """Simulate ``plant`` with the inputs in ``held`` (name -> value) at 1 kHz."""
    s = System(step_s=1e-3).add(plant)
    if held:
        s.add(Hold("src", held))
        for k in held:
            s.connect(f"src.{k}", f"plant.{k}")
    return simulate(s, stop_s)


def test_hover_holds_altitude_within_1_mm_for_10_s():
    r = fly(QuadrotorBlock("plant"), 10.0, f_t_cmd=HOVER)
    assert np.max(np.abs(r["plant.height"])) < 1e-3
    assert np.allclose(r["plant.acc_z"], -V.gravity_m_s2)  # the IMU reads -g at hover
    assert np.allclose(r["plant.thrust_1"], V.mass_kg * V.gravity_m_s2 / 4)


def test_hover_on_the_fmu_holds_altitude(quadrotor_fmu):
    fmu = FMUPlant(quadrotor_fmu, input_names=["f_t_cmd"])
    hmax = 0.0
    for k in range(10_000):
        fmu.step(k * 1e-3, 1e-3, [HOVER])
        hmax = max(hmax, abs(fmu.y[OUTPUT_NAMES.index("height")]))
    fmu.close()
    assert hmax < 1e-3


def test_unconnected_inputs_default_to_hover_and_rest():
    # only the plant: every input takes its Port default (hover, zero torques, efficiency 1)
    r = fly(QuadrotorBlock("plant"), 2.0)
    assert np.max(np.abs(r["plant.z"])) < 1e-9
    assert np.max(np.abs(r["plant.phi"])) == 0.0


@pytest.mark.parametrize("port, angle", [("tau_x_cmd", "phi"), ("tau_y_cmd", "theta"),
                                         ("tau_z_cmd", "psi")])
def test_positive_torque_command_turns_positively(port, angle):
    r = fly(QuadrotorBlock("plant"), 0.5, **{port: 0.01})
    assert r[f"plant.{angle}"][-1] > 0
    others = {"phi", "theta", "psi"} - {angle}
    for o in others:
        assert abs(r[f"plant.{o}"][-1]) < 1e-9


def test_roll_matches_eq_28_on_the_roll_rig():
    # on the roll rig, phi(t) for a step u is exactly K u (t^3/6 ... ) of K/(s^2 (s + w))
    u, T = 0.002, 0.4
    r = fly(QuadrotorBlock("plant", rig="roll"), T, tau_x_cmd=u)
    K, w = V.axis_gain("roll"), V.motor_cutoff_rad_s
    t = r.time
    exact = K * u * (t * t / (2 * w) - t / w**2 + (1 - np.exp(-w * t)) / w**3)
    assert np.allclose(r["plant.phi"], exact, rtol=1e-8, atol=1e-12)


def test_roll_rig_cannot_yaw_or_translate():
    r = fly(QuadrotorBlock("plant", rig="roll"), 2.0, tau_x_cmd=0.002, tau_z_cmd=0.05,
            tau_y_cmd=0.02, f_t_cmd=0.9, f_wx=3.0, tau_wz=0.1)
    assert abs(r["plant.phi"][-1]) > 0.1
    for name in ("psi", "theta", "r", "q", "x", "y", "z", "vx", "vy", "vz"):
        assert np.all(r[f"plant.{name}"] == 0.0), name
    # the IMU sits on the pivot: it reads gravity only, -g R^T e_z
    phi = r["plant.phi"]
    assert np.allclose(r["plant.acc_y"], -V.gravity_m_s2 * np.sin(phi))
    assert np.allclose(r["plant.acc_z"], -V.gravity_m_s2 * np.cos(phi))


def test_yaw_rig_turns_about_z_only():
    r = fly(QuadrotorBlock("plant", rig="yaw"), 1.0, tau_z_cmd=0.05, tau_x_cmd=0.05)
    assert r["plant.psi"][-1] > 0.05
    assert np.all(r["plant.phi"] == 0.0) and np.all(r["plant.p"] == 0.0)


def test_altitude_rig_moves_vertically_only():
    r = fly(QuadrotorBlock("plant", rig="altitude"), 1.0, f_t_cmd=HOVER * 1.1, tau_x_cmd=0.05)
    assert r["plant.height"][-1] > 0.05
    assert np.all(r["plant.phi"] == 0.0) and np.all(r["plant.x"] == 0.0)


def test_rig_refuses_motion_it_holds():
    with pytest.raises(ConfigError, match="r0: the roll rig holds this motion"):
        QuadrotorBlock("plant", rig="roll", r0=0.1)
    with pytest.raises(ConfigError, match="rig: expected one of free, roll"):
        QuadrotorBlock("plant", rig="spin")


def test_disturbance_force_shows_in_accelerometer_and_motion():
    m = V.mass_kg
    r = fly(QuadrotorBlock("plant"), 1.0, f_wx=2.0, f_wz=-1.0)
    # specific force of eq. (3): (-f_t e_z + f_w) / m, with f_t = m g at hover
    assert r["plant.acc_x"][-1] == pytest.approx(2.0 / m, rel=1e-12)
    assert r["plant.acc_z"][-1] == pytest.approx((-m * V.gravity_m_s2 - 1.0) / m, rel=1e-12)
    assert r["plant.x"][-1] == pytest.approx(0.5 * 2.0 / m, rel=1e-9)   # x = a t^2 / 2
    assert r["plant.height"][-1] == pytest.approx(0.5 * 1.0 / m, rel=1e-9)


def test_disturbance_torque_accelerates_roll():
    r = fly(QuadrotorBlock("plant", rig="roll"), 0.5, tau_wx=0.01)
    assert r["plant.p"][-1] == pytest.approx(0.01 / V.ixx_kg_m2 * 0.5, rel=1e-9)


def test_motor_efficiency_drop_reduces_thrust_and_rolls_right():
    # M1 is on the right (+y): losing half of it rolls the vehicle right (+phi) and, as M1 spins
    # clockwise (-tau_z drag), leaves a net +tau_z
    r = fly(QuadrotorBlock("plant"), 1.0, eff_1=0.5)
    hover_thrust = V.mass_kg * V.gravity_m_s2 / 4
    w = V.motor_cutoff_rad_s
    expect = hover_thrust * (0.5 + 0.5 * math.exp(-w * 1.0))   # first-order lag of eq. (8)
    assert r["plant.thrust_1"][-1] == pytest.approx(expect, rel=1e-9)
    assert r["plant.thrust_3"][-1] == pytest.approx(hover_thrust, rel=1e-12)
    assert r["plant.phi"][-1] > 0.1
    assert r["plant.r"][-1] > 0


def test_saturation_flags_clamped_motors():
    r = fly(QuadrotorBlock("plant"), 0.2, f_t_cmd=0.95, tau_x_cmd=0.1)
    # M1 = 0.85, M3 = 1.05 (clamped); M2 = M4 = 0.95
    assert r["plant.sat_3"][-1] == 1.0
    assert r["plant.sat_1"][-1] == 0.0 and r["plant.sat_2"][-1] == 0.0
    assert r["plant.thrust_3"][-1] < V.thrust_gain_n  # clamped at M = 1 -> at most b_T


def test_motor_mode_equals_mixed_commands():
    a = QuadrotorBlock("plant")
    b = QuadrotorBlock("plant", input_mode="motors")
    ra = fly(a, 0.5, f_t_cmd=0.5, tau_x_cmd=0.01, tau_y_cmd=-0.02, tau_z_cmd=0.03)
    f, tx, ty, tz = 0.5, 0.01, -0.02, 0.03
    rb = fly(b, 0.5, m1_cmd=f - tx - tz, m2_cmd=f - ty + tz, m3_cmd=f + tx - tz, m4_cmd=f + ty + tz)
    for name in ("phi", "theta", "psi", "z"):
        assert np.allclose(ra[f"plant.{name}"], rb[f"plant.{name}"], rtol=1e-12, atol=1e-15)


def test_parameter_changes_take_effect():
    heavy = fly(QuadrotorBlock("plant", overrides={"mass_kg": 2 * V.mass_kg}), 1.0, f_t_cmd=HOVER)
    # motors start at the heavy hover thrust and lag down to the old command: the down
    # acceleration is g/2 (1 - exp(-w t)), integrated twice
    g, w, t = V.gravity_m_s2, V.motor_cutoff_rad_s, 1.0
    z = 0.5 * g * (t * t / 2 - t / w + (1 - math.exp(-w * t)) / w**2)
    assert heavy["plant.height"][-1] == pytest.approx(-z, rel=1e-8)
    # default f_t_cmd follows the mass: hover again
    assert abs(fly(QuadrotorBlock("plant", overrides={"mass_kg": 2.0}), 1.0)["plant.height"][-1]) < 1e-9
    stiff = fly(QuadrotorBlock("plant", rig="roll", overrides={"ixx_kg_m2": 2 * V.ixx_kg_m2}), 0.5,
                tau_x_cmd=0.002)
    base = fly(QuadrotorBlock("plant", rig="roll"), 0.5, tau_x_cmd=0.002)
    assert stiff["plant.phi"][-1] == pytest.approx(base["plant.phi"][-1] / 2, rel=1e-9)


def test_parameters_from_a_vehicle_file(tmp_path):
    f = tmp_path / "vehicle.yaml"
    f.write_text("mass_kg: 3.0\n")
    b = QuadrotorBlock("plant", params=f)
    assert b.vehicle.mass_kg == 3.0 and b.inputs[0].default == pytest.approx(3.0 * 9.81 / (4 * 9.134))


@pytest.mark.parametrize("overrides, message", [
    ({"mass_kg": -1.0}, "mass_kg: expected a number >= 0.001 and <= 1000 kg, got -1.0"),
    ({"ixx_kg_m2": -0.02}, "ixx_kg_m2: expected a number >= 1e-08 and <= 10000 kg m2, got -0.02"),
    ({"izz_kg_m2": 0.0}, "izz_kg_m2: expected a number >= 1e-08 and <= 10000 kg m2, got 0.0"),
    ({"mass_kg": 1e308}, "mass_kg: expected a number >= 0.001 and <= 1000 kg, got 1e+308"),
    ({"mass_kgg": 1.0}, "unknown key 'mass_kgg' (did you mean 'mass_kg'?)"),
])
def test_bad_parameters_are_refused_with_a_clear_message(overrides, message):
    with pytest.raises(ConfigError) as exc:
        QuadrotorBlock("plant", overrides=overrides)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)  # one line


def test_bad_parameters_from_yaml_name_the_block():
    with pytest.raises(ConfigError, match=r"cases.yaml:7: block 'plant' \(quadrotor\): unknown "
                                          r"parameter 'ridg' \(did you mean 'rig'\?\)"):
        make_block("quadrotor", "plant", {"ridg": "roll"}, where="cases.yaml:7")
    with pytest.raises(ConfigError, match="theta0"):
        make_block("quadrotor", "plant", {"theta0": 2.0})


@pytest.mark.parametrize("name, value, message", [
    ("mass_kg", -1.0, "mass_kg must be > 0"),
    ("ixx_kg_m2", -0.1, "ixx_kg_m2 must be > 0"),
    ("rig", 7.0, "rig must be 0 (free)"),
])
def test_fmu_refuses_bad_parameters(quadrotor_fmu, name, value, message):
    # the FMU's log message reaches the block's error (FMI 2 through the process-wide logger
    # of bench.blocks.fmu, FMI 3 through the block's own logMessage callback)
    import re

    from bench.blocks.fmu import FMUBlock
    from bench.errors import FMUError

    block = FMUBlock("q", quadrotor_fmu, start={name: value})
    block.bind(1e-3)
    try:
        with pytest.raises(FMUError, match=re.escape(f"invalid parameters: {message}")):
            block.initialize(0.0)
    finally:
        block.terminate()


def test_output_groups_cover_every_output_once():
    grouped = [n for g in OUTPUT_GROUPS.values() for n in g]
    assert sorted(grouped) == sorted(OUTPUT_NAMES)
    assert set(OUTPUT_GROUPS) == {"position", "velocity", "attitude", "rates", "accel", "motors"}


def test_state_snapshot_restores_the_trajectory():
    p = PyPlant(input_names=["tau_x_cmd"])
    for k in range(100):
        p.step(k * 1e-3, 1e-3, [0.01])
    snap = p.block.get_state()
    for k in range(100, 200):
        p.step(k * 1e-3, 1e-3, [0.01])
    y1 = p.y.copy()
    p.block.set_state(snap)
    for k in range(100, 200):
        p.step(k * 1e-3, 1e-3, [0.01])
    assert np.array_equal(p.y, y1)


def test_substeps_default_follows_the_fmu_rule():
    # at h = 10 ms the plant takes 10 sub-steps like the FMU (ceil(h / 1 ms)); asking for 1
    # sub-step changes the result at RK4's error level only
    a = PyPlant(input_names=["tau_x_cmd"])
    b = PyPlant(input_names=["tau_x_cmd"], substeps=10)
    c = PyPlant(input_names=["tau_x_cmd"], substeps=1)
    for k in range(50):
        for p in (a, b, c):
            p.step(k * 0.01, 0.01, [0.01])
    assert np.array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    assert np.allclose(a.y, c.y, rtol=1e-6, atol=1e-9)


def test_fmu_state_snapshot_restores_the_trajectory(quadrotor_fmu):
    from bench.blocks.fmu import FMUBlock

    b = FMUBlock("plant", quadrotor_fmu)
    b.initialize(0.0)
    i = b.input_index("tau_x_cmd")
    b.u[i] = 0.01
    for k in range(100):
        b.step(k * 1e-3, 1e-3)
    snap = b.get_state()
    for k in range(100, 200):
        b.step(k * 1e-3, 1e-3)
    y1 = b.y.copy()
    b.set_state(snap)
    for k in range(100, 200):
        b.step(k * 1e-3, 1e-3)
    assert np.array_equal(b.y, y1) and y1[b.output_index("phi")] > 0
    b.terminate()
