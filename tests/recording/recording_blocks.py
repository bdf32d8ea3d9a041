"""Small blocks for the recording tests: a closed loop that does not depend on other areas."""

from __future__ import annotations

import math

import numpy as np

from bench.cosim.block import Block, ports
from bench.cosim.system import System


class StepRef(Block):
    """r(t) = amplitude for t >= t_step (a reference source)."""

    outputs = ports(("phi", "rad"))
    output_groups = {"roll": ("phi",)}

    def __init__(self, name, *, amplitude=0.1, t_step=0.5, period_ticks=1):
        super().__init__(name, period_ticks=period_ticks)
        self.amplitude, self.t_step = amplitude, t_step

    def output(self, t):
        self.y[0] = self.amplitude if t >= self.t_step - 1e-12 else 0.0

    def step(self, t, h):
        pass


class PD(Block):
    """tau = kp*(r - phi) - kd*p, clamped to +/- limit (a 100 Hz controller)."""

    inputs = ports(("r", "rad"), ("phi", "rad"), ("p", "rad/s"))
    outputs = ports(("tau_x", "1"))
    output_groups = {"roll": ("tau_x",)}
    feedthrough = False

    def __init__(self, name, *, kp=2.0, kd=0.4, limit=0.5, period_ticks=10):
        super().__init__(name, period_ticks=period_ticks)
        self.kp, self.kd, self.limit = kp, kd, limit

    def step(self, t, h):
        r, phi, p = self.u
        self.y[0] = min(self.limit, max(-self.limit, self.kp * (r - phi) - self.kd * p))


class Axis(Block):
    """Double integrator with gain: phi'' = b * tau (semi-implicit Euler)."""

    inputs = ports(("tau_x", "1"))
    outputs = ports(("phi", "rad"), ("theta", "rad"), ("p", "rad/s"), ("q", "rad/s"))
    output_groups = {"attitude": ("phi", "theta"), "rates": ("p", "q")}

    def __init__(self, name, *, gain=20.0, noise=0.0, seed=0):
        super().__init__(name)
        self.gain = gain
        self.rng = np.random.default_rng(seed)
        self.noise = noise

    def step(self, t, h):
        p = self.y[2] + h * self.gain * self.u[0]
        self.y[2] = p
        self.y[0] += h * p
        self.y[1] = self.noise * self.rng.standard_normal() if self.noise else math.sin(t)
        self.y[3] = self.y[1] * 0.5


def roll_loop(*, seed=0, noise=0.0, step_s=1e-3) -> System:
    """ref -> controller -> plant -> controller, 1 kHz plant, 100 Hz controller."""
    s = System(step_s=step_s)
    s.add(StepRef("ref"))
    s.add(PD("controller"))
    s.add(Axis("plant", noise=noise, seed=seed))
    s.connect("ref.phi", "controller.r")
    s.connect("plant.phi", "controller.phi")
    s.connect("plant.p", "controller.p")
    s.connect("controller.tau_x", "plant.tau_x")
    return s


SPECS = [
    {"name": "roll settling", "metric": "settling_time_s", "value": 0.93, "min": 0.7, "max": 1.0,
     "verdict": "pass"},
    {"name": "roll overshoot", "metric": "overshoot_pct", "value": 7.8, "min": None, "max": 5.0,
     "verdict": "fail"},
    {"name": "roll effort", "metric": "control_effort", "value": 0.2, "min": None, "max": 0.3,
     "verdict": "pass"},
]


def record_loop(path, *, seed=1, noise=0.01, duration=3.0, **kwargs):
    """Fly the test loop with a recorder, a step event, saturation events and a verdict.

    Returns (RunResult, Recorder).
    """
    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder

    master = Master(roll_loop(seed=seed, noise=noise))
    rec = Recorder(path, metadata={"case": "loop", "seed": seed, "parameters": {"gain": 20.0}},
                   attachments={"loop.yaml": "name: loop\nseed: 1\n"}, **kwargs)
    with rec:
        res = master.run(duration, observers=[rec])
        rec.event(0.5, "step", signal="plant.phi", r0=0.0, r1=0.1)
        rec.event(0.6, "saturation_on", limit=0.5)
        rec.event(0.7, "saturation_off", limit=0.5)
        rec.metrics({"case": "loop", "verdict": "fail", "spec_row": "roll", "specs": SPECS,
                     "command_limit": 0.5})
    return res, rec
