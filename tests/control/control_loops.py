"""Small test plant, delay and source blocks, and closed-loop builders for tests/control.

The plant is the linear axis model K / (s^2 (s + omega_m)) (eq. 28-31) discretised *exactly*
(ZOH) at the master step, so a test failure is the controller's, not an integrator's.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from bench.control.design import axis_model
from bench.cosim.block import Block, Port
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.vehicle import VehicleParams

H = 1e-3  # master step [s]


class AxisPlant(Block):
    """Linear axis plant (motor model), ZOH-exact at the master step; outputs the three states."""

    inputs = (Port("cmd", "1"),)

    def __init__(self, name, *, axis="roll", vehicle=None, h=H, units=("rad", "rad/s", "rad/s2"),
                 names=("angle", "rate", "accel"), x0=(0.0, 0.0, 0.0)):
        self.outputs = tuple(Port(n, u) for n, u in zip(names, units))
        super().__init__(name)
        veh = vehicle or VehicleParams()
        A, B, _ = axis_model(veh, axis, "motor")
        self.offset = veh.hover_command if axis == "altitude" else 0.0
        M = np.zeros((4, 4))
        M[:3, :3], M[:3, 3:] = A, B
        E = expm(M * h)
        self.Ad, self.Bd = E[:3, :3], E[:3, 3]
        self.x0 = np.asarray(x0, float)
        self.x = self.x0.copy()

    def initialize(self, t0):
        self.x = self.x0.copy()
        self.y[:] = self.x

    def step(self, t, h):
        self.x = self.Ad @ self.x + self.Bd * (self.u[0] - self.offset)
        self.y[:] = self.x


class TickDelay(Block):
    """Transport delay of n >= 1 master ticks (ring buffer, no feedthrough)."""

    inputs = (Port("u", "1"),)
    outputs = (Port("y", "1"),)

    def __init__(self, name, *, delay_s, h=H, initial=0.0):
        super().__init__(name)
        self.n = int(round(delay_s / h))
        assert self.n >= 1
        self.initial = initial
        self.buf = np.full(self.n, initial)
        self.i = 0

    def initialize(self, t0):
        self.buf[:] = self.initial
        self.i = 0
        self.y[0] = self.initial

    def step(self, t, h):
        self.buf[self.i] = self.u[0]
        self.i = (self.i + 1) % self.n
        self.y[0] = self.buf[self.i]


class StepRef(Block):
    """r(t) = amplitude for t >= t0, else 0."""

    def __init__(self, name, *, amplitude, t0=0.0, unit="rad"):
        self.outputs = (Port("y", unit),)
        super().__init__(name)
        self.amplitude, self.t0 = amplitude, t0

    def initialize(self, t0):
        self.output(t0)

    def output(self, t):
        self.y[0] = self.amplitude if t >= self.t0 - 1e-12 else 0.0

    def step(self, t, h):
        pass


class Noise(Block):
    """Adds white Gaussian noise (sigma per input) to each input, sampled every tick."""

    feedthrough = True

    def __init__(self, name, *, sigmas, units, seed=0):
        self.inputs = tuple(Port(f"u{i}", u) for i, u in enumerate(units))
        self.outputs = tuple(Port(f"y{i}", u) for i, u in enumerate(units))
        super().__init__(name)
        self.sigmas = np.asarray(sigmas, float)
        self.rng = np.random.default_rng(seed)
        self.n = self.rng.standard_normal(len(units))

    def output(self, t):
        self.y[:] = self.u + self.sigmas * self.n

    def step(self, t, h):
        self.n = self.rng.standard_normal(len(self.sigmas))


def attitude_loop(controller, *, estimator=None, delay_s=0.06, amplitude=np.deg2rad(10),
                  axis="roll", estimator_sees="delayed", noise=None, x0=(0.0, 0.0, 0.0)):
    """Controller (+ optional estimator) around the linear plant with a transport delay.

    ``estimator_sees`` is "delayed" (the delay's output, what the plant receives) or "undelayed"
    (the controller's output).  ``noise`` = (sigma_angle, sigma_rate) adds measurement noise.
    """
    s = System(step_s=H)
    s.add(StepRef("ref", amplitude=amplitude, t0=0.0))
    s.add(controller)
    plant = AxisPlant("plant", axis=axis, x0=x0)
    s.add(plant)
    if delay_s > 0:
        s.add(TickDelay("delay", delay_s=delay_s))
        s.connect("ctrl.cmd", "delay.u").connect("delay.y", "plant.cmd")
        applied = "delay.y"
    else:
        s.connect("ctrl.cmd", "plant.cmd")
        applied = "ctrl.cmd"
    s.connect("ref.y", "ctrl.ref")
    angle, rate = "plant.angle", "plant.rate"
    if noise is not None:
        s.add(Noise("noise", sigmas=noise, units=("rad", "rad/s")))
        s.connect("plant.angle", "noise.u0").connect("plant.rate", "noise.u1")
        angle, rate = "noise.y0", "noise.y1"
    if estimator is not None:
        s.add(estimator)
        s.connect(applied if estimator_sees == "delayed" else "ctrl.cmd", "kf.cmd")
        s.connect(angle, "kf.angle").connect(rate, "kf.rate")
        for p in ("angle", "rate", "accel"):
            if any(q.name == p for q in controller.inputs):
                s.connect(f"kf.{p}", f"ctrl.{p}")
    else:
        s.connect(angle, "ctrl.angle").connect(rate, "ctrl.rate")
        if any(q.name == "accel" for q in controller.inputs):
            s.connect("plant.accel", "ctrl.accel")
    return Master(s)


def step_metrics(t, y, u, r, *, band=0.02):
    """Settling time [s] (2 % band, stays in), overshoot [%] and peak |u| of a step to r."""
    err = np.abs(y - r) > band * abs(r)
    idx = np.flatnonzero(err)
    settling = np.inf if idx.size and idx[-1] == len(y) - 1 else (t[idx[-1] + 1] if idx.size else 0.0)
    overshoot = 100 * max(0.0, (np.max(y) - r) / r)
    return settling, overshoot, float(np.max(np.abs(u)))
