"""Linear single-axis models of the paper, eq. (14)-(17) and (28)-(31), as design models and plants.

Usage::

    G = axis_tf(axis="roll")                       # 2687 / (s^2 (s + 15.36)), eq. (28)
    sysd = axis_discrete(axis="roll", dt_s=0.01, delay=True)   # ZOH, 60 ms as 6 sample delays
    LinearAxisBlock("plant", axis="roll", delay=True)          # kind ``linear_axis``

Around hover (eq. 12-13) each axis decouples into

    y / u = K / (s^2 (s + omega_m))          (with the motor lag, eq. 28-31)
    y / u = (K / omega_m) / s^2              (the simple model without motor dynamics)

with, from :meth:`bench.vehicle.VehicleParams.axis_gain`, K = 2 r b_T omega_m / I_xx = 2687 (roll,
pitch), 4 b_d omega_m / I_zz = 220.6 (yaw) and -4 b_T omega_m / m = -313.7 (altitude, z down; the
paper prints -313.5, docs/design.md).  u is the normalised command (tau_xCMD, tau_yCMD, tau_zCMD, or
f_tCMD minus the hover command of eq. 13 for altitude) and y the angle [rad] or z [m].  Either model
may carry the axis' transport delay (Sec. 3.1.5: 60 ms on roll, pitch and yaw, none on altitude)
as a Pade approximant (continuous) or as whole sample delays (discrete).

State of :func:`axis_ss`: [y, y', a] with a = y'' the lagged command effect (motor model) or
[y, y'] (simple model), so the states are the angle, the rate and (for LQ/Kalman design with the
motor state, Table 8) the motor state.

:class:`LinearAxisBlock` (registry kind ``linear_axis``) runs one of these models as a plant with the
same port names as the nonlinear quadrotor (``tau_x_cmd`` -> ``phi``, ``p`` ...), discretised
exactly for the held inputs (ZOH).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from bench.cosim.block import Block, Port
from bench.errors import ConfigError

AXES = ("roll", "pitch", "yaw", "altitude")
#: the quadrotor input each axis model is driven by
AXIS_INPUT = {"roll": "tau_x_cmd", "pitch": "tau_y_cmd", "yaw": "tau_z_cmd", "altitude": "f_t_cmd"}
#: the quadrotor outputs (position-like, rate-like) each axis model produces
AXIS_OUTPUTS = {"roll": ("phi", "p"), "pitch": ("theta", "q"), "yaw": ("psi", "r"),
                "altitude": ("z", "vz")}
#: numerator K of eq. (28)-(31) as printed in the paper
PAPER_GAINS = {"roll": 2687.0, "pitch": 2687.0, "yaw": 220.6, "altitude": -313.5}


def _check_axis(axis: str) -> None:
    if axis not in AXES:
        raise ConfigError(f"axis: expected one of {', '.join(AXES)}, got {axis!r}")


def _vehicle(vehicle):
    from bench.plants.quadrotor import resolve_vehicle

    return resolve_vehicle(vehicle)


def axis_ss(vehicle=None, axis: str = "roll", *, motor: bool = True):
    """Continuous state-space model of one axis (no delay).

    Parameters
    ----------
    vehicle : VehicleParams or path, optional
        Vehicle parameters (default the paper's vehicle).
    axis : {"roll", "pitch", "yaw", "altitude"}
    motor : bool
        Include the first-order motor lag omega_m (eq. 28-31); ``False`` gives the double
        integrator (K / omega_m) / s^2.

    Returns
    -------
    control.StateSpace
        States [y, y', y''] (motor) or [y, y']; input the command; output y [rad] or z [m].
    """
    import control

    A, B, C = axis_matrices(vehicle, axis, motor=motor)
    names = AXIS_OUTPUTS[axis]
    states = [names[0], names[1]] + (["motor"] if motor else [])
    return control.ss(A, B, C, [[0.0]], inputs=[AXIS_INPUT[axis]], outputs=[names[0]],
                      states=states, name=f"{axis}_axis")


def axis_matrices(vehicle=None, axis: str = "roll", *, motor: bool = True):
    """(A, B, C) of :func:`axis_ss` as arrays (no python-control: what a run needs)."""
    _check_axis(axis)
    v = _vehicle(vehicle)
    k = v.axis_gain(axis)
    w = v.motor_cutoff_rad_s
    if motor:
        A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -w]]
        B = [[0.0], [0.0], [k]]
        C = [[1.0, 0.0, 0.0]]
    else:
        A = [[0.0, 1.0], [0.0, 0.0]]
        B = [[0.0], [k / w]]
        C = [[1.0, 0.0]]
    return np.array(A), np.array(B), np.array(C)


def axis_tf(vehicle=None, axis: str = "roll", *, motor: bool = True, delay: bool | float = False,
            pade_order: int = 3):
    """Transfer function of one axis, eq. (28)-(31) (``motor=True``) or K/omega_m / s^2.

    Parameters
    ----------
    delay : bool or float
        ``True``: the vehicle's delay for this axis (``delay_s``); a number: that delay [s];
        ``False``: none.  Continuous delays are Pade approximants of ``pade_order``.

    Returns
    -------
    control.TransferFunction
    """
    import control

    _check_axis(axis)
    v = _vehicle(vehicle)
    k = v.axis_gain(axis)
    w = v.motor_cutoff_rad_s
    g = control.tf([k], [1.0, w, 0.0, 0.0]) if motor else control.tf([k / w], [1.0, 0.0, 0.0])
    d = _delay_s(v, axis, delay)
    if d > 0:
        num, den = control.pade(d, pade_order)
        g = g * control.tf(num, den)
    return g


def axis_discrete(vehicle=None, axis: str = "roll", dt_s: float = 0.01, *, motor: bool = True,
                  delay: bool | float = False):
    """Discrete (ZOH) state-space model of one axis with the delay as whole sample delays.

    The delay states are appended after the plant states ([plant states, u[k-1], ..., u[k-n]]),
    which is the augmented model an LQG servo designed with the delay uses.

    Raises
    ------
    ConfigError
        When the delay is not a whole number of ``dt_s`` (within 1e-9 of one).
    """
    import control

    v = _vehicle(vehicle)
    sysd = control.c2d(axis_ss(v, axis, motor=motor), dt_s, method="zoh")
    n = delay_steps(_delay_s(v, axis, delay), dt_s)
    if n == 0:
        return sysd
    A, B, C = np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C)
    nx = A.shape[0]
    Ad = np.zeros((nx + n, nx + n))
    Ad[:nx, :nx] = A
    Ad[:nx, nx + n - 1:] = B  # the plant sees the oldest stored command u[k-n]
    for i in range(1, n):
        Ad[nx + i, nx + i - 1] = 1.0  # shift register
    Bd = np.zeros((nx + n, 1))
    Bd[nx, 0] = 1.0
    Cd = np.hstack([C, np.zeros((1, n))])
    states = list(sysd.state_labels) + [f"u_delay{i}" for i in range(1, n + 1)]
    return control.ss(Ad, Bd, Cd, [[0.0]], dt_s, inputs=sysd.input_labels,
                      outputs=sysd.output_labels, states=states, name=f"{axis}_axis_delayed")


def _delay_s(vehicle, axis: str, delay: bool | float) -> float:
    if delay is True:
        return float(getattr(vehicle.delay_s, axis))
    if delay is False or delay is None:
        return 0.0
    try:
        d = float(delay)
    except (TypeError, ValueError):
        raise ConfigError(f"delay: expected true, false or a delay in seconds, got {delay!r}") from None
    if not math.isfinite(d) or d < 0:
        raise ConfigError(f"delay: expected a finite delay >= 0 s, got {delay!r}")
    return d


def delay_steps(delay_s: float, dt_s: float) -> int:
    """``delay_s / dt_s`` as a whole number (docs/design.md: delays live on the tick grid)."""
    ratio = delay_s / dt_s
    n = round(ratio)
    if abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(f"delay {delay_s:g} s is not a whole number of {dt_s:g} s steps "
                          f"({ratio:.6g} steps)")
    return int(n)


class LinearAxisBlock(Block):
    """One linear axis model (eq. 28-31, or without motor dynamics) as a plant block.

    Registry kind ``linear_axis``.  Ports follow the quadrotor's: roll takes ``tau_x_cmd`` and
    gives ``phi``, ``p``; pitch ``tau_y_cmd`` -> ``theta``, ``q``; yaw ``tau_z_cmd`` -> ``psi``,
    ``r``; altitude ``f_t_cmd`` (absolute, default the hover command of eq. 13) -> ``z``, ``vz``,
    ``height``.  Integrated exactly for inputs held over each step (ZOH discretisation at the
    block's period); no direct feedthrough.

    Parameters
    ----------
    name : str
    axis : {"roll", "pitch", "yaw", "altitude"}
    params : str or Path, optional
        Vehicle parameter file (default the paper's vehicle).
    overrides : dict, optional
        Vehicle parameters replacing those of the file.
    motor : bool
        Include the motor lag (eq. 28-31); ``False``: K / omega_m / s^2.
    delay : bool or float
        Transport delay on the command: ``True`` the vehicle's ``delay_s`` for the axis, a number
        [s], or ``False``.  Must be a whole number of the block's steps.
    position0, rate0 : float
        Initial angle [rad] (z [m] for altitude) and its rate.
    """

    def __init__(self, name: str, *, axis: str = "roll", params=None, overrides: dict | None = None,
                 motor: bool = True, delay: bool | float = False, position0: float = 0.0,
                 rate0: float = 0.0, period_ticks: int = 1):
        from bench.plants.quadrotor import resolve_vehicle

        _check_axis(axis)
        self.axis = axis
        self.vehicle = resolve_vehicle(params, overrides)
        self.offset = self.vehicle.hover_command if axis == "altitude" else 0.0
        unit_y, unit_v = ("m", "m/s") if axis == "altitude" else ("rad", "rad/s")
        y_name, v_name = AXIS_OUTPUTS[axis]
        self.inputs = (Port(AXIS_INPUT[axis], "1", f"{axis} command", default=self.offset),)
        outs = [Port(y_name, unit_y), Port(v_name, unit_v)]
        if axis == "altitude":
            outs.append(Port("height", "m", "-z"))
            self.output_groups = {"position": ("z", "height"), "velocity": ("vz",)}
        else:
            self.output_groups = {"attitude": (y_name,), "rates": (v_name,)}
        self.outputs = tuple(outs)
        super().__init__(name, period_ticks=period_ticks)
        self.u[0] = self.offset
        self._A, self._B, _ = axis_matrices(self.vehicle, axis, motor=motor)
        self.delay_s = _delay_s(self.vehicle, axis, delay)
        n = self._A.shape[0]
        self.x0 = np.zeros(n)
        self.x0[0], self.x0[1] = float(position0), float(rate0)
        self.x = self.x0.copy()
        self._h = None
        self._buf: list[float] = []
        self._i = 0

    def bind(self, period_s: float) -> list[str]:
        problems = super().bind(period_s) if hasattr(Block, "bind") else []
        try:
            self._discretise(period_s)
        except ConfigError as exc:
            problems.append(str(exc))
        return problems

    def _discretise(self, h: float) -> None:
        n = delay_steps(self.delay_s, h)
        # ZOH as python-control's c2d computes it (scipy's cont2discrete): expm of h [[A, B], [0, 0]]
        nx, nu = self._B.shape
        em = np.vstack((np.hstack((self._A, self._B)), np.zeros((nu, nx + nu))))
        ms = expm(h * em)[:nx, :]
        self._Ad, self._Bd = ms[:, :nx], ms[:, nx:][:, 0]
        self._buf = [0.0] * n
        self._i = 0
        self._h = h

    def initialize(self, t0: float) -> None:
        self.x = self.x0.copy()
        self._buf = [0.0] * len(self._buf)
        self._i = 0
        self._write()

    def _write(self) -> None:
        self.y[0], self.y[1] = self.x[0], self.x[1]
        if self.axis == "altitude":
            self.y[2] = -self.x[0]

    def step(self, t: float, h: float) -> None:
        if self._h is None or abs(h - self._h) > 1e-12 * h:
            self._discretise(h)
        u = self.u[0] - self.offset
        buf = self._buf
        if buf:  # ring buffer: the oldest slot is the command of n steps ago
            u, buf[self._i] = buf[self._i], u
            self._i = (self._i + 1) % len(buf)
        self.x = self._Ad @ self.x + self._Bd * u
        self._write()

    def get_state(self):
        return (self.x.copy(), list(self._buf), self._i)

    def set_state(self, state) -> None:
        x, buf, i = state
        self.x = np.array(x, dtype=float)
        self._buf = list(buf)
        self._i = int(i)
