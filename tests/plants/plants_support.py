"""Helpers for the plant tests: drive the Python plant and the quadrotor FMU side by side.

Both are stepped with FMI co-simulation semantics at h = 1 ms: at each tick the inputs for the
coming step are set, the plant steps, then the outputs at t + h are read.  The FMU is driven
through fmpy directly (not the bench's FMU block) so this compares the two models, not two
importers.
"""

from __future__ import annotations

import math

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from bench.plants.quadrotor import INPUT_MODES, OUTPUT_NAMES, RIGS, QuadrotorBlock

H = 1e-3
RTOL = 1e-6
ATOL = 1e-9


class FMUPlant:
    """The quadrotor FMU with a Block-like ``u``/``step``/``y`` face (inputs by name)."""

    def __init__(self, path, *, input_names, parameters=None, rig="free", input_mode="commands"):
        md = read_model_description(str(path))
        self.version = int(md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        self.fmu = cls(guid=md.guid, unzipDirectory=extract(str(path)),
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName="q")
        self.fmu.instantiate()
        self._set_real = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        self._get_real = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        params = dict(parameters or {})
        params["rig"] = float(RIGS[rig])
        params["input_mode"] = float(INPUT_MODES[input_mode])
        self._set_real([self.vr[k] for k in params], [float(v) for v in params.values()])
        if self.version == 2:
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        self.in_vrs = [self.vr[n] for n in input_names]
        self.out_vrs = [self.vr[n] for n in OUTPUT_NAMES]
        self.y = np.array(self._get_real(self.out_vrs))

    def step(self, t, h, u):
        self._set_real(self.in_vrs, list(map(float, u)))
        self.fmu.doStep(t, h)
        self.y = np.array(self._get_real(self.out_vrs))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


class PyPlant:
    """QuadrotorBlock with the same face as :class:`FMUPlant`."""

    def __init__(self, *, input_names, **kwargs):
        self.block = QuadrotorBlock("plant", **kwargs)
        self.idx = [self.block.input_index(n) for n in input_names]
        self.block.initialize(0.0)
        self.y = self.block.y

    def step(self, t, h, u):
        self.block.u[self.idx] = u
        self.block.step(t, h)
        self.y = self.block.y.copy()


def run_pair(fmu_path, input_names, inputs, *, stop_s=10.0, controller=None, fmu_params=None,
             **py_kwargs):
    """Run both plants; returns (t, Y_python, Y_fmu), Y of shape (n_outputs, n_ticks + 1).

    ``inputs(t)`` gives the open-loop inputs; ``controller()`` (optional) makes a callable
    ``c(t, y, u_open)`` -- one per plant, so each loop keeps its own state -- mapping the outputs
    at t to the inputs applied over the next step (closed loop).
    """
    rig = py_kwargs.get("rig", "free")
    mode = py_kwargs.get("input_mode", "commands")
    fmu = FMUPlant(fmu_path, input_names=input_names, parameters=fmu_params, rig=rig,
                   input_mode=mode)
    py = PyPlant(input_names=input_names, **py_kwargs)
    c_py, c_fmu = (controller(), controller()) if controller is not None else (None, None)
    n = round(stop_s / H)
    Yp = np.empty((len(OUTPUT_NAMES), n + 1))
    Yf = np.empty_like(Yp)
    Yp[:, 0], Yf[:, 0] = py.y, fmu.y
    try:
        for k in range(n):
            t = k * H
            u_py = u_fmu = np.asarray(inputs(t), dtype=float)
            if controller is not None:
                u_py = c_py(t, py.y, u_py)
                u_fmu = c_fmu(t, fmu.y, u_fmu)
            py.step(t, H, u_py)
            fmu.step(t, H, u_fmu)
            Yp[:, k + 1], Yf[:, k + 1] = py.y, fmu.y
    finally:
        fmu.close()
    return np.arange(n + 1) * H, Yp, Yf


def assert_agree(Yp, Yf, *, rtol=RTOL, atol=ATOL):
    """Every output at every tick within rtol relative with an atol floor (names the worst)."""
    err = np.abs(Yp - Yf)
    bound = np.maximum(rtol * np.abs(Yp), atol)
    ratio = err / bound
    i, k = np.unravel_index(np.argmax(ratio), ratio.shape)
    assert ratio[i, k] <= 1.0, (f"{OUTPUT_NAMES[i]} at tick {k}: python {Yp[i, k]!r} vs FMU "
                                f"{Yf[i, k]!r} (|diff| {err[i, k]:.3g} > {bound[i, k]:.3g})")


def doublet(t, t0, width, amp):
    """+amp for width s from t0, then -amp for width s (Table 2 style doublet)."""
    if t0 <= t < t0 + width:
        return amp
    if t0 + width <= t < t0 + 2 * width:
        return -amp
    return 0.0


def chirp(t, t0, t1, f0, f1, amp):
    """Linear chirp from f0 to f1 [Hz] between t0 and t1 [s], 0 outside."""
    if not t0 <= t < t1:
        return 0.0
    tau = t - t0
    k = (f1 - f0) / (t1 - t0)
    return amp * math.sin(2 * math.pi * (f0 * tau + 0.5 * k * tau * tau))


class PD:
    """Discrete PD attitude and altitude controller at 100 Hz (ours, test only).

    ``ref(t)`` gives the (phi, theta, psi, height) references; the command is held between
    updates (zero-order hold), as a bench controller block would.
    """

    def __init__(self, hover, ref, *, period_s=0.01):
        self.hover = hover
        self.ref = ref
        self.period = round(period_s / H)
        self.u = None

    def __call__(self, t, y, u_open):
        if round(t / H) % self.period == 0 or self.u is None:
            phi_r, th_r, psi_r, h_r = self.ref(t)
            phi, th, psi, p, q, r = y[6], y[7], y[8], y[9], y[10], y[11]
            height, vz = y[15], y[5]
            kp, kd = 0.06, 0.012
            tx = kp * (phi_r - phi) - kd * p
            ty = kp * (th_r - th) - kd * q
            tz = 0.3 * (psi_r - psi) - 0.1 * r
            # tilt compensation keeps the height during the excursion
            ft = self.hover * (1.0 + 0.3 * (h_r - height) + 0.3 * vz) / (math.cos(phi) * math.cos(th))
            self.u = np.array([ft, tx, ty, tz])
        return self.u
