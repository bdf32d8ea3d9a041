"""Closed-loop multi-axis flights of bench's own vehicle model (development records).

Not independent of the diagnosis (it flies bench/plants/vehicle_model.py): used for the
replay's own consistency checks; the vehicle-level acceptance uses benchmarks.vehicletruth.
PD attitude loops (roll, pitch, yaw) and a PD altitude loop at the log rate, commands delayed
per axis, BNO055-style quantised angles and noisy gyro / accelerometer / height.
"""

from __future__ import annotations

import numpy as np

from bench.plants import vehicle_model as vm
from bench.plants.effects import InputChain
from bench.signals import Signals
from bench.vehicle import load_vehicle

Q16 = np.pi / 180.0 / 16.0


def flight(fx: vm.Effects | None = None, *, duration_s=30.0, rate_hz=200.0, seed=1,
           delay_s=(0.0, 0.06, 0.06, 0.06), quant=Q16, gyro_sigma=0.003, acc_sigma=0.05,
           height_sigma=0.01, pitch=True, yaw=True, vehicle=None) -> Signals:
    fx = fx or vm.Effects()
    veh = vehicle or load_vehicle()
    h = 1.0 / rate_hz
    n = int(round(duration_s * rate_hz))
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    # references: steps on every axis at staggered times, two collective levels
    ref = np.zeros((4, n))
    period = 4.0
    ph = (t % period) / period
    seg = (t // period).astype(int)
    amp = rng.uniform(0.08, 0.2, size=(3, seg.max() + 1)) * rng.choice([-1, 1], size=(3, seg.max() + 1))
    ref[1] = np.where(ph < 0.5, amp[0, seg], 0.0)
    ref[2] = np.where((ph > 0.25) & (ph < 0.75), amp[1, seg], 0.0) if pitch else 0.0
    ref[3] = np.where(ph > 0.5, amp[2, seg], 0.0) if yaw else 0.0
    ref[0] = np.where((t % 10.0) < 5.0, 0.0, 0.5)
    trim = hover_trim(veh, fx)  # the integrators start trimmed (a flight starts from hover)
    d_samples = [int(round(d / h)) for d in delay_s]
    cmd_hist = np.zeros((4, n))
    U = np.zeros((4, n))
    Y = {k: np.zeros(n) for k in vm.OUTPUTS}
    body = vm.Body(veh, "free", vm.Rows.of([fx]))
    s = np.zeros((12, 1))
    T = np.full(4, veh.mass_kg * veh.gravity_m_s2 / 4)
    w = fx.cutoffs(veh)
    eff = np.asarray(fx.efficiency)
    mounts = np.array([fx.imu_rotation])
    gb, ab, cg = np.array([fx.gyro_bias]), np.array([fx.accel_bias]), np.array([fx.cg])
    integ = np.zeros(4)
    prev_meas = None
    vz_f = 0.0
    chains = [InputChain(fx.axis.get(a, {})) for a in vm.AXES]
    for k in range(n):
        d = body(s, T[:, None])
        out = vm.sensor_outputs(s[None], d[None], T[None, :, None], veh, "free", mounts, gb, ab,
                                cg, vm.OUTPUTS)[:, 0, 0]
        meas = out.copy()
        meas[3:6] += rng.normal(0, gyro_sigma, 3)
        meas[6:9] += rng.normal(0, acc_sigma, 3)
        meas[9] += rng.normal(0, height_sigma)
        if quant:
            meas[0:3] = np.round(meas[0:3] / quant) * quant
        for i, o in enumerate(vm.OUTPUTS):
            Y[o][k] = meas[i]
        # controller
        e_h = ref[0, k] - meas[9]
        if prev_meas is not None:  # climb rate: filtered difference of the height (10 rad/s)
            vz_f += (1 - np.exp(-10 * h)) * ((meas[9] - prev_meas) / h - vz_f)
        integ[0] += e_h * h
        integ[1] += (ref[1, k] - meas[0]) * h
        integ[2] += (ref[2, k] - meas[1]) * h
        integ[3] += (ref[3, k] - meas[2]) * h
        ft = trim[0] + 0.17 * e_h - 0.12 * vz_f + 0.085 * integ[0]
        tx = trim[1] + 0.02 * (ref[1, k] - meas[0]) - 0.014 * meas[3] + 0.01 * integ[1]
        ty = trim[2] + 0.02 * (ref[2, k] - meas[1]) - 0.014 * meas[4] + 0.01 * integ[2]
        tz = trim[3] + 0.24 * (ref[3, k] - meas[2]) - 0.17 * meas[5] + 0.12 * integ[3]
        prev_meas = meas[9]
        cmd = np.array([ft, tx, ty, tz])
        U[:, k] = cmd
        cmd_hist[:, k] = cmd
        applied = np.array([cmd_hist[i, max(k - d_samples[i], 0)] for i in range(4)])
        applied = np.array([chains[i].step(float(applied[i]), h) for i in range(4)])
        mcmd = np.clip(vm.MIX @ applied, 0, 1)
        tm = t[k] + 0.5 * h
        c = eff * veh.thrust_gain_n * (1 + fx.thrust_drift * tm) * mcmd
        eh = np.exp(-w * 0.5 * h)
        Tm = c + (T - c) * eh
        Te = c + (T - c) * eh * eh
        k1 = body(s, T[:, None])
        k2 = body(s + 0.5 * h * k1, Tm[:, None])
        k3 = body(s + 0.5 * h * k2, Tm[:, None])
        k4 = body(s + h * k3, Te[:, None])
        s = s + (h / 6) * (k1 + 2 * (k2 + k3) + k4)
        T = Te
    cols = {"f_t_cmd": U[0], "tau_x_cmd": U[1], "tau_y_cmd": U[2], "tau_z_cmd": U[3]}
    cols.update(Y)
    cols.update({"ref_height": ref[0], "ref_phi": ref[1], "ref_theta": ref[2], "ref_psi": ref[3]})
    return Signals("flight", {k: (t, np.asarray(v, float)) for k, v in cols.items()})


def hover_trim(veh, fx: vm.Effects) -> np.ndarray:
    """Axis commands that hold the vehicle level at hover (weak motor, CG offset included)."""
    mg = veh.mass_kg * veh.gravity_m_s2
    r, kd = veh.arm_length_m, veh.drag_gain_nm / veh.thrust_gain_n
    x, y = fx.cg
    A = np.array([[1, 1, 1, 1], [-r, 0, r, 0], [0, -r, 0, r], [-kd, kd, -kd, kd]], float)
    T = np.linalg.solve(A, [mg, -mg * y, mg * x, 0.0])
    M = T / (np.asarray(fx.efficiency) * veh.thrust_gain_n)
    return vm.UNMIX @ M
