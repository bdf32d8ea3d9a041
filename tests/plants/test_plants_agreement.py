"""Acceptance: the C FMU and the Python plant agree on every output within 1e-6 relative with a
1e-9 absolute floor (issue 3), for FMI 2 and FMI 3."""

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
