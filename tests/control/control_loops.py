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


class Translation(Block):
    """x'' = -g theta, y'' = g phi (eq. 18-19), exact for piecewise-constant angles over a tick."""

    inputs = (Port("phi", "rad"), Port("theta", "rad"))
    outputs = (Port("x", "m"), Port("y", "m"))

    def __init__(self, name, *, g=9.81):
        super().__init__(name)
        self.g = g
        self.s = np.zeros(4)  # x, vx, y, vy

    def initialize(self, t0):
        self.s[:] = 0.0
        self.y[:] = 0.0

    def step(self, t, h):
        ax, ay = -self.g * self.u[1], self.g * self.u[0]
        x, vx, y, vy = self.s
        self.s[:] = (x + vx * h + 0.5 * ax * h * h, vx + ax * h, y + vy * h + 0.5 * ay * h * h,
                     vy + ay * h)
        self.y[:] = self.s[0], self.s[2]


class Schedule(Block):
    """Piecewise-constant reference: value[i] from times[i] on (value 0 before the first time)."""

    def __init__(self, name, *, times, values, unit="m"):
        self.outputs = (Port("y", unit),)
        super().__init__(name)
        self.times, self.values = list(times), list(values)

    def initialize(self, t0):
        self.output(t0)

    def output(self, t):
        v = 0.0
        for ti, vi in zip(self.times, self.values):
            if t >= ti - 1e-12:
                v = vi
        self.y[0] = v

    def step(self, t, h):
        pass


def position_loop(outer_file, inner_file, *, ref_x, ref_y, delay_s=0.06, outer_overrides=None):
    """Position controller over two inner attitude loops (roll, pitch) and the translation plant.

    ``ref_x``/``ref_y`` are (times, values) schedules [s], [m].
    """
    from bench.control.loader import controller_block, estimator_block

    s = System(step_s=H)
    s.add(Schedule("ref_x", times=ref_x[0], values=ref_x[1]))
    s.add(Schedule("ref_y", times=ref_y[0], values=ref_y[1]))
    s.add(controller_block("pos", outer_file, step_s=H, **(outer_overrides or {})))
    s.add(Translation("xy"))
    for ax, ref in (("roll", "pos.roll_ref"), ("pitch", "pos.pitch_ref")):
        s.add(controller_block(f"c_{ax}", inner_file, step_s=H))
        s.add(estimator_block(f"k_{ax}", inner_file, step_s=H))
        s.add(AxisPlant(f"p_{ax}", axis=ax))
        s.add(TickDelay(f"d_{ax}", delay_s=delay_s))
        s.connect(ref, f"c_{ax}.ref").connect(f"c_{ax}.cmd", f"d_{ax}.u")
        s.connect(f"d_{ax}.y", f"p_{ax}.cmd").connect(f"d_{ax}.y", f"k_{ax}.cmd")
        s.connect(f"p_{ax}.angle", f"k_{ax}.angle").connect(f"p_{ax}.rate", f"k_{ax}.rate")
        for p in ("angle", "rate", "accel"):
            s.connect(f"k_{ax}.{p}", f"c_{ax}.{p}")
    s.connect("p_roll.angle", "xy.phi").connect("p_pitch.angle", "xy.theta")
    s.connect("ref_x.y", "pos.ref_x").connect("ref_y.y", "pos.ref_y")
    s.connect("xy.x", "pos.x").connect("xy.y", "pos.y")
    return Master(s)


def axis_loop(controller, *, estimator=None, axis="roll", delay_s=0.0, amplitude=np.deg2rad(10),
              estimator_sees="delayed"):
    """Like :func:`attitude_loop` for any axis (altitude: height, climb_rate, accel ports)."""
    if axis != "altitude":
        return attitude_loop(controller, estimator=estimator, delay_s=delay_s, amplitude=amplitude,
                             axis=axis, estimator_sees=estimator_sees)
    names = ("height", "climb_rate", "accel")
    s = System(step_s=H)
    s.add(StepRef("ref", amplitude=amplitude, unit="m"))
    s.add(controller)
    s.add(AxisPlant("plant", axis="altitude", names=names, units=("m", "m/s", "m/s2")))
    s.connect("ref.y", "ctrl.ref")
    if delay_s > 0:
        hover = VehicleParams().hover_command
        s.add(TickDelay("delay", delay_s=delay_s, initial=hover))
        s.connect("ctrl.cmd", "delay.u").connect("delay.y", "plant.cmd")
        applied = "delay.y"
    else:
        s.connect("ctrl.cmd", "plant.cmd")
        applied = "ctrl.cmd"
    if estimator is not None:
        s.add(estimator)
        s.connect(applied if estimator_sees == "delayed" else "ctrl.cmd", "kf.cmd")
        s.connect("plant.height", "kf.height").connect("plant.accel", "kf.acc")
        src = "kf"
    else:
        src = "plant"
    for p in controller.inputs[1:]:
        s.connect(f"{src}.{p.name}", f"ctrl.{p.name}")
    return Master(s)
