"""A model card as a bench Block: nominal linear model plus its effects, stepped at the master step.

Usage: ``CardBlock("plant", load_card("cards/roll.yaml"))``, or in a case ``plant: {card:
cards/roll.yaml}`` (:mod:`bench.cases.build` builds the block).

Per step (ZOH input over ``h``): the sample-level input effects in physical order (bias,
gain, quantisation, deadzone, backlash, saturation, rate limit), then the fractional input
delay, actuator lag, plant (with viscous damping), sensor lag -- all exact ZOH -- and Coulomb
friction with sticking as an added angular acceleration held over the step
(:func:`bench.plants.friction.friction_sample` on the step's mean applied acceleration).
The same discretisation as the diagnosis (:mod:`bench.plants.lti`), so a written card
reproduces the fit it came from.
"""

from __future__ import annotations

import numpy as np

from bench.cosim.block import Block, Port
from bench.plants import lti
from bench.plants.effects import CATALOGUE, InputChain
from bench.plants.friction import friction_sample


class CardBlock(Block):
    """Simulate a transfer_function / state_space model card.

    Parameters
    ----------
    name : str
    card : ModelCard
    """

    def __init__(self, name: str, card, *, period_ticks: int = 1):
        self.card = card
        self.inputs = (Port(card.input, "*"),)
        self.outputs = tuple(Port(o, "*") for o in card.outputs)
        super().__init__(name, period_ticks=period_ticks)
        self.eff = card.effect_values
        #: the device's rounding of each output (quantization {output, step}), in output order
        self.steps = [card.output_steps.get(o) for o in card.outputs]
        m = card.linear_model()
        self.order = m.order
        c = self.damping = self.eff.get("viscous_damping", 0.0)
        m = lti.with_pole_factor(m, self.eff.get("pole_error", 1.0))
        m = lti.with_damping(m, c) if c else m
        m = lti.with_actuator_lag(m, self.eff.get("actuator_lag", np.inf))
        m = lti.with_sensor_lag(m, self.eff.get("sensor_lag", np.inf))
        self.model = m
        self.feedthrough = bool(np.any(m.D != 0)) and not self.eff.get("input_delay", 0.0)
        self.friction = self.eff.get("coulomb_friction", 0.0)
        if self.friction:
            base = card.linear_model()
            path = lti.plant_accel_path(base, c)
            self.fpath = lti.with_sensor_lag(path, self.eff.get("sensor_lag", np.inf))
        self._h = None

    def _setup(self, h: float) -> None:
        self._h = h
        d = self.eff.get("input_delay", 0.0)
        self.Phi, self.G0, self.G1, self.m, self.f = lti.discretize(self.model, h, d)
        self.x = np.zeros(self.model.n_states)
        self.line = np.zeros(self.m + 2)  # delayed samples: line[-1] newest
        self.line_init = False
        if self.friction:
            self.fPhi, self.fG, _, _, _ = lti.discretize(self.fpath, h, 0.0)
            self.fx = np.zeros(self.fpath.n_states)
            self.rate_C = lti.rate_output(self.model).C[0]
            self.p = 0.0  # the body's rate as the friction model sees it (from rest)
        self.chain = InputChain(self.eff)

    def initialize(self, t0: float) -> None:
        self._h = None
        self.y[:] = 0.0

    def _static(self, v: float, h: float) -> float:
        return self.chain.step(v, h)

    def output(self, t: float) -> None:
        if self._h is None:
            return
        y = self.model.C @ self.x
        if self.friction:
            y = y + self.fpath.C @ self.fx
        if self.feedthrough:
            y = y + self.model.D[:, 0] * self._static_peek()
        self.y[:] = self._rounded(y)

    def _static_peek(self) -> float:
        return float(self.line[-1]) if self.line_init else 0.0

    def step(self, t: float, h: float) -> None:
        if self._h is None or abs(self._h - h) > 1e-15:
            self._setup(h)
        v = self._static(float(self.u[0]), h)
        if not self.line_init:
            self.line[:] = v
            self.line_init = True
        self.line[:-1] = self.line[1:]
        self.line[-1] = v
        new = self.line[-1 - self.m]
        old = self.line[-2 - self.m]
        r0 = self.rate_C @ self.x if self.friction else 0.0
        self.x = self.Phi @ self.x + self.G0[:, 0] * new + self.G1[:, 0] * old
        if self.friction:
            # the same mean applied acceleration as Replay._applied_accel, then one Karnopp step
            r1 = self.rate_C @ self.x
            c = self.damping
            a = (r1 - r0) / h + c * 0.5 * (r0 + r1)
            f, self.p = friction_sample(self.p, float(a), self.friction, c, h)
            self.fx = self.fPhi @ self.fx + self.fG[:, 0] * f
        y = self.model.C @ self.x
        if self.friction:
            y = y + self.fpath.C @ self.fx
        self.y[:] = self._rounded(y)

    def _rounded(self, y):
        """The device's output rounding, where the card states one."""
        if not any(self.steps):
            return y
        return [v if not q else round(float(v) / q) * q for v, q in zip(y, self.steps)]

    def describe(self) -> dict:
        """The Block's listing plus the card's name and its effects (``{effect: {key: value}}``)."""
        d = super().describe()
        d["card"] = self.card.name
        d["effects"] = {k: {CATALOGUE[k].key: v} for k, v in self.eff.items()}
        return d
