"""Acceptance: the C FMU and the Python plant agree on every output within 1e-6 relative with a
1e-9 absolute floor, for FMI 2 and FMI 3."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plants_support import PD, assert_agree, chirp, doublet, run_pair

from bench.plants.quadrotor import OUTPUT_NAMES
from bench.vehicle import load_vehicle

HOVER = load_vehicle().hover_command
COMMANDS = ["f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd"]


def excitation(t):
    """Doublets then chirps on all four channels around hover (10 s)."""
    return [HOVER + doublet(t, 0.5, 0.5, 0.05) + chirp(t, 5.0, 10.0, 0.2, 3.0, 0.03),
            doublet(t, 1.0, 0.3, 0.01) + chirp(t, 5.0, 10.0, 0.5, 5.0, 0.004),
            doublet(t, 2.0, 0.3, 0.01) + chirp(t, 5.0, 10.0, 0.5, 5.0, 0.004),
            doublet(t, 3.0, 0.5, 0.05) + chirp(t, 5.0, 10.0, 0.3, 4.0, 0.03)]


def test_open_loop_doublets_and_chirps_agree(quadrotor_fmu):
    t, Yp, Yf = run_pair(quadrotor_fmu, COMMANDS, excitation, stop_s=10.0)
    # the excitation really moved every axis (the comparison is not of two resting plants)
    for name in ("phi", "theta", "psi", "z", "x", "y"):
        assert np.ptp(Yp[OUTPUT_NAMES.index(name)]) > 1e-3, name
    assert_agree(Yp, Yf)


def test_closed_loop_30_degree_roll_excursion_agrees(quadrotor_fmu):
    def ref(t):
        return (math.radians(30.0) if 1.0 <= t < 5.0 else 0.0, 0.0, 0.0, 0.0)

    t, Yp, Yf = run_pair(quadrotor_fmu, COMMANDS, lambda t: [HOVER, 0, 0, 0], stop_s=10.0,
                         controller=lambda: PD(HOVER, ref))
    phi = Yp[OUTPUT_NAMES.index("phi")]
    assert phi.max() > math.radians(25.0)  # it did roll out to about 30 degrees
    assert abs(phi[-1]) < math.radians(1.0)  # and back
    assert_agree(Yp, Yf)


def test_disturbances_efficiency_and_saturation_agree(quadrotor_fmu):
    names = COMMANDS + ["f_wx", "f_wy", "f_wz", "tau_wx", "tau_wy", "tau_wz",
                        "eff_1", "eff_2", "eff_3", "eff_4"]

    def inputs(t):
        gust = 0.5 if 0.5 <= t < 1.5 else 0.0
        return [HOVER * (2.5 if 2.0 <= t < 2.3 else 1.0),  # saturates every motor briefly
                0.004 * math.sin(3 * t), 0.0, 0.01,
                gust, -gust, 2 * gust, 0.01 * gust, -0.02 * gust, 0.005 * gust,
                0.6 if t >= 1.0 else 1.0, 1.0, 1.0, 0.9 if t >= 2.5 else 1.0]

    t, Yp, Yf = run_pair(quadrotor_fmu, names, inputs, stop_s=4.0)
    assert Yp[OUTPUT_NAMES.index("sat_1")].max() == 1.0
    assert_agree(Yp, Yf)


@pytest.mark.parametrize("rig", ["roll", "pitch", "yaw", "altitude"])
def test_rigs_agree(quadrotor_fmu, rig):
    t, Yp, Yf = run_pair(quadrotor_fmu, COMMANDS, excitation, stop_s=3.0, rig=rig)
    assert_agree(Yp, Yf)


def test_motor_input_mode_and_parameters_agree(quadrotor_fmu):
    names = ["m1_cmd", "m2_cmd", "m3_cmd", "m4_cmd"]
    params = {"mass_kg": 2.1, "ixx_kg_m2": 0.03, "izz_kg_m2": 0.05, "drag_gain_nm": 0.1,
              "phi0": 0.1, "vx0": 1.0, "z0": -2.0, "r0": 0.2}

    def inputs(t):
        base = 0.55
        return [base + doublet(t, 0.5, 0.2, 0.03), base, base - doublet(t, 0.5, 0.2, 0.03),
                base + chirp(t, 1.0, 3.0, 0.5, 3.0, 0.02)]

    t, Yp, Yf = run_pair(quadrotor_fmu, names, inputs, stop_s=3.0, input_mode="motors",
                         overrides={k: params[k] for k in ("mass_kg", "ixx_kg_m2", "izz_kg_m2",
                                                           "drag_gain_nm")},
                         phi0=0.1, vx0=1.0, z0=-2.0, r0=0.2, fmu_params=params)
    assert_agree(Yp, Yf)


def test_fmu_block_and_python_block_agree_in_a_closed_loop_system(quadrotor_fmu):
    """Both plants in one bench System behind feedthrough PD loops (Sum + Gain blocks): the FMU
    has no direct feedthrough, so no algebraic loop, and the two runs agree tick by tick."""
    from bench.blocks.fmu import FMUBlock
    from bench.blocks.math import Gain, Sum
    from bench.blocks.sources import Step
    from bench.cosim.master import simulate
    from bench.cosim.system import System
    from bench.plants.quadrotor import QuadrotorBlock

    s = System(step_s=1e-3)
    s.add(Step("ref", time_s=0.5, final=math.radians(30.0)))
    s.add(QuadrotorBlock("py", rig="roll"))
    s.add(FMUBlock("fmu", quadrotor_fmu, start={"rig": 1.0}))
    assert not s.blocks["fmu"].feedthrough
    for plant in ("py", "fmu"):
        # tau_x = 0.06 (ref - phi) - 0.012 p
        s.add(Sum(f"err_{plant}", signs="+-")).add(Gain(f"kp_{plant}", k=0.06))
        s.add(Gain(f"kd_{plant}", k=-0.012)).add(Sum(f"u_{plant}", signs="++"))
        s.connect("ref.y", f"err_{plant}.u1").connect(f"{plant}.phi", f"err_{plant}.u2")
        s.connect(f"err_{plant}.y", f"kp_{plant}.u").connect(f"{plant}.p", f"kd_{plant}.u")
        s.connect(f"kp_{plant}.y", f"u_{plant}.u1").connect(f"kd_{plant}.y", f"u_{plant}.u2")
        s.connect(f"u_{plant}.y", f"{plant}.tau_x_cmd")
    r = simulate(s, 3.0)
    assert r["py.phi"][-1] == pytest.approx(math.radians(30.0), rel=0.02)
    Yp = np.array([r[f"py.{n}"] for n in OUTPUT_NAMES])
    Yf = np.array([r[f"fmu.{n}"] for n in OUTPUT_NAMES])
    assert_agree(Yp, Yf)


def test_fmu_start_values_make_the_fmu_the_python_plant(quadrotor_fmu):
    """fmu_start(vehicle) carries the parameters, the rig and the vehicle's hover command, so an
    FMU with a heavier vehicle and f_t_cmd unconnected still hovers, like the Python plant."""
    from bench.blocks.fmu import FMUBlock
    from bench.cosim.master import simulate
    from bench.cosim.system import System
    from bench.plants.fmu_description import fmu_start
    from bench.plants.quadrotor import QuadrotorBlock

    over = {"mass_kg": 2.4, "ixx_kg_m2": 0.03}
    v = load_vehicle(overrides=over)
    s = System(step_s=1e-3)
    s.add(QuadrotorBlock("py", overrides=over, phi0=0.05))
    s.add(FMUBlock("fmu", quadrotor_fmu, start=fmu_start(v, phi0=0.05)))
    r = simulate(s, 2.0)
    # held at phi0 with thrust m g: sinks at g (1 - cos phi0) and drifts east (+y)
    z = 0.5 * v.gravity_m_s2 * (1 - math.cos(0.05)) * 2.0**2
    assert r["fmu.z"][-1] == pytest.approx(z, rel=1e-6) and r["fmu.y"][-1] > 0.1
    Yp = np.array([r[f"py.{n}"] for n in OUTPUT_NAMES])
    Yf = np.array([r[f"fmu.{n}"] for n in OUTPUT_NAMES])
    assert_agree(Yp, Yf)
