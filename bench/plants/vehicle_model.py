"""The paper's quadrotor with vehicle-level effects, vectorised over a batch of plants.

One implementation of the physics a *vehicle card* stands for (``kind: vehicle``, see
:mod:`bench.plants.cards`): the diagnosis replays records through it (a batch of candidate
vehicles times time windows, one row each) and :class:`bench.plants.vehicle_block.VehicleBlock`
flies it in test cases (a batch of one).  Without effects it is the Python plant
(:mod:`bench.plants.quadrotor`, eq. 1-11) -- tests/plants holds the two together.

Usage::

    fx = Effects.nominal()                       # or Effects.from_specs(card.effects)
    T, Th = motor_thrusts(u, h, vehicle, fx)     # u: (4, n) f_t, tau_x, tau_y, tau_z commands
    S, dW = body_simulate(s0, T_rows, Th_rows, h, vehicle, rows)   # (B, L+1, 12) states

Pieces, in signal order (each effect named as in the catalogue, bench/plants/effects.py):

* *axis commands* (f_t, tau_x, tau_y, tau_z: collective, roll, pitch, yaw) get the per-axis
  input effects (bias, gain, quantisation, deadzone, backlash, saturation, rate limit,
  actuator lag) sample by sample, then each axis its own transport delay (``input_delay``,
  fractional: exact for the zero-order-hold command), then mixing (eq. 10) and the clamp of
  each M_cmd to [0, 1];
* *motors*: T_i' = w_i (e_i g(t) b_T M_i - T_i) (eq. 8) with the efficiency e_i
  (``motor_efficiency``), the motor's own cutoff w_i (``motor_lag``) and the common thrust
  gain g(t) = 1 + rate t (``thrust_drift``, battery sag), integrated exactly over the piecewise
  constant delayed commands (a linear recursion, so a whole record is one ``lfilter``);
* *rigid body* (eq. 2, 4 and the translational eq. 1, 3 written with the earth-frame velocity,
  an exact change of variables): torques of eq. (11) plus the CG offset's torque
  f_t (y_cg, -x_cg, 0) (the thrust acts off the centre of mass; on a rig the pivot carries the
  weight instead, so it is m g cos(theta) cos(phi) (y_cg, -x_cg, 0)), minus the rotational drag
  lin w + quad |w| w per axis, and the gyroscopic term; RK4 per sample with the thrusts at
  the sample, its midpoint and its end;
* *sensors* (:func:`sensor_outputs`): the IMU's Euler angles are those of the IMU frame
  R_body R_mount (``imu_rotation``, ZYX), its rates R_mount^T w + bias (``gyro_bias``), its
  specific force R_mount^T (f + w' x r + w x (w x r)) + bias (``accel_bias``) at the geometric
  centre r = -r_cg; height = -z.

Decisions (ours): the inertia is not moved with the CG (a parallel-axis change of
m |r_cg|^2, 0.5 % of I_xx at 8 mm); a rig (Fig. 31) freezes the derivatives of the states it
holds, as the plant does; the thrust drift is evaluated at each sample's midpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from bench.plants.effects import INPUT_ORDER, apply_static

#: axis commands in plant port order (f_t_cmd, tau_x_cmd, tau_y_cmd, tau_z_cmd)
AXES = ("collective", "roll", "pitch", "yaw")
COMMAND_PORTS = ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")
MOTOR_PORTS = ("m1_cmd", "m2_cmd", "m3_cmd", "m4_cmd")
#: the vehicle file's delay key of each axis
DELAY_KEYS = {"collective": "altitude", "roll": "roll", "pitch": "pitch", "yaw": "yaw"}
#: sensor outputs of a vehicle record
OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height")
#: body state order of :func:`body_simulate`
BODY = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
#: body states a rig lets move (plant's FREE_STATES without the motors)
RIG_STATES = {
    "free": tuple(range(12)),
    "roll": (6, 9), "pitch": (7, 10), "yaw": (8, 11), "altitude": (2, 5),
}
#: mixing of eq. (10): M = MIX @ (f_t, tau_x, tau_y, tau_z)
MIX = np.array([[1.0, -1.0, 0.0, -1.0],
                [1.0, 0.0, -1.0, 1.0],
                [1.0, 1.0, 0.0, -1.0],
                [1.0, 0.0, 1.0, 1.0]])
UNMIX = np.linalg.inv(MIX)
#: per-axis input effects in physical order (delay and lag are handled apart)
_STATIC = tuple(n for n in INPUT_ORDER if n not in ("input_delay", "actuator_lag"))


@dataclass(frozen=True)
class Effects:
    """Vehicle-level effect values of one plant (absent values = the nominal vehicle).

    Attributes
    ----------
    efficiency : tuple of 4 float
        Motor efficiencies (thrust and drag torque x e_i).
    cutoff : tuple of 4 float or None
        Motor cutoffs w_i [rad/s]; None entries take the vehicle's w_m.
    thrust_drift : float
        Thrust gain rate [1/s]: gain 1 + rate t.
    cg : tuple of 2 float
        Centre of mass offset (x, y) [m], body frame.
    drag_lin, drag_quad : tuple of 3 float
        Rotational drag per axis [N m s/rad], [N m s^2/rad^2].
    delay : tuple of 4 float or None
        Transport delay per axis (:data:`AXES`) [s]; None takes the vehicle file's.
    axis : dict
        Per-axis input effects ``{axis: {name: value}}`` (catalogue names, single-axis meaning).
    damping, friction : tuple of 3 float
        A test stand's bearing per rotational axis, per unit inertia: viscous damping [1/s],
        Coulomb friction [rad/s^2] (with sticking: :func:`settle_friction`).
    imu_rotation : tuple of 3 float
        IMU mounting rotation (roll, pitch, yaw) [rad], ZYX.
    gyro_bias, accel_bias : tuple of 3 float
        [rad/s], [m/s^2].
    fusion_s : tuple of 2 float
        Time constants [s] of the attitude fusion (roll/pitch, yaw): a gyro bias b offsets the
        fused angle by b x that constant.
    fusion_yaw_unsettled : float
        Share of the yaw offset not yet built at the record's start (0 settled, 1 just started).
    sensors : dict
        Output-side effects ``{output: {"sensor_lag": cutoff, "extra_lag": cutoff,
        "quantization": step}}``: ``sensor_lag`` the card's stated lag (a fusion lag),
        ``extra_lag`` a ``sensor_lag`` effect, in series after it (missing physics adds to what
        the card knows).
    """

    efficiency: tuple = (1.0, 1.0, 1.0, 1.0)
    cutoff: tuple = (None, None, None, None)
    thrust_drift: float = 0.0
    cg: tuple = (0.0, 0.0)
    drag_lin: tuple = (0.0, 0.0, 0.0)
    drag_quad: tuple = (0.0, 0.0, 0.0)
    delay: tuple = (None, None, None, None)
    axis: dict = field(default_factory=dict)
    imu_rotation: tuple = (0.0, 0.0, 0.0)
    gyro_bias: tuple = (0.0, 0.0, 0.0)
    #: what a biased gyro does to the fused Euler output: an attitude fusion that corrects the
    #: gyro with the accelerometer (roll, pitch) settles at an offset of bias x its time
    #: constant [s] (roll/pitch, yaw)
    fusion_s: tuple = (0.0, 0.0)
    #: share of that yaw offset still to build at the record's first sample (0: settled; 1: the
    #: fusion started with the record), decaying with the yaw constant -- a property of the
    #: record, not of the vehicle (see :meth:`euler_settling`)
    fusion_yaw_unsettled: float = 0.0
    #: what a biased accelerometer does to the fused roll and pitch: the fusion's gravity
    #: reference tilts by (-b_y / g, b_x / g), by this share (1: fully)
    accel_fusion: float = 0.0
    accel_bias: tuple = (0.0, 0.0, 0.0)
    sensors: dict = field(default_factory=dict)
    #: a test stand's bearing, per rotational axis and per unit inertia: viscous damping [1/s]
    #: and Coulomb friction [rad/s^2]
    damping: tuple = (0.0, 0.0, 0.0)
    friction: tuple = (0.0, 0.0, 0.0)

    def delays(self, vehicle) -> np.ndarray:
        """Delay per axis [s] (the vehicle file's where not set)."""
        d = vehicle.delay_s.model_dump()
        return np.array([d[DELAY_KEYS[a]] if v is None else float(v)
                         for a, v in zip(AXES, self.delay)])

    def euler_offset(self, g: float = 9.81) -> tuple:
        """The fused Euler outputs' offset biased inertial sensors leave [rad] (``fusion_s``,
        ``accel_fusion``)."""
        b, (t_rp, t_y) = self.gyro_bias, self.fusion_s
        a, k = self.accel_bias, self.accel_fusion
        return (b[0] * t_rp - k * a[1] / g, b[1] * t_rp + k * a[0] / g, b[2] * t_y)

    @property
    def yaw_settles(self) -> bool:
        """Whether the fused yaw's gyro-bias offset still builds during the record."""
        return self.gyro_bias[2] != 0.0 and self.fusion_s[1] > 0.0 \
            and self.fusion_yaw_unsettled != 0.0

    def euler_settling(self, t: np.ndarray) -> np.ndarray | None:
        """What the fused yaw lacks of its settled gyro-bias offset at times ``t`` [s] from the
        record's start, ``-b_r tau_y u exp(-t / tau_y)`` [rad] (None when nothing).

        Decisions (ours): a fusion that corrects the yaw gyro by a magnetometer settles slowly
        (tau_y ~ 10 s), so a record that starts soon after the IMU did (a BNO055 powered with
        the vehicle) shows the offset still building: the psi drift it leaves is what tells the
        bias from the rate.  Roll and pitch settle on gravity within about a second, inside the
        first window's burn-in, and are taken as settled.
        """
        if not self.yaw_settles:
            return None
        b, tau, u = self.gyro_bias[2], self.fusion_s[1], self.fusion_yaw_unsettled
        return -b * tau * u * np.exp(-np.asarray(t, float) / tau)

    def cutoffs(self, vehicle) -> np.ndarray:
        w = vehicle.motor_cutoff_rad_s
        return np.array([w if v is None else float(v) for v in self.cutoff])

    def with_value(self, name: str, key, value) -> "Effects":
        """A copy with one entry changed (``key``: index for tuples, (axis|output, effect) for
        the dicts)."""
        cur = getattr(self, name)
        if isinstance(cur, dict):
            outer, inner = key
            new = {k: dict(v) for k, v in cur.items()}
            new.setdefault(outer, {})[inner] = value
            return replace(self, **{name: new})
        if isinstance(cur, tuple):
            lst = list(cur)
            lst[key] = value
            return replace(self, **{name: tuple(lst)})
        return replace(self, **{name: value})


# -- commands -> motor thrusts ----------------------------------------------------------------
def axis_commands(commands: np.ndarray, *, motors: bool = False) -> np.ndarray:
    """(4, n) axis commands from a record's four commands or four motor commands.

    Mixing is linear and invertible (eq. 10), so motor commands become the axis commands that
    produce them exactly; the clamp acts on the motors either way.
    """
    c = np.asarray(commands, float)
    return UNMIX @ c if motors else c


def shaped_commands(u: np.ndarray, h: float, fx: Effects) -> np.ndarray:
    """Per-axis input effects applied to the (4, n) axis commands, sample by sample.

    The actuator lag is applied to the undelayed samples (lag and delay commute) as the exact
    per-sample mean of its response, which the zero-order-hold motor step then uses.
    """
    if not fx.axis:
        return u
    out = u.copy()
    for i, a in enumerate(AXES):
        e = fx.axis.get(a)
        if not e:
            continue
        v = out[i]
        for name in _STATIC:
            if name in e:
                v = apply_static(name, e[name], v, h)
        if "actuator_lag" in e and np.isfinite(e["actuator_lag"]):
            v = lag_mean(v, e["actuator_lag"], h)
        out[i] = v
    return out


def lag_mean(u: np.ndarray, cutoff: float, h: float) -> np.ndarray:
    """Per-sample mean of w/(s + w) driven by the zero-order-hold ``u``, from its steady state
    at ``u[0]``: x_{k+1} = a x_k + (1 - a) u_k, mean_k = u_k + (x_k - u_k)(1 - a) / (w h)."""
    from scipy import signal  # here: its import is 0.5 s, and a linear diagnosis needs none

    a = float(np.exp(-cutoff * h))
    x = signal.lfilter([0.0, 1.0 - a], [1.0, -a], u, zi=[a * u[0]])[0]
    x[0] = u[0]
    return u + (x - u) * (1.0 - a) / (cutoff * h)


def motor_thrusts(u: np.ndarray, h: float, vehicle, fx: Effects, *, t0: float = 0.0,
                  thrust0: np.ndarray | None = None):
    """Motor thrusts [N] at every sample and sample midpoint.

    Parameters
    ----------
    u : ndarray (4, n)
        Axis commands at the samples (held over each sample, :func:`shaped_commands` applied
        or not -- this function applies them).
    h : float
        Sample period [s].
    vehicle : bench.vehicle.VehicleParams
    fx : Effects
    t0 : float
        Time of the first sample [s] (for the thrust drift).
    thrust0 : ndarray (4,), optional
        Thrusts at the first sample; default: the steady state of the first command.

    Returns
    -------
    T : ndarray (n + 1, 4)
        Thrust at the samples t0 + k h, k = 0..n.
    Th : ndarray (n, 4)
        Thrust at the midpoints t0 + (k + 1/2) h.
    """
    from scipy import signal

    u = shaped_commands(np.asarray(u, float), h, fx)
    n = u.shape[1]
    delays = fx.delays(vehicle) / h
    m = np.floor(delays + 1e-9).astype(int)
    f = np.where(delays - m < 1e-9, 0.0, delays - m)
    # sub-interval boundaries within a sample (fractions of h) where a delayed axis switches
    cuts = np.unique(np.concatenate([[0.0, 1.0], f[f > 0]]))
    # value of each axis before/after its switch: u[k - m - 1] / u[k - m], held at u[0] before
    idx = np.arange(n)
    new = np.stack([u[i][np.clip(idx - m[i], 0, n - 1)] for i in range(4)])
    old = np.stack([u[i][np.clip(idx - m[i] - 1, 0, n - 1)] for i in range(4)])
    t_mid = t0 + (idx + 0.5) * h
    gain = vehicle.thrust_gain_n * (1.0 + fx.thrust_drift * t_mid)
    eff = np.asarray(fx.efficiency, float)
    w = fx.cutoffs(vehicle)
    # targets per sub-interval j: (J, 4, n)
    targets = []
    for j in range(len(cuts) - 1):
        mid = 0.5 * (cuts[j] + cuts[j + 1])
        ax = np.where((mid < f)[:, None], old, new)  # axes not yet switched: old
        mcmd = np.clip(MIX @ ax, 0.0, 1.0)
        targets.append(eff[:, None] * gain[None, :] * mcmd)
    targets = np.stack(targets)
    if thrust0 is None:
        thrust0 = targets[0, :, 0]
    T = np.empty((n + 1, 4))
    Th = np.empty((n, 4))
    for i in range(4):
        a = np.exp(-w[i] * h)
        # input of the recursion T_{k+1} = a T_k + b_k over the sub-intervals, and the same to h/2
        b = np.zeros(n)
        bh = np.zeros(n)
        for j in range(len(cuts) - 1):
            lo, hi = cuts[j] * h, cuts[j + 1] * h
            b += targets[j, i] * (np.exp(-w[i] * (h - hi)) - np.exp(-w[i] * (h - lo)))
            lo2, hi2 = min(lo, 0.5 * h), min(hi, 0.5 * h)
            if hi2 > lo2:
                bh += targets[j, i] * (np.exp(-w[i] * (0.5 * h - hi2)) - np.exp(-w[i] * (0.5 * h - lo2)))
        Tk = signal.lfilter([1.0], [1.0, -a], b, zi=[a * thrust0[i]])[0]
        T[0, i] = thrust0[i]
        T[1:, i] = Tk
        Th[:, i] = np.exp(-w[i] * 0.5 * h) * T[:-1, i] + bh
    return T, Th


# -- rigid body -------------------------------------------------------------------------------


@dataclass
class Rows:
    """Per-row plant parameters of a batch (arrays of shape (B,) or (B, k))."""

    cg: np.ndarray  # (B, 2)
    drag_lin: np.ndarray  # (B, 3)
    drag_quad: np.ndarray  # (B, 3)
    damping: np.ndarray | None = None  # (B, 3) per unit inertia [1/s]
    friction: np.ndarray | None = None  # (B, 3) per unit inertia [rad/s^2]

    @classmethod
    def of(cls, effects: list[Effects]) -> "Rows":
        return cls(np.array([e.cg for e in effects], float),
                   np.array([e.drag_lin for e in effects], float),
                   np.array([e.drag_quad for e in effects], float),
                   np.array([e.damping for e in effects], float),
                   np.array([e.friction for e in effects], float))


class Body:
    """Right-hand side of the rigid body (eq. 1-4) for a batch, thrusts given.

    Parameters
    ----------
    vehicle : bench.vehicle.VehicleParams
    rig : str
        ``free`` or a rig of :data:`RIG_STATES`.
    rows : Rows
    """

    def __init__(self, vehicle, rig: str, rows: Rows, *, horizontal: bool = True):
        self.m = vehicle.mass_kg
        self.g = vehicle.gravity_m_s2
        self.r = vehicle.arm_length_m
        self.kd = vehicle.drag_gain_nm / vehicle.thrust_gain_n
        self.I = np.array([vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2])
        self.rig = rig
        #: integrate the horizontal position and velocity (a replay of sensor outputs needs
        #: neither: without translational drag nothing else depends on them)
        self.horizontal = horizontal
        self.mask = np.zeros(12)
        self.mask[list(RIG_STATES[rig])] = 1.0
        self.rows = rows
        self.has_cg = bool(np.any(rows.cg))
        self.has_lin = bool(np.any(rows.drag_lin))
        self.has_quad = bool(np.any(rows.drag_quad))
        self.has_damp = rows.damping is not None and bool(np.any(rows.damping))
        self.has_fric = rows.friction is not None and bool(np.any(rows.friction))
        #: per rotational axis and row, whether a stand's friction holds the body (Karnopp;
        #: updated between steps by :func:`settle_friction`)
        self.stuck = np.zeros((3, rows.friction.shape[0]), bool) if self.has_fric else None
        #: external body-frame torque [N m] and force [N] (3, B) of eq. (3)-(4), or None
        self.tau_w = None
        self.f_w = None

    def torques(self, s: np.ndarray, T: np.ndarray, trig=None):
        """Body torques [N m] (tau_x, tau_y, tau_z), each (B,), for states ``s`` (12, B) and
        thrusts ``T`` (4, B); ``trig``: (cos phi, cos theta) when already computed."""
        t1, t2, t3, t4 = T
        tx = self.r * (t3 - t1)
        ty = self.r * (t4 - t2)
        tz = self.kd * (t2 + t4 - t1 - t3)
        rows = self.rows
        if self.has_cg:
            if self.rig == "free":
                lever = t1 + t2 + t3 + t4
            else:  # the pivot carries the weight, which acts at the centre of mass
                cph, cth = trig if trig is not None else (np.cos(s[6]), np.cos(s[7]))
                lever = self.m * self.g * cth * cph
            tx = tx + lever * rows.cg[:, 1]
            ty = ty - lever * rows.cg[:, 0]
        p, q, r = s[9], s[10], s[11]
        if self.has_lin:
            tx = tx - rows.drag_lin[:, 0] * p
            ty = ty - rows.drag_lin[:, 1] * q
            tz = tz - rows.drag_lin[:, 2] * r
        if self.has_quad:
            tx = tx - rows.drag_quad[:, 0] * np.abs(p) * p
            ty = ty - rows.drag_quad[:, 1] * np.abs(q) * q
            tz = tz - rows.drag_quad[:, 2] * np.abs(r) * r
        if self.has_damp:
            I = self.I
            tx = tx - I[0] * rows.damping[:, 0] * p
            ty = ty - I[1] * rows.damping[:, 1] * q
            tz = tz - I[2] * rows.damping[:, 2] * r
        if self.tau_w is not None:
            tx, ty, tz = tx + self.tau_w[0], ty + self.tau_w[1], tz + self.tau_w[2]
        return tx, ty, tz

    def __call__(self, s: np.ndarray, T: np.ndarray) -> np.ndarray:
        """ds/dt (12, B)."""
        phi, th, psi, p, q, r = s[6], s[7], s[8], s[9], s[10], s[11]
        sph, cph = np.sin(phi), np.cos(phi)
        sth, cth = np.sin(th), np.cos(th)
        tx, ty, tz = self.torques(s, T, (cph, cth))
        ixx, iyy, izz = self.I
        d = np.empty_like(s)
        if self.rig == "free":
            a = (T[0] + T[1] + T[2] + T[3]) / self.m
            d[2] = s[5]
            d[5] = self.g - a * cth * cph
            if self.horizontal:
                sps, cps = np.sin(psi), np.cos(psi)
                d[0], d[1] = s[3], s[4]
                d[3] = -a * (cps * sth * cph + sps * sph)
                d[4] = -a * (sps * sth * cph - cps * sph)
                if self.f_w is not None:  # R f_w / m
                    R = rotation_zyx(phi, th, psi)
                    d[3:6] += np.einsum("ijb,jb->ib", R, self.f_w) / self.m
            else:
                d[0] = d[1] = d[3] = d[4] = 0.0
        else:
            d[0:5] = 0.0
            d[2] = s[5]
            d[5] = self.g - (T[0] + T[1] + T[2] + T[3]) / self.m if self.rig == "altitude" else 0.0
        icth = 1.0 / cth
        tth = sth * icth
        sq, cr = sph * q, cph * r
        d[6] = p + (sq + cr) * tth
        d[7] = cph * q - sph * r
        d[8] = (sq + cr) * icth
        d[9] = (tx - (izz - iyy) * q * r) / ixx
        d[10] = (ty - (ixx - izz) * r * p) / iyy
        d[11] = (tz - (iyy - ixx) * p * q) / izz
        if self.has_fric:
            self._friction(s, d)
        if self.rig != "free":
            d *= self.mask[:, None]
        return d

    def _friction(self, s: np.ndarray, d: np.ndarray) -> None:
        """A stand's Coulomb friction on the angular accelerations ``d[9:12]``, in place
        (Karnopp: a stuck axis is held while the applied acceleration is within the level,
        and breaks away by the excess; a sliding one is braked by the level)."""
        for k in range(3):
            c = self.rows.friction[:, k]
            a = d[9 + k]
            held = self.stuck[k]
            d[9 + k] = np.where(held, np.where(np.abs(a) <= c, 0.0, a - c * np.sign(a)),
                                a - c * np.sign(s[9 + k]))


def settle_friction(body: Body, s_prev: np.ndarray, s: np.ndarray) -> None:
    """After a step from ``s_prev`` to ``s`` (12, B): an axis with friction that reversed stops
    and sticks; a stuck one that moved broke away (``s`` and ``body.stuck`` in place).

    Decisions (ours): Karnopp's model, as the single-axis replay's (:mod:`bench.plants.friction`)
    -- a smoothed sign (a steep viscous band around zero rate) lets a stand creep where its
    bearing holds, and the creep grows with the reversals, so a chirp's rising frequency read as
    friction rising over the record."""
    if body.stuck is None:
        return
    for k in range(3):
        on = body.rows.friction[:, k] > 0.0
        w0, w = s_prev[9 + k], s[9 + k]
        moved = w != 0.0
        reversed_ = on & ~body.stuck[k] & (w0 * w <= 0.0)
        s[9 + k] = np.where(reversed_, 0.0, w)
        body.stuck[k] = on & ((body.stuck[k] & ~moved) | reversed_)


def body_simulate(s0: np.ndarray, T: np.ndarray, Th: np.ndarray, h: float, body: Body):
    """RK4 of the body over L samples for a batch.

    Parameters
    ----------
    s0 : ndarray (12, B)
        Initial body states.
    T : ndarray (L + 1, 4, B)
        Thrusts at the samples; ``Th`` (L, 4, B) at the midpoints.
    h : float
    body : Body

    Returns
    -------
    S : ndarray (L + 1, 12, B)
        States at the samples.
    D : ndarray (L + 1, 12, B)
        Their derivatives (the angular accelerations for the accelerometer's lever arm).
    """
    L = Th.shape[0]
    S = np.empty((L + 1,) + s0.shape)
    D = np.empty_like(S)
    s = np.array(s0, float)
    S[0] = s
    half = 0.5 * h
    for k in range(L):
        k1 = body(s, T[k])
        D[k] = k1
        k2 = body(s + half * k1, Th[k])
        k3 = body(s + half * k2, Th[k])
        k4 = body(s + h * k3, T[k + 1])
        s_new = s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        settle_friction(body, s, s_new)
        s = s_new
        S[k + 1] = s
    D[L] = body(s, T[L])
    return S, D


# -- sensors ----------------------------------------------------------------------------------
def rotation_zyx(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (body -> earth for Euler angles), shape (3, 3, ...)."""
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    sy, cy = np.sin(yaw), np.cos(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def sensor_outputs(S: np.ndarray, D: np.ndarray, T: np.ndarray, vehicle, rig: str,
                   mounts: np.ndarray, gyro_bias: np.ndarray, accel_bias: np.ndarray,
                   cg: np.ndarray, names, euler_offset: np.ndarray | None = None) -> np.ndarray:
    """The IMU's and height sensor's readings, shape (len(names), L, B) (see
    :func:`sensor_readings`)."""
    out = sensor_readings(S, D, T, vehicle, rig, mounts, gyro_bias, accel_bias, cg, names,
                          euler_offset)
    return np.stack([out[n] for n in names])


def sensor_readings(S: np.ndarray, D: np.ndarray, T: np.ndarray, vehicle, rig: str,
                    mounts: np.ndarray, gyro_bias: np.ndarray, accel_bias: np.ndarray,
                    cg: np.ndarray, names, euler_offset: np.ndarray | None = None) -> dict:
    """The IMU's and height sensor's readings, ``{name: (L, B)}`` (views where they are states).

    Parameters
    ----------
    S, D : ndarray (L, 12, B)
        Body states and derivatives at the samples.
    T : ndarray (L, 4, B)
        Thrusts at the samples.
    mounts : ndarray (B, 3)
        IMU mounting rotation (roll, pitch, yaw) [rad] per row.
    gyro_bias, accel_bias, cg : ndarray (B, 3), (B, 3), (B, 2)
    names : sequence of str
        Outputs wanted (:data:`OUTPUTS`).
    """
    names = list(names)
    out = {}
    rotated = bool(np.any(mounts))
    Rm = rotation_zyx(mounts[:, 0], mounts[:, 1], mounts[:, 2]) if rotated else None  # (3,3,B)
    if {"phi", "theta", "psi"} & set(names):
        if rotated:
            R = rotation_zyx(S[:, 6], S[:, 7], S[:, 8])  # (3, 3, L, B)
            Ri = np.einsum("ijlb,jkb->iklb", R, Rm)
            out["phi"] = np.arctan2(Ri[2, 1], Ri[2, 2])
            out["theta"] = -np.arcsin(np.clip(Ri[2, 0], -1.0, 1.0))
            out["psi"] = np.arctan2(Ri[1, 0], Ri[0, 0])
        else:
            out["phi"], out["theta"], out["psi"] = S[:, 6], S[:, 7], S[:, 8]
        if euler_offset is not None and np.any(euler_offset):  # a biased gyro's fusion offset
            for k, n in enumerate(("phi", "theta", "psi")):
                out[n] = out[n] + euler_offset[:, k][None]
    if {"p", "q", "r"} & set(names):
        w = S[:, 9:12]  # (L, 3, B)
        if rotated:
            w = np.einsum("jib,ljb->lib", Rm, w)
        if np.any(gyro_bias):
            w = w + gyro_bias.T[None]
        out["p"], out["q"], out["r"] = w[:, 0], w[:, 1], w[:, 2]
    if {"acc_x", "acc_y", "acc_z"} & set(names):
        L, B = S.shape[0], S.shape[2]
        if rig == "free":
            f = np.zeros((L, 3, B))
            f[:, 2] = -T.sum(axis=1) / vehicle.mass_kg
            if np.any(cg):  # the IMU at the geometric centre, r = -r_cg from the centre of mass
                rx, ry = -cg[:, 0], -cg[:, 1]
                p, q, r = S[:, 9], S[:, 10], S[:, 11]
                dp, dq, dr = D[:, 9], D[:, 10], D[:, 11]
                # w' x r + w x (w x r) with r = (rx, ry, 0)
                wr = p * rx + q * ry
                f[:, 0] += -dr * ry + (p * wr - (p * p + q * q + r * r) * rx)
                f[:, 1] += dr * rx + (q * wr - (p * p + q * q + r * r) * ry)
                f[:, 2] += (dp * ry - dq * rx) + r * wr
        else:  # the pivot does not move: gravity only
            g = vehicle.gravity_m_s2
            phi, th = S[:, 6], S[:, 7]
            f = -g * np.stack([-np.sin(th), np.cos(th) * np.sin(phi), np.cos(th) * np.cos(phi)],
                              axis=1)
            if rig == "altitude":
                f = f + np.stack([np.zeros_like(phi), np.zeros_like(phi), D[:, 5]], axis=1)
        if rotated:
            f = np.einsum("jib,ljb->lib", Rm, f)
        if np.any(accel_bias):
            f = f + accel_bias.T[None]
        out["acc_x"], out["acc_y"], out["acc_z"] = f[:, 0], f[:, 1], f[:, 2]
    if "height" in names:
        out["height"] = -S[:, 2]
    return out


# -- effects <-> card entries -------------------------------------------------------------------
def effects_from_specs(specs, *, sensors: dict | None = None) -> Effects:
    """:class:`Effects` from card entries ``[(name, parameters)]`` (vehicle card vocabulary)
    and the card's known ``sensors`` ``{output: {"quantization", "rate_hz", "cutoff_rad_s"}}``."""
    fx = Effects()
    sens: dict = {}
    for out, spec in (sensors or {}).items():
        d = {k: v for k, v in spec.items() if v is not None}
        if "cutoff_rad_s" in d:
            d["sensor_lag"] = d.pop("cutoff_rad_s")
        sens[out] = d
    for name, params in specs:
        p = dict(params)
        if name == "motor_efficiency":
            fx = fx.with_value("efficiency", int(p["motor"]) - 1, float(p["efficiency"]))
        elif name == "motor_lag":
            fx = fx.with_value("cutoff", int(p["motor"]) - 1, float(p["cutoff_rad_s"]))
        elif name == "thrust_drift":
            fx = replace(fx, thrust_drift=float(p["rate_per_s"]))
        elif name == "cg_offset":
            fx = replace(fx, cg=(float(p["x_m"]), float(p["y_m"])))
        elif name == "rotational_drag":
            i = ("roll", "pitch", "yaw").index(p["axis"])
            fx = fx.with_value("drag_lin", i, float(p["linear"]))
            fx = fx.with_value("drag_quad", i, float(p["quadratic"]))
        elif name == "imu_rotation":
            fx = replace(fx, imu_rotation=(float(p["roll_rad"]), float(p["pitch_rad"]),
                                           float(p["yaw_rad"])))
        elif name == "gyro_bias":
            fx = replace(fx, gyro_bias=(float(p["p"]), float(p["q"]), float(p["r"])),
                         fusion_s=(float(p.get("fusion_rp_s", 0.0)), float(p.get("fusion_yaw_s", 0.0))))
        elif name == "accel_bias":
            fx = replace(fx, accel_bias=(float(p["x"]), float(p["y"]), float(p["z"])),
                         accel_fusion=float(p.get("fusion_share", 0.0)))
        elif name == "input_delay":
            fx = fx.with_value("delay", AXES.index(p["axis"]), float(p["delay_s"]))
        elif name in ("viscous_damping", "coulomb_friction") and "axis" in p:
            i = ("roll", "pitch", "yaw").index(p["axis"])
            key, field_ = (("coefficient", "damping") if name == "viscous_damping"
                           else ("level", "friction"))
            fx = fx.with_value(field_, i, float(p[key]))
        elif "output" in p:
            key = "step" if name == "quantization" else "cutoff_rad_s"
            slot = "extra_lag" if name == "sensor_lag" else name  # after the stated lag
            sens.setdefault(p["output"], {})[slot] = float(p[key])
        elif "axis" in p:
            (key, v), = ((k, v) for k, v in p.items() if k != "axis")
            fx = fx.with_value("axis", (p["axis"], name), float(v))
        else:
            raise ValueError(f"effect {name!r} is not a vehicle-level entry")
    return replace(fx, sensors=sens)


def effects_of_card(card) -> Effects:
    """A vehicle card's effects and known sensors as :class:`Effects`."""
    return effects_from_specs([(e.name, e.parameters) for e in card.effects],
                              sensors={k: v.model_dump() for k, v in card.sensors.items()})


def apply_sensor(y: np.ndarray, t: np.ndarray, spec: dict, *, phase: float = 0.0,
                 quantize: bool = True) -> np.ndarray:
    """A sensor's own dynamics on a true output ``y`` (..., L) sampled at times ``t`` (L,):
    a latency ``delay_s``, first-order lags ``sensor_lag`` then ``extra_lag`` (each from the
    steady state of the first sample's ramp), a hold between updates at ``rate_hz`` (update
    instants ``phase + j / rate_hz``), then quantisation (``quantize``)."""
    from scipy import signal

    out = y
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    d = spec.get("delay_s")
    if d and out.shape[-1] > 1:  # late by d: interpolated, a ramp extrapolated before t0
        m = int(np.floor(d / h))
        f = d / h - m
        flat = out.reshape(-1, out.shape[-1])
        n = flat.shape[1]
        pad = flat[:, :1] + (flat[:, 1:2] - flat[:, :1]) * np.arange(-(m + 1), 0)[None, :]
        ext = np.concatenate([pad, flat], axis=1)  # ext[k + m + 1] = y[k]
        out = (ext[:, 1:n + 1] * (1.0 - f) + ext[:, :n] * f).reshape(out.shape)
    for w in (spec.get("sensor_lag"), spec.get("extra_lag")):
        if w is None or not np.isfinite(w) or out.shape[-1] < 2:
            continue
        # x' = w (y - x) with y linear between samples (exact for a first-order hold)
        a = float(np.exp(-w * h))
        c = 1.0 - (1.0 - a) / (w * h)
        d = 1.0 - a - c
        flat = out.reshape(-1, out.shape[-1])
        x0 = flat[:, 0] - (flat[:, 1] - flat[:, 0]) / (h * w)  # a lag trails a ramp by slope / w
        rest = signal.lfilter([c, d], [1.0, -a], flat[:, 1:], axis=-1,
                              zi=(d * flat[:, 0] + a * x0)[:, None])[0]
        out = np.concatenate([x0[:, None], rest], axis=1).reshape(out.shape)
    rate = spec.get("rate_hz")
    if rate:
        period = 1.0 / rate
        j = np.floor((t - phase) / period + 1e-9)
        tu = phase + j * period  # last update at or before each sample
        idx = np.clip((tu - t[0]) / h, 0.0, t.size - 1.0)
        lo = np.floor(idx).astype(int)
        hi = np.minimum(lo + 1, t.size - 1)
        frac = idx - lo
        out = out[..., lo] * (1.0 - frac) + out[..., hi] * frac
    q = spec.get("quantization")
    if quantize and q:
        out = np.round(out / q) * q
    return out
