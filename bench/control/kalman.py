"""Kalman estimator blocks: attitude (eq. 22-24, Table 3) and altitude (eq. 25, Table 4).

Model: angle (height), rate (climb rate), motor-driven acceleration,
A = [[0,1,0],[0,0,1],[0,0,-omega_m]], B = G = [0,0,K] (K from eq. 28-31; altitude in height-up
with +4 b_T omega_m / m).  Attitude measures angle and rate, C = [[1,0,0],[0,1,0]]; altitude
measures height (rangefinder) and acceleration (accelerometer), C_Z = [[1,0,0],[0,0,1]].

Discretisation: a discrete steady-state filter on the ZOH (c2d) model at the estimator rate, with
the continuous design's noise intensities (Qd by Van Loan, Rd = R / h), so its poles map onto the
paper's continuous Kalman poles at any rate (:func:`bench.control.design.discrete_kalman`).

Timing: ``output(t_k)`` corrects the prior with the measurements at ``t_k`` and outputs the
filtered estimate x[k|k] (feedthrough from the measurements); ``step(t_k, h)`` predicts
x[k+1|k] = Ad x[k|k] + Bd cmd(t_k).  The ``cmd`` input is read only in ``step``
(``step_only_inputs``), so a controller fed by this estimator does not form an algebraic loop.

Which command (our decision): connect ``cmd`` to the command the plant *actually receives* --
with a transport delay, the delay block's output.  Fed the undelayed controller output instead,
the filter predicts the effect of each command 60 ms early: with the 60 ms delay the shipped
roll LQG then settles in 1.14 s instead of 0.78 s (Table 5 asks <= 1 s), and without delay
prediction it overshoots by > 80 % (tests/control/test_control_loops.py).
"""

from __future__ import annotations

import numpy as np

from bench.control.base import RateBlock
from bench.cosim.block import Port
from bench.errors import ConfigError

#: state index of each measurable state name
STATE_INDEX = {"angle": 0, "rate": 1, "accel": 2}
#: default measured states (eq. 22-24: angle and rate; eq. 25: height and acceleration)
DEFAULT_MEASURE = {"attitude": ("angle", "rate"), "altitude": ("angle", "accel")}
#: input port (name, unit) of each measured state
MEAS_PORTS = {
    "attitude": {"angle": ("angle", "rad"), "rate": ("rate", "rad/s"), "accel": ("accel", "rad/s2")},
    "altitude": {"angle": ("height", "m"), "rate": ("climb_rate", "m/s"), "accel": ("acc", "m/s2")},
}


def _family(axis: str) -> str:
    if axis == "altitude":
        return "altitude"
    if axis in ("roll", "pitch", "yaw"):
        return "attitude"
    raise ConfigError(f"axis: expected roll, pitch, yaw or altitude, got {axis!r}")


def estimator_model(vehicle, axis: str, measure=None):
    """(A, B, C) of the Kalman model of ``axis`` (eq. 22-25, bench sign convention).

    ``measure`` names the measured states (``angle``/``rate``/``accel``; for altitude ``angle``
    is the height); default eq. (22)-(25)'s C.
    """
    from bench.control.design import axis_model

    A, B, _ = axis_model(vehicle, axis, "motor")
    measure = tuple(measure or DEFAULT_MEASURE[_family(axis)])
    C = np.zeros((len(measure), 3))
    for i, m in enumerate(measure):
        C[i, STATE_INDEX[m]] = 1.0
    return A, B, C


class KalmanEstimator(RateBlock):
    """Steady-state discrete Kalman filter for one attitude axis or altitude.

    Parameters
    ----------
    name : str
    axis : {"roll", "pitch", "yaw", "altitude"}
    Q : float
        Process noise variance w (Tables 3-4: 1e-2 attitude, 3e-3 altitude).
    R : sequence of 2 floats
        Measurement variances (angle [rad^2], rate [rad^2/s^2]; or height [m^2], acc [m^2/s^4]).
    vehicle : str or dict, optional
        Vehicle file path or overrides (default: the paper's vehicle).
    x0 : sequence of 3 floats
        Initial estimate.
    rate_hz, step_s : see :class:`~bench.control.base.RateBlock`.

    Ports
    -----
    attitude: inputs cmd [1], angle [rad], rate [rad/s]; outputs angle, rate, accel [rad/s2].
    altitude: inputs cmd [1] (absolute f_tCMD; the hover command is subtracted), height [m],
    acc [m/s2] (vertical acceleration, up, gravity removed); outputs height, climb_rate, accel.
    """

    step_only_inputs = ("cmd",)

    def __init__(self, name: str, *, axis: str = "roll", Q: float = 1e-2,
                 R=(2.5e-4, 5e-2), measure=None, model=None, vehicle=None, x0=(0.0, 0.0, 0.0),
                 rate_hz: float = 100.0, step_s: float | None = None):
        from bench.control.design import discrete_kalman, kalman_gain
        from bench.vehicle import VehicleParams, load_vehicle

        fam = _family(axis)
        measure = tuple(measure or DEFAULT_MEASURE[fam])
        unknown = [m for m in measure if m not in STATE_INDEX]
        if unknown:
            raise ConfigError(f"measure: expected angle, rate or accel, got {unknown[0]!r}")
        self.inputs = (Port("cmd", "1", "command received by the plant"),) + tuple(
            Port(*MEAS_PORTS[fam][m]) for m in measure)
        if fam == "altitude":
            self.outputs = (Port("height", "m"), Port("climb_rate", "m/s"), Port("accel", "m/s2"))
        else:
            self.outputs = (Port("angle", "rad"), Port("rate", "rad/s"), Port("accel", "rad/s2"))
        super().__init__(name, rate_hz=rate_hz, step_s=step_s)
        if isinstance(vehicle, VehicleParams):
            veh = vehicle
        elif isinstance(vehicle, dict):
            veh = load_vehicle(None, vehicle)
        else:
            veh = load_vehicle(vehicle)
        R = np.asarray(R, float).ravel()
        if R.size != len(measure):
            raise ConfigError(f"R: expected {len(measure)} measurement variances (one per measured "
                              f"state), got {R.size}")
        A, B, C = estimator_model(veh, axis, measure)
        if model is not None:
            A, B = (np.asarray(m, float) for m in model)
        # continuous design: checks observability / positive R; its poles are Tables 3-4
        self.L_cont, self.poles = kalman_gain(A, B, C, Q, R)
        self.Ad, self.Bd, self.M = discrete_kalman(A, B, B, C, Q, R, self.h)
        self.C = C
        self.Bd = self.Bd[:, 0].copy()
        self.axis = axis
        self.offset = veh.hover_command if axis == "altitude" else 0.0
        self.x0 = np.asarray(x0, float).reshape(3)

    def discrete_poles(self) -> np.ndarray:
        """Filter poles mapped to the s-plane, log(eig(Ad - Ad M C)) / h [rad/s]."""
        z = np.linalg.eigvals(self.Ad @ (np.eye(3) - self.M @ self.C))
        return np.log(z.astype(complex)) / self.h

    # Hot path on Python floats: at 3 states numpy's per-call overhead (~1 us per small matmul)
    # is most of the cost, so the matrices are unpacked to tuples once per run (measured:
    # benchmarks/master_overhead.py, README "Performance").
    def initialize(self, t0: float) -> None:
        self._ad = tuple(tuple(r) for r in self.Ad.tolist())
        self._bd = tuple(self.Bd.tolist())
        self._mc = tuple(zip(self.M.T.tolist(), self.C.tolist()))  # (gain column, C row) per sensor
        self._pr = tuple(self.x0.tolist())
        self._po = self._pr

    def output(self, t: float) -> None:
        z = self.u.tolist()
        p0, p1, p2 = self._pr
        q0 = q1 = q2 = 0.0  # M (z - C prior)
        for ((m0, m1, m2), (c0, c1, c2)), zi in zip(self._mc, z[1:]):
            e = zi - (c0 * p0 + c1 * p1 + c2 * p2)
            q0 += m0 * e
            q1 += m1 * e
            q2 += m2 * e
        y = self.y
        y[0], y[1], y[2] = self._po = (p0 + q0, p1 + q1, p2 + q2)

    def update(self) -> None:
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self._ad
        b0, b1, b2 = self._bd
        x0, x1, x2 = self._po
        w = float(self.u[0]) - self.offset
        self._pr = (a00 * x0 + a01 * x1 + a02 * x2 + b0 * w,
                    a10 * x0 + a11 * x1 + a12 * x2 + b1 * w,
                    a20 * x0 + a21 * x1 + a22 * x2 + b2 * w)

    @property
    def prior(self) -> np.ndarray:
        """Predicted state for the coming measurement (copy)."""
        return np.array(getattr(self, "_pr", self.x0), float)

    @property
    def post(self) -> np.ndarray:
        """Last corrected estimate (copy)."""
        return np.array(getattr(self, "_po", self.x0), float)

    def get_state(self):
        return self.prior

    def set_state(self, state) -> None:
        self._pr = tuple(float(v) for v in np.ravel(state))
