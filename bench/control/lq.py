"""LQR / LQG servo blocks (paper Fig. 8) and the position LQG outer loop (Table 10).

Control law (continuous design, :mod:`bench.control.design`): ``u = -K [x; xi]`` with the error
integral ``xi' = r - y``.  Discrete implementation at ``rate_hz``: the gain is the continuous one
(the paper's closed-loop poles are continuous), states are sampled, and the integral is a forward
Euler sum ``xi[k+1] = xi[k] + h (r[k] - y[k])``.  At 100 Hz against closed-loop poles of
|s| < 16 rad/s this matches the continuous closed-loop step response within 2 % of the step
(tests/control, ``test_control_discrete_matches``).

Anti-windup: clamping (conditional integration) -- while the command is at its limit the integral
is frozen whenever integrating would drive the command further into the limit.

Delay prediction (ours, optional, ``predict_steps`` > 0): with a transport delay of n controller
periods, the commands issued in the last n periods are still in flight.  The servo keeps them and
feeds back the state predicted at the time its new command will act,
x(t + n h) = Ad^n x(t) + sum_j Ad^(n-1-j) Bd u[k-n+j] (ZOH model at ``rate_hz``), and integrates
the predicted tracking error: the nominal loop then behaves like the delay-free design, delayed.
The estimate x(t) comes from the Kalman filter fed the *delayed* command, as the plant sees it.
"""

from __future__ import annotations

from operator import mul

import numpy as np

from bench.control.base import RateBlock
from bench.control.gains_cache import cached
from bench.cosim.block import Port
from bench.errors import ConfigError

#: measured/estimated state ports per axis family: (name, unit)
STATE_PORTS = {
    "attitude": (("angle", "rad"), ("rate", "rad/s"), ("accel", "rad/s2")),
    "altitude": (("height", "m"), ("climb_rate", "m/s"), ("accel", "m/s2")),
}


def predictor(A, B, h: float, n_pred: int) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gam)`` of the delay predictor: x(t + n h) = Phi x(t) + Gam u_in_flight.

    Phi = Ad^n and column j of Gam = Ad^(n-1-j) Bd, with (Ad, Bd) the ZOH model of ``(A, B)``
    (``B`` a column) at the controller period ``h`` [s]; column j multiplies the command issued
    j periods before the oldest in flight.
    """
    from scipy.linalg import expm  # only when the gains cache has no entry for this model

    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * h)
    Ad, Bd = E[:n, :n], E[:n, n]
    Phi = np.linalg.matrix_power(Ad, n_pred)
    Gam = np.column_stack([np.linalg.matrix_power(Ad, n_pred - 1 - j) @ Bd for j in range(n_pred)])
    return Phi, Gam


def _family(axis: str) -> str:
    if axis in ("roll", "pitch", "yaw"):
        return "attitude"
    if axis == "altitude":
        return "altitude"
    raise ConfigError(f"axis: expected roll, pitch, yaw or altitude, got {axis!r}")


class LQServo(RateBlock):
    """LQ servo: state feedback plus error integrator, output limited (Fig. 8).

    Parameters
    ----------
    name : str
    gains : sequence of float
        K on [angle, rate, (accel), xi] -- 3 gains for the ``rigid`` model (LQR on measured
        states), 4 for the ``motor`` model (LQG on the Kalman estimates, ``accel`` input added).
    axis : {"roll", "pitch", "yaw", "altitude"}
        Selects port names and units (altitude: height, climb_rate, accel in m).
    limit : float
        Limit of the normalised command around ``offset`` (0.5, Sec. 3.3.1).
    offset : float
        Added to the limited command: the hover command for altitude (eq. 13), else 0.
    rate_hz, step_s : see :class:`~bench.control.base.RateBlock`.

    Ports
    -----
    inputs: ref, angle, rate[, accel] (altitude: ref, height, climb_rate[, accel]); output: cmd [1].
    """

    def __init__(self, name: str, *, gains, axis: str = "roll", limit: float = 0.5,
                 offset: float = 0.0, rate_hz: float = 100.0, step_s: float | None = None,
                 predict_steps: int = 0, model_A=None, model_B=None):
        fam = STATE_PORTS[_family(axis)]
        gains = np.asarray(gains, float).ravel()
        if gains.size not in (3, 4):
            raise ConfigError(f"gains: expected 3 (angle, rate, integral) or 4 (angle, rate, accel, "
                              f"integral) values, got {gains.size}")
        if not limit > 0:
            raise ConfigError(f"limit: expected a positive command limit, got {limit!r}")
        n = gains.size - 1
        self.inputs = (Port("ref", fam[0][1], "reference"),) + tuple(
            Port(p, u, "state (measured or estimated)") for p, u in fam[:n])
        self.outputs = (Port("cmd", "1", "normalised command"),)
        super().__init__(name, rate_hz=rate_hz, step_s=step_s)
        self.axis = axis
        self.Kx = gains[:n].copy()
        self.Ki = float(gains[n])
        self.limit = float(limit)
        self.offset = float(offset)
        self.xi = 0.0
        self._v = 0.0  # unlimited command at the last output
        self.n_pred = int(predict_steps)
        if self.n_pred < 0:
            raise ConfigError(f"predict_steps: expected >= 0, got {predict_steps!r}")
        self._x = np.zeros(n)
        if self.n_pred:
            if model_A is None or model_B is None:
                raise ConfigError("predict_steps > 0 needs the design model (model_A, model_B)")
            A = np.asarray(model_A, float).reshape(n, n)
            B = np.asarray(model_B, float).reshape(n, 1)
            # from the gains cache, like the gains: a run then never imports scipy.linalg
            self.Phi, self.Gam = cached("lq_predictor", (A, B, self.h, self.n_pred),
                                        lambda: predictor(A, B, self.h, self.n_pred))
            self.hist = np.zeros(self.n_pred)  # in-flight commands, oldest first (offset removed)

    # Hot path on Python floats (2-3 states: numpy's per-call overhead would be most of the cost).
    # With prediction, x_pred = [Phi | Gam] [x; hist] is only needed through K x_pred and its
    # first row (the angle the integral uses), so both rows are folded once per run.
    def initialize(self, t0: float) -> None:
        self.xi = 0.0
        self._k = tuple((-self.Kx).tolist())
        if self.n_pred:
            self.hist = [0.0] * self.n_pred
            PG = np.hstack([self.Phi, self.Gam.reshape(len(self.Kx), -1)])
            self._kpg = tuple((-(self.Kx @ PG)).tolist())
            self._pg0 = tuple(PG[0].tolist())

    def output(self, t: float) -> None:
        x = self.u.tolist()[1:]
        if self.n_pred:
            z = x + self.hist
            v = sum(map(mul, self._kpg, z))
            self._x = (sum(map(mul, self._pg0, z)),)
        else:
            v = sum(map(mul, self._k, x))
            self._x = x
        v -= self.Ki * self.xi
        self._v = v
        self.y[0] = self.offset + min(max(v, -self.limit), self.limit)

    def update(self) -> None:
        if self.n_pred:
            self.hist.pop(0)
            self.hist.append(float(self.y[0]) - self.offset)
        e = float(self.u[0]) - self._x[0]
        # clamping anti-windup: d v / d xi = -Ki; skip when that pushes v further past the limit
        dv = -self.Ki * e
        if (self._v >= self.limit and dv > 0) or (self._v <= -self.limit and dv < 0):
            return
        self.xi += self.h * e

    def get_state(self):
        return self.xi

    def set_state(self, state) -> None:
        self.xi = float(state)


class PositionLQG(RateBlock):
    """Position LQG outer loop (Sec. 3.4, Table 10): x/y positions in, roll/pitch references out.

    Per axis, a Kalman filter on the double integrator p'' = g * tilt (eq. 18-19, position
    measured, velocity estimated; discrete design on the ZOH model) feeds the LQ gain designed on
    the same model.  x/theta = -g/s^2, so ``pitch_ref = -u_x``; y/phi = g/s^2, so
    ``roll_ref = u_y``.  The estimator is fed the limited tilt command it issued (the attitude loop
    is taken as ideal there -- ours) unless ``tilt_model`` is given: then the filter is driven
    by the tilt an attitude-loop model predicts from the commands (ours: over the roll/pitch LQG
    the ideal-attitude assumption costs the Table 10 loops most of their damping, tests/control).
    Without an integrator the law is ``u = -K [p - r, v]``;
    with one ``u = -K [p, v, xi]``, ``xi' = r - p``.

    Parameters
    ----------
    gains : sequence of float
        2 (no integrator) or 3 (with integrator) LQ gains.
    kalman_gain : sequence of float
        Discrete measurement-update gain M (2 values, position then velocity).
    Ad, Bd : nested sequences
        Discrete double-integrator model at ``rate_hz`` (2x2 and 2x1), input the tilt command.
    limit : float
        Tilt command limit [rad] (0.17, Sec. 3.4.1).
    """

    inputs = (Port("ref_x", "m"), Port("ref_y", "m"), Port("x", "m"), Port("y", "m"))
    outputs = (Port("roll_ref", "rad"), Port("pitch_ref", "rad"))

    def __init__(self, name: str, *, gains, kalman_gain, Ad, Bd, limit: float = 0.17,
                 tilt_model=None, rate_hz: float = 100.0, step_s: float | None = None):
        super().__init__(name, rate_hz=rate_hz, step_s=step_s)
        g = np.asarray(gains, float).ravel()
        if g.size not in (2, 3):
            raise ConfigError(f"gains: expected 2 or 3 values, got {g.size}")
        self.K = g
        self.integrator = g.size == 3
        self.M = np.asarray(kalman_gain, float).reshape(2)
        self.Ad = np.asarray(Ad, float).reshape(2, 2)
        self.Bd = np.asarray(Bd, float).reshape(2)
        self.limit = float(limit)
        # rows: x axis, y axis
        self.prior = np.zeros((2, 2))
        self.post = np.zeros((2, 2))
        self.xi = np.zeros(2)
        self.cmd = np.zeros(2)   # limited u per axis (u_x = -pitch_ref, u_y = roll_ref)
        self._v = np.zeros(2)
        # optional model of the attitude loop: the filter is driven by the modelled tilt
        self.tilt_model = None
        if tilt_model is not None:
            tAd, tBd, tC, n_delay = tilt_model
            self.tilt_model = (np.asarray(tAd, float), np.asarray(tBd, float).ravel(),
                               np.asarray(tC, float).ravel())
            self.tilt_x = np.zeros((2, self.tilt_model[0].shape[0]))
            self.tilt_delay = np.zeros((2, int(n_delay)))  # in-flight tilt commands, oldest first

    def initialize(self, t0: float) -> None:
        self.prior[:] = 0.0
        self.prior[0, 0], self.prior[1, 0] = self.u[2], self.u[3]
        self.xi[:] = 0.0
        if self.tilt_model is not None:
            self.tilt_x[:] = 0.0
            self.tilt_delay[:] = 0.0

    def _tilt(self, i: int) -> float:
        """Tilt acting over the coming period: the command, or the attitude model's output."""
        if self.tilt_model is None:
            return self.cmd[i]
        Ad, Bd, C = self.tilt_model
        tilt = float(C @ self.tilt_x[i])
        if self.tilt_delay.shape[1]:
            r = self.tilt_delay[i, 0]
            self.tilt_delay[i, :-1] = self.tilt_delay[i, 1:]
            self.tilt_delay[i, -1] = self.cmd[i]
        else:
            r = self.cmd[i]
        self.tilt_x[i] = Ad @ self.tilt_x[i] + Bd * r
        return tilt

    def output(self, t: float) -> None:
        u = self.u
        for i, (r, p) in enumerate(((u[0], u[2]), (u[1], u[3]))):
            pr = self.prior[i]
            post = pr + self.M * (p - pr[0])
            self.post[i] = post
            if self.integrator:
                v = -(self.K[0] * post[0] + self.K[1] * post[1] + self.K[2] * self.xi[i])
            else:
                v = -(self.K[0] * (post[0] - r) + self.K[1] * post[1])
            self._v[i] = v
            self.cmd[i] = min(max(v, -self.limit), self.limit)
        self.y[0] = self.cmd[1]
        self.y[1] = -self.cmd[0]

    def update(self) -> None:
        u = self.u
        for i, (r, p) in enumerate(((u[0], u[2]), (u[1], u[3]))):
            self.prior[i] = self.Ad @ self.post[i] + self.Bd * self._tilt(i)
            if self.integrator:
                e = r - p
                dv = -self.K[2] * e
                v = self._v[i]
                if not ((v >= self.limit and dv > 0) or (v <= -self.limit and dv < 0)):
                    self.xi[i] += self.h * e
