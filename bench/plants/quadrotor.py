"""The paper's nonlinear 6-DOF quadrotor as a Python plant block (Hong et al. 2023, eq. 1-11).

Usage: ``QuadrotorBlock("plant", rig="roll", phi0=0.05)`` (the paper's vehicle on the roll rig,
0.05 rad off level), or in a system file ``plant: {kind: quadrotor, params: {rig: roll}}``.

The same physics, state order, parameter names and integration scheme are implemented in C in
``fmus/quadrotor/quadrotor.c``; the two agree to rounding (tests/plants).  Anything changed here
must be changed there.

State (16): position x, y, z [m] (NED earth frame); body velocity u, v, w [m/s] (V_B of eq. 1, 3);
Euler angles phi, theta, psi [rad] (ZYX); body rates p, q, r [rad/s] (omega_B); the four motor
thrusts T1..T4 [N] (first-order lag of eq. 8).

Physics
-------
* eq. (10) mixing with the frame of docs/design.md: M1 right (+y), M2 rear (-x), M3 left (-y), M4 front
  (+x); M2 and M4 spin counter-clockwise seen from above, so their drag torque is +tau_z.  Each
  M_cmd is clamped to [0, 1] (``sat_i`` = 1 when clamped).
* eq. (8)-(9) per motor: T_i' = omega_m (eff_i b_T M_i - T_i).  The drag torque obeys the same lag
  with gain b_d, so Q_i = (b_d / b_T) T_i exactly and needs no state of its own.  The efficiency
  eff_i multiplies the motor's steady thrust and torque *inside* the lag: a failing motor decays at
  its own bandwidth (and the plant keeps no direct feedthrough, which would otherwise close
  algebraic loops with feedthrough controllers).  Ours, the paper has no motor fault.
* forces/torques: f_t = sum T_i; tau_x = r (T3 - T1); tau_y = r (T4 - T2);
  tau_z = (b_d / b_T)(-T1 + T2 - T3 + T4).  With eq. (10) this is exactly eq. (11):
  tau_x settles at 2 r b_T tau_xCMD, hence 2 r b_T omega_m / I_xx = 2687 of eq. (28), and
  tau_z at 4 b_d tau_zCMD (eq. 30, 220.6).
* eq. (1) position' = R_zyx V_B; eq. (2) Euler' = T omega_B; eq. (3)
  V_B' = -omega_B x V_B + g R^T e_z + (-f_t e_z + f_w) / m; eq. (4)
  omega_B' = I^-1 (-omega_B x I omega_B + tau_B + tau_w).  f_w, tau_w are body-frame disturbances
  (as in eq. 3-4).  Gyroscopic and horizontal rotor forces are ignored, as in the paper (Sec. 2.2).
* the accelerometer reading is the specific force at the IMU (at the centre of mass), body frame:
  a_B - g R^T e_z with a_B = V_B' + omega_B x V_B, i.e. (-f_t e_z + f_w) / m in free flight and
  -g R^T e_z on an attitude rig whose pivot does not move.

Reconciliations of the paper relied on (docs/design.md)
-------------------------------------------------
* b_T = 9.134 N per M_cmd is the dynamic fit of eq. (26), the one eq. (28)-(31) use (static fit
  8.8381); it comes from the vehicle file (``thrust_gain_n``).
* Sec. 2.3 cites "(13), (14)" for the motor models: they are eq. (8) and (9), implemented here.
* 4 b_T omega_m / m = 313.7 from the parameters; eq. (31) prints 313.5.  The plant uses the
  parameters, so its altitude gain is 313.7.

Rigs (the paper's Figure 31 platforms)
--------------------------------------
``rig`` = ``free`` (6-DOF), ``roll`` / ``pitch`` / ``yaw`` (rotation about that one body axis only;
position, velocity and the other two angles are held at their initial values, the other rates at 0),
``altitude`` (vertical motion only, attitude held; start it level).  A rig freezes the derivatives
of the constrained states, which for these constraints (the other rates are zero) is the exact
constrained motion.

Inputs and defaults
-------------------
Commands (``input_mode="commands"``, default): ``f_t_cmd`` (absolute collective command of eq. 10;
default: the hover command m g / (4 b_T) of eq. 13, so a roll case connects only ``tau_x_cmd``),
``tau_x_cmd``, ``tau_y_cmd``, ``tau_z_cmd`` (default 0).  Motor mode (``input_mode="motors"``):
``m1_cmd`` .. ``m4_cmd`` (M_cmd per motor, default hover) instead of the four commands.  Always:
``f_wx f_wy f_wz`` [N], ``tau_wx tau_wy tau_wz`` [N.m] (default 0), ``eff_1`` .. ``eff_4`` (default 1).

Outputs at t + h are computed at the end of the step with the inputs held over it (FMI
co-simulation semantics), so ``sat_i`` and the ``f_w`` part of ``acc_*`` describe the step that
just ended; at t0 they use the inputs' defaults.  No direct feedthrough.

Integration: classical RK4 with equal sub-steps per block step (ceil(h / 1 ms) unless ``substeps``
is given), inputs held (ZOH) -- the scheme of the C FMU framework (``fmus/common/core.c``) and of
:mod:`bench.blocks.python_plant`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bench.cosim.block import Block, Port
from bench.errors import ConfigError, ValidationErrors

#: rig name -> FMU integer code (``rig`` parameter of the FMU)
RIGS = {"free": 0, "roll": 1, "pitch": 2, "yaw": 3, "altitude": 4}
#: input mode name -> FMU integer code (``input_mode`` parameter of the FMU)
INPUT_MODES = {"commands": 0, "motors": 1}

STATE_NAMES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r",
               "T1", "T2", "T3", "T4")
#: indices of the states a rig lets move (the motor lags always move)
_MOTORS = (12, 13, 14, 15)
FREE_STATES = {
    "free": tuple(range(16)),
    "roll": (6, 9) + _MOTORS,
    "pitch": (7, 10) + _MOTORS,
    "yaw": (8, 11) + _MOTORS,
    "altitude": (2, 5) + _MOTORS,
}

OUTPUTS = (
    Port("x", "m", "north position (NED)"), Port("y", "m", "east position"),
    Port("z", "m", "down position"),
    Port("vx", "m/s", "north velocity, earth frame"), Port("vy", "m/s", "east velocity"),
    Port("vz", "m/s", "down velocity"),
    Port("phi", "rad", "roll angle"), Port("theta", "rad", "pitch angle"),
    Port("psi", "rad", "yaw angle"),
    Port("p", "rad/s", "body roll rate"), Port("q", "rad/s", "body pitch rate"),
    Port("r", "rad/s", "body yaw rate"),
    Port("acc_x", "m/s2", "specific force at the IMU, body x"),
    Port("acc_y", "m/s2", "specific force at the IMU, body y"),
    Port("acc_z", "m/s2", "specific force at the IMU, body z"),
    Port("height", "m", "height above the start of the NED frame, -z"),
    *(Port(f"thrust_{i}", "N", f"thrust of motor {i}") for i in range(1, 5)),
    *(Port(f"sat_{i}", "1", f"1 when M{i}_cmd is clamped to [0, 1]") for i in range(1, 5)),
)
OUTPUT_NAMES = tuple(p.name for p in OUTPUTS)

OUTPUT_GROUPS = {
    "position": ("x", "y", "z", "height"),
    "velocity": ("vx", "vy", "vz"),
    "attitude": ("phi", "theta", "psi"),
    "rates": ("p", "q", "r"),
    "accel": ("acc_x", "acc_y", "acc_z"),
    "motors": tuple(f"thrust_{i}" for i in range(1, 5)) + tuple(f"sat_{i}" for i in range(1, 5)),
}

DISTURBANCE_INPUTS = (
    Port("f_wx", "N", "disturbance force, body x", default=0.0),
    Port("f_wy", "N", "disturbance force, body y", default=0.0),
    Port("f_wz", "N", "disturbance force, body z", default=0.0),
    Port("tau_wx", "N.m", "disturbance torque, body x", default=0.0),
    Port("tau_wy", "N.m", "disturbance torque, body y", default=0.0),
    Port("tau_wz", "N.m", "disturbance torque, body z", default=0.0),
    *(Port(f"eff_{i}", "1", f"efficiency of motor {i} (1 = nominal)", default=1.0)
      for i in range(1, 5)),
)


def input_ports(mode: str, hover: float) -> tuple[Port, ...]:
    """Input ports for ``mode`` ("commands" or "motors"); ``hover`` is the default thrust command."""
    if mode == "commands":
        head = (Port("f_t_cmd", "1", "collective command (absolute, eq. 10)", default=hover),
                Port("tau_x_cmd", "1", "roll torque command", default=0.0),
                Port("tau_y_cmd", "1", "pitch torque command", default=0.0),
                Port("tau_z_cmd", "1", "yaw torque command", default=0.0))
    else:
        head = tuple(Port(f"m{i}_cmd", "1", f"M_cmd of motor {i}", default=hover)
                     for i in range(1, 5))
    return head + DISTURBANCE_INPUTS


class QuadrotorModel:
    """Continuous-time right-hand side and outputs of the plant (no integration).

    Parameters
    ----------
    vehicle : bench.vehicle.VehicleParams
    rig : str
        One of :data:`RIGS`.
    input_mode : str
        One of :data:`INPUT_MODES`.
    """

    def __init__(self, vehicle, *, rig: str = "free", input_mode: str = "commands"):
        if rig not in RIGS:
            raise ConfigError(f"rig: expected one of {', '.join(RIGS)}, got {rig!r}")
        if input_mode not in INPUT_MODES:
            raise ConfigError(f"input_mode: expected one of {', '.join(INPUT_MODES)}, "
                              f"got {input_mode!r}")
        self.vehicle = vehicle
        self.rig = rig
        self.input_mode = input_mode
        self.m = vehicle.mass_kg
        self.r_arm = vehicle.arm_length_m
        self.ixx, self.iyy, self.izz = vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2
        self.b_t = vehicle.thrust_gain_n
        self.b_d = vehicle.drag_gain_nm
        self.w_m = vehicle.motor_cutoff_rad_s
        self.g = vehicle.gravity_m_s2
        self.frozen = tuple(i for i in range(16) if i not in FREE_STATES[rig])
        #: scratch: clamped motor commands and their saturation flags of the last evaluation
        self.sat = [0.0] * 4

    @property
    def hover_command(self) -> float:
        """f_tCMD = m g / (4 b_T), eq. (13)."""
        return self.m * self.g / (4.0 * self.b_t)

    def motor_commands(self, u) -> list[float]:
        """Clamped M_cmd per motor from the inputs (eq. 10); updates :attr:`sat`."""
        if self.input_mode == "commands":
            f, tx, ty, tz = u[0], u[1], u[2], u[3]
            raw = (f - tx - tz, f - ty + tz, f + tx - tz, f + ty + tz)  # eq. (10)
        else:
            raw = (u[0], u[1], u[2], u[3])
        out = []
        for i, mi in enumerate(raw):
            if mi < 0.0:
                out.append(0.0)
                self.sat[i] = 1.0
            elif mi > 1.0:
                out.append(1.0)
                self.sat[i] = 1.0
            else:
                out.append(mi)
                self.sat[i] = 0.0
        return out

    def targets(self, u) -> list[float]:
        """Steady thrust eff_i b_T M_i [N] each motor lag tends to (eq. 8)."""
        mc = self.motor_commands(u)
        b_t = self.b_t
        return [u[10] * b_t * mc[0], u[11] * b_t * mc[1], u[12] * b_t * mc[2], u[13] * b_t * mc[3]]

    def derivatives(self, s, u, targets) -> list[float]:
        """ds/dt for state ``s`` (16) with inputs ``u`` and motor ``targets`` (eq. 1-4, 8)."""
        _, _, _, vu, vv, vw, phi, th, psi, p, q, r, t1, t2, t3, t4 = s
        m, g, w_m = self.m, self.g, self.w_m
        sph, cph = math.sin(phi), math.cos(phi)
        sth, cth = math.sin(th), math.cos(th)
        sps, cps = math.sin(psi), math.cos(psi)
        # eq. (11) in terms of the thrust states (see module docstring for the mixing)
        f_t = t1 + t2 + t3 + t4
        tau_x = self.r_arm * (t3 - t1)
        tau_y = self.r_arm * (t4 - t2)
        tau_z = (self.b_d / self.b_t) * (-t1 + t2 - t3 + t4)
        # eq. (1): earth velocity = R_zyx V_B
        dx = cps * cth * vu + (-sps * cph + cps * sth * sph) * vv + (sps * sph + cps * sth * cph) * vw
        dy = sps * cth * vu + (cps * cph + sps * sth * sph) * vv + (-cps * sph + sps * sth * cph) * vw
        dz = -sth * vu + cth * sph * vv + cth * cph * vw
        # eq. (3): R^T e_z is R's third row
        du = -(q * vw - r * vv) - g * sth + u[4] / m
        dv = -(r * vu - p * vw) + g * cth * sph + u[5] / m
        dw = -(p * vv - q * vu) + g * cth * cph + (-f_t + u[6]) / m
        # eq. (2): Euler rates = T omega_B (singular at theta = +-90 deg, as ZYX angles are)
        tth = sth / cth
        dphi = p + sph * tth * q + cph * tth * r
        dth = cph * q - sph * r
        dpsi = (sph * q + cph * r) / cth
        # eq. (4), diagonal inertia
        ixx, iyy, izz = self.ixx, self.iyy, self.izz
        dp = (tau_x + u[7] - (izz - iyy) * q * r) / ixx
        dq = (tau_y + u[8] - (ixx - izz) * r * p) / iyy
        dr = (tau_z + u[9] - (iyy - ixx) * p * q) / izz
        # eq. (8): first-order motor lags
        d = [dx, dy, dz, du, dv, dw, dphi, dth, dpsi, dp, dq, dr,
             w_m * (targets[0] - t1), w_m * (targets[1] - t2),
             w_m * (targets[2] - t3), w_m * (targets[3] - t4)]
        for i in self.frozen:
            d[i] = 0.0
        return d

    def outputs(self, s, u, y) -> None:
        """Write the outputs (:data:`OUTPUT_NAMES` order) for state ``s`` and inputs ``u`` into ``y``."""
        targets = self.targets(u)  # also refreshes self.sat
        d = self.derivatives(s, u, targets)
        _, _, _, vu, vv, vw, phi, th, psi, p, q, r = s[:12]
        sph, cph = math.sin(phi), math.cos(phi)
        sth, cth = math.sin(th), math.cos(th)
        sps, cps = math.sin(psi), math.cos(psi)
        y[0], y[1], y[2] = s[0], s[1], s[2]
        # earth-frame velocity, eq. (1) (not d[0:3]: a rig freezes position but V_B is 0 there too)
        y[3] = cps * cth * vu + (-sps * cph + cps * sth * sph) * vv + (sps * sph + cps * sth * cph) * vw
        y[4] = sps * cth * vu + (cps * cph + sps * sth * sph) * vv + (-cps * sph + sps * sth * cph) * vw
        y[5] = -sth * vu + cth * sph * vv + cth * cph * vw
        y[6], y[7], y[8] = phi, th, psi
        y[9], y[10], y[11] = p, q, r
        g = self.g
        # specific force = V_B' + omega x V_B - g R^T e_z (V_B' as constrained by the rig)
        y[12] = d[3] + (q * vw - r * vv) + g * sth
        y[13] = d[4] + (r * vu - p * vw) - g * cth * sph
        y[14] = d[5] + (p * vv - q * vu) - g * cth * cph
        y[15] = -s[2]
        y[16], y[17], y[18], y[19] = s[12], s[13], s[14], s[15]
        y[20], y[21], y[22], y[23] = self.sat


#: largest internal step [s]; the C model's ``MODEL.max_step_s`` (fmus/quadrotor/quadrotor.c)
MAX_STEP_S = 1e-3


def substeps_for(h: float) -> int:
    """Sub-steps the FMU framework takes for a communication step ``h`` [s]:
    ceil(h / max_step_s) (``core_step`` in fmus/common/core.c, same 1e-9 slack)."""
    return max(1, math.ceil(h / MAX_STEP_S - 1e-9))


def rk4_step(f, s: list[float], h: float, n: int) -> list[float]:
    """Advance ``s`` by ``h`` with ``n`` classical RK4 sub-steps of ``f(s)`` (inputs held).

    Same formula and order of operations as :func:`bench.blocks.python_plant.rk4` and
    ``rk4()`` in fmus/common/core.c, so the Python plant and the FMU agree to rounding; on plain
    lists because a 16-state numpy array costs more per element than it saves.
    """
    hs = h / n
    half = 0.5 * hs
    sixth = hs / 6.0
    for _ in range(n):
        k1 = f(s)
        k2 = f([a + half * b for a, b in zip(s, k1)])
        k3 = f([a + half * b for a, b in zip(s, k2)])
        k4 = f([a + hs * b for a, b in zip(s, k3)])
        s = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
    return s


class QuadrotorBlock(Block):
    """The paper's quadrotor (eq. 1-11) as a bench block; registry kind ``quadrotor``.

    Parameters
    ----------
    name : str
        Block name (MCAP topics ``/<name>/position``, ``/attitude``, ``/rates``, ``/accel``,
        ``/velocity``, ``/motors``).
    params : str or Path, optional
        Vehicle parameter file (schema :class:`bench.vehicle.VehicleParams`); default the paper's
        vehicle, ``fmus/quadrotor/params.yaml``.
    overrides : dict, optional
        Vehicle parameters replacing those of the file (e.g. ``{"mass_kg": 2.0}``); unknown names
        and non-positive values are refused with the nearest valid name.
    rig : {"free", "roll", "pitch", "yaw", "altitude"}
        Test rig (Figure 31) or free flight.
    input_mode : {"commands", "motors"}
        Normalised commands of eq. (10) or the four M_cmd directly.
    substeps : int, optional
        RK4 sub-steps per block step.  Default (None): ceil(h / 1 ms), what the C FMU does, so
        the two agree at any step size.
    x0, y0, z0 : float
        Initial position [m], NED.
    vx0, vy0, vz0 : float
        Initial velocity [m/s], earth frame.
    phi0, theta0, psi0 : float
        Initial Euler angles [rad].
    p0, q0, r0 : float
        Initial body rates [rad/s].
    thrust0 : float or sequence of 4 floats, optional
        Initial motor thrusts [N]; default (None) the hover trim m g / 4 per motor (eq. 13).
    period_ticks : int
        Block period in master ticks.
    """

    output_groups = OUTPUT_GROUPS
    outputs = OUTPUTS
    feedthrough = False

    def __init__(self, name: str, *, params: str | Path | None = None, overrides: dict | None = None,
                 rig: str = "free", input_mode: str = "commands", substeps: int | None = None,
                 x0: float = 0.0, y0: float = 0.0, z0: float = 0.0,
                 vx0: float = 0.0, vy0: float = 0.0, vz0: float = 0.0,
                 phi0: float = 0.0, theta0: float = 0.0, psi0: float = 0.0,
                 p0: float = 0.0, q0: float = 0.0, r0: float = 0.0,
                 thrust0: float | list[float] | None = None, period_ticks: int = 1):
        vehicle = resolve_vehicle(params, overrides)
        self.model = QuadrotorModel(vehicle, rig=rig, input_mode=input_mode)
        self.inputs = input_ports(input_mode, self.model.hover_command)
        super().__init__(name, period_ticks=period_ticks)
        for p in self.inputs:
            self.u[self.input_index(p.name)] = p.default
        if substeps is not None and (not isinstance(substeps, int) or isinstance(substeps, bool)
                                     or substeps < 1):
            raise ConfigError(f"substeps: expected an integer >= 1, got {substeps!r}")
        self.substeps = substeps
        self.vehicle = vehicle
        self.rig = rig
        init = dict(x0=x0, y0=y0, z0=z0, vx0=vx0, vy0=vy0, vz0=vz0, phi0=phi0, theta0=theta0,
                    psi0=psi0, p0=p0, q0=q0, r0=r0)
        for key, value in init.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        if abs(theta0) >= math.pi / 2:
            raise ConfigError(f"theta0: expected |theta0| < pi/2 (ZYX Euler angles are singular "
                              f"at +-90 deg), got {theta0!r}")
        self._check_rig(init)
        hover = vehicle.mass_kg * vehicle.gravity_m_s2 / 4.0
        if thrust0 is None:
            thrusts = [hover] * 4
        elif isinstance(thrust0, (int, float)) and not isinstance(thrust0, bool):
            thrusts = [float(thrust0)] * 4
        else:
            thrusts = [float(v) for v in thrust0]
            if len(thrusts) != 4:
                raise ConfigError(f"thrust0: expected one number or 4 numbers [N], got {thrust0!r}")
        if any(t < 0 or not math.isfinite(t) for t in thrusts):
            raise ConfigError(f"thrust0: expected finite thrusts >= 0 N, got {thrust0!r}")
        self.initial_state = initial_state(init, thrusts)
        self._s = list(self.initial_state)

    def _check_rig(self, init: dict) -> None:
        movable = {"free": set(init), "roll": {"phi0", "p0"}, "pitch": {"theta0", "q0"},
                   "yaw": {"psi0", "r0"}, "altitude": {"z0", "vz0"}}[self.rig]
        rates = {"vx0", "vy0", "vz0", "p0", "q0", "r0"}
        for key in sorted(rates - movable):
            if init[key] != 0:
                raise ConfigError(f"{key}: the {self.rig} rig holds this motion, expected 0, "
                                  f"got {init[key]!r}")
        if self.rig == "altitude" and (init["phi0"] or init["theta0"]):
            raise ConfigError("the altitude rig holds the vehicle level: expected phi0 = theta0 = 0, "
                              f"got {init['phi0']!r}, {init['theta0']!r}")

    # -- Block hooks -------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        # outputs at t0 use the inputs' defaults, as the FMU initialises with its input start
        # values (the bench's FMU block passes inputs on at the first step): the two then agree
        # from t0 on.  Only sat_i and the f_w part of acc_* can depend on it.
        self._s = list(self.initial_state)
        self.model.outputs(self._s, [p.default for p in self.inputs], self.y)

    def step(self, t: float, h: float) -> None:
        # the outputs at t + h are computed with the inputs held over the step (no feedthrough)
        u = [float(v) for v in self.u]
        model = self.model
        targets = model.targets(u)
        n = self.substeps if self.substeps is not None else substeps_for(h)
        self._s = rk4_step(lambda s: model.derivatives(s, u, targets), self._s, h, n)
        model.outputs(self._s, u, self.y)

    def get_state(self):
        return (tuple(self._s), self.y.copy())

    def set_state(self, state) -> None:
        s, y = state
        self._s = list(s)
        self.y[:] = y

    @property
    def state(self) -> np.ndarray:
        """The current state vector (:data:`STATE_NAMES` order), a copy."""
        return np.array(self._s)


def initial_state(init: dict, thrusts: list[float]) -> list[float]:
    """State vector from initial-value parameters (earth-frame velocity -> V_B = R^T V)."""
    phi, th, psi = init["phi0"], init["theta0"], init["psi0"]
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(th), math.cos(th)
    sps, cps = math.sin(psi), math.cos(psi)
    R = ((cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * sth * cph),
         (sps * cth, cps * cph + sps * sth * sph, -cps * sph + sps * sth * cph),
         (-sth, cth * sph, cth * cph))
    v = (init["vx0"], init["vy0"], init["vz0"])
    vb = [sum(R[j][i] * v[j] for j in range(3)) for i in range(3)]
    return [float(init["x0"]), float(init["y0"]), float(init["z0"]), *vb, float(phi), float(th),
            float(psi), float(init["p0"]), float(init["q0"]), float(init["r0"]), *thrusts]


def resolve_vehicle(params=None, overrides: dict | None = None):
    """A validated :class:`~bench.vehicle.VehicleParams` from a file path, an existing
    ``VehicleParams`` or ``None`` (the paper's vehicle), with ``overrides`` applied.

    Raises
    ------
    ConfigError
        Unknown parameter names (with the nearest valid one) or out-of-range values.
    """
    from bench.vehicle import VehicleParams, load_vehicle
    from bench.yamlio import validate

    if overrides is not None and not isinstance(overrides, dict):
        raise ConfigError(f"overrides: expected a mapping of vehicle parameters, got {overrides!r}")
    base = params if isinstance(params, VehicleParams) else load_vehicle(params)
    if not overrides:
        return base
    merged = base.model_dump()
    for key, value in overrides.items():
        if key == "delay_s" and isinstance(value, dict):
            merged["delay_s"] = {**merged["delay_s"], **value}
        else:
            merged[key] = value
    # validated on their own so that a bad override is not blamed on a line of the file
    try:
        return validate(VehicleParams, merged, source="overrides")
    except ValidationErrors as exc:
        if len(exc.problems) == 1:  # one problem: one line
            raise ConfigError(exc.problems[0]) from None
        raise
