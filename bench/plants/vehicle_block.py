"""A vehicle card as a bench Block: the quadrotor with the card's vehicle-level effects.

Usage (what ``plant: {card: corrected.yaml}`` in a test case builds)::

    block = VehicleBlock("plant", load_card("corrected.yaml"))

The ports are the Python plant's (:mod:`bench.plants.quadrotor`: the four commands or motor
commands, the disturbances f_w / tau_w and the motor efficiencies eff_i; every output), so a
case flies it as it flies the plant.  Per master step (commands held): the per-axis input
effects (:class:`bench.plants.effects.InputChain`, then the actuator lag as its exact mean
over the step), mixing and clamp (eq. 10), each motor's lag integrated exactly with its
efficiency, cutoff and the thrust drift, the rigid body by RK4 with the thrusts at the start,
middle and end of each sub-step (:class:`bench.plants.vehicle_model.Body`, the physics the
diagnosis replays), then the sensors: the IMU's readings (mount rotation, biases) and each
output's lag, update-rate hold and quantisation.

Decisions (ours): transport delays are not applied here -- a case's command path carries them
(its delay blocks take the card's vehicle file, ``delay_s``), as it does for the Python plant
and the FMU; the outputs phi .. r, acc_* and height are the *sensors'* readings (what the
flight controller receives), x .. vz the true position and velocity; sub-steps of at most 1 ms,
as the plant takes.
"""

from __future__ import annotations

import math

import numpy as np

from bench.cosim.block import Block
from bench.plants import vehicle_model as vm
from bench.plants.effects import InputChain
from bench.plants.quadrotor import OUTPUT_GROUPS, OUTPUTS, input_ports, substeps_for

_SENSOR_ORDER = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height")


class VehicleBlock(Block):
    """Fly a ``kind: vehicle`` model card.

    Parameters
    ----------
    name : str
    card : ModelCard
        A vehicle card (its vehicle file, rig, effects and known sensors).
    """

    output_groups = OUTPUT_GROUPS
    outputs = OUTPUTS
    feedthrough = False

    def __init__(self, name: str, card, *, period_ticks: int = 1):
        self.card = card
        self.vehicle = card.vehicle_params()
        self.fx = vm.effects_of_card(card)
        self.motors = card.inputs == list(vm.MOTOR_PORTS)
        v = self.vehicle
        self.hover = v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_gain_n)
        self.inputs = input_ports("motors" if self.motors else "commands", self.hover)
        super().__init__(name, period_ticks=period_ticks)
        for p in self.inputs:
            self.u[self.input_index(p.name)] = p.default
        self.rig = card.rig
        self.body = vm.Body(v, self.rig, vm.Rows.of([self.fx]))
        self.w = self.fx.cutoffs(v)
        self.eff = np.asarray(self.fx.efficiency, float)
        self._imu = (np.array([self.fx.imu_rotation]), np.array([self.fx.gyro_bias]),
                     np.array([self.fx.accel_bias]), np.array([self.fx.cg]),
                     np.array([self.fx.euler_offset(self.vehicle.gravity_m_s2)]))
        self._lags = {a: self.fx.axis.get(a, {}).get("actuator_lag") for a in vm.AXES}
        self._reset()

    def _reset(self) -> None:
        self.s = np.zeros((12, 1))
        if self.body.stuck is not None:
            self.body.stuck[:] = False
        self.T = np.full(4, self.vehicle.mass_kg * self.vehicle.gravity_m_s2 / 4.0)
        self.chains = [InputChain(self.fx.axis.get(a, {})) for a in vm.AXES]
        self.lag_x = [None] * 4
        self.sensor_state: dict[str, dict] = {}
        self.sat = np.zeros(4)

    def initialize(self, t0: float) -> None:
        self._reset()
        self._outputs(t0, np.zeros((12, 1)), self.T, first=True)

    def _axis(self, h: float) -> np.ndarray:
        u = np.array([self.u[self.input_index(p.name)] for p in self.inputs[:4]], float)
        ax = vm.UNMIX @ u if self.motors else u
        out = np.empty(4)
        for i, a in enumerate(vm.AXES):
            v = self.chains[i].step(float(ax[i]), h)
            w = self._lags[a]
            if w is not None and math.isfinite(w):  # exact mean of the lag over the step
                x = v if self.lag_x[i] is None else self.lag_x[i]
                a_ = math.exp(-w * h)
                out[i] = v + (x - v) * (1.0 - a_) / (w * h)
                self.lag_x[i] = a_ * x + (1.0 - a_) * v
            else:
                out[i] = v
        return out

    def step(self, t: float, h: float) -> None:
        ax = self._axis(h)
        raw = vm.MIX @ ax
        mcmd = np.clip(raw, 0.0, 1.0)
        self.sat = (raw != mcmd).astype(float)
        eff_in = np.array([self.u[self.input_index(f"eff_{i}")] for i in range(1, 5)])
        dist = np.array([self.u[self.input_index(p)] for p in
                         ("f_wx", "f_wy", "f_wz", "tau_wx", "tau_wy", "tau_wz")])
        self.body.f_w = dist[:3, None] if np.any(dist[:3]) else None
        self.body.tau_w = dist[3:, None] if np.any(dist[3:]) else None
        n = substeps_for(h)
        hs = h / n
        v = self.vehicle
        for j in range(n):
            tm = t + (j + 0.5) * hs
            c = self.eff * eff_in * v.thrust_gain_n * (1.0 + self.fx.thrust_drift * tm) * mcmd
            e_half = np.exp(-self.w * 0.5 * hs)
            T_mid = c + (self.T - c) * e_half
            T_end = c + (self.T - c) * e_half * e_half
            b = self.body
            s = self.s
            k1 = b(s, self.T[:, None])
            k2 = b(s + 0.5 * hs * k1, T_mid[:, None])
            k3 = b(s + 0.5 * hs * k2, T_mid[:, None])
            k4 = b(s + hs * k3, T_end[:, None])
            self.s = s + (hs / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            vm.settle_friction(b, s, self.s)
            self.T = T_end
        self._outputs(t + h, self.s, self.T)

    def _outputs(self, t: float, s: np.ndarray, T: np.ndarray, first: bool = False) -> None:
        d = self.body(s, T[:, None])
        S, D = s[None], d[None]
        mounts, gb, ab, cg, eo = self._imu
        sens = vm.sensor_outputs(S, D, T[None, :, None], self.vehicle, self.rig, mounts, gb, ab,
                                 cg, _SENSOR_ORDER, eo)[:, 0, 0]
        if self.body.f_w is not None and self.rig == "free":
            sens[6:9] += self.body.f_w[:, 0] / self.vehicle.mass_kg
        for i, name in enumerate(_SENSOR_ORDER):
            spec = self.fx.sensors.get(name)
            if spec:
                sens[i] = self._sensor(name, spec, float(sens[i]), t, first)
        y = self.y
        y[0:3] = s[0:3, 0]
        y[3:6] = s[3:6, 0]
        y[6:16] = sens
        y[16:20] = T
        y[20:24] = self.sat

    def _sensor(self, name: str, spec: dict, value: float, t: float, first: bool) -> float:
        """One output's lags (stated, then an effect's), update-rate hold and quantisation,
        streamed."""
        st = self.sensor_state.setdefault(name, {})
        for key, x in (("sensor_lag", "x"), ("extra_lag", "x2")):
            w = spec.get(key)
            if not w:
                continue
            if first or x not in st:
                st[x], st["t" + x] = value, t
            else:
                dt = t - st["t" + x]
                st[x] = value + (st[x] - value) * math.exp(-w * dt)
                st["t" + x] = t
            value = st[x]
        rate = spec.get("rate_hz")
        if rate:
            if first or "held" not in st or t + 1e-9 >= st["next"]:
                st["held"] = value
                st["next"] = (math.floor(t * rate + 1e-9) + 1) / rate
            value = st["held"]
        q = spec.get("quantization")
        if q:
            value = round(value / q) * q
        return value

    def get_state(self):
        return (self.s.copy(), self.T.copy(), self.y.copy(),
                [(c.back, c.rl) for c in self.chains], list(self.lag_x),
                {k: dict(v) for k, v in self.sensor_state.items()}, self.sat.copy())

    def set_state(self, state) -> None:
        s, T, y, chains, lag_x, sensors, sat = state
        self.s, self.T = s.copy(), T.copy()
        self.y[:] = y
        for c, (back, rl) in zip(self.chains, chains):
            c.back, c.rl = back, rl
        self.lag_x = list(lag_x)
        self.sensor_state = {k: dict(v) for k, v in sensors.items()}
        self.sat = sat.copy()

    def describe(self) -> dict:
        d = super().describe()
        d["card"] = self.card.name
        d["effects"] = [{"name": e.name, "parameters": dict(e.parameters)} for e in self.card.effects]
        return d
