"""Fly a :class:`FlightSpec`: the closed loop of our controller, the truth vehicle and its sensors.

    rec = simulate(spec)           # Record: .columns {name: np.ndarray}, .meta (JSON-able dict)

The vehicle is the paper's (``fmus/quadrotor/params.yaml``, read with ``bench.vehicle``) plus the
spec's effects; it is integrated by the compiled RK4 kernel (``kernel.c``) at h = 0.5 ms.  At
each log tick t_k = k / rate the sensors are read, the controller computes the four axis
commands from them, and the commands are held (zero-order) from t_k, each axis through its own
delay (60 ms roll/pitch/yaw, 0 collective unless an effect changes it).

Sensors (BNO055-like): the fused Euler output is latched at 100 Hz (a seeded phase in 0.5 ms steps)
after a 5 ms fusion lag and held between updates; gyro, accelerometer and height are read at the
tick.  White noise is added, then each value is rounded to its output step (the device's, or a
``quantization`` effect's).  The fused yaw is reported in (-pi, pi].

Decisions
---------
* A sensor bias reaches the fused Euler output the way a complementary filter would pass it (ours):
  the attitude error e obeys e' = b_gyro - w_c (e - e_acc), with e_acc = (-b_ay/g, b_ax/g, 0) the
  tilt an accelerometer bias implies and w_c = 1 rad/s (roll, pitch) / 0.1 rad/s (yaw, magnetometer);
  so a gyro bias gives a steady offset b/w_c, and an accel bias a tilt.  Errors of the fusion
  during manoeuvres are not modelled: without sensor biases the fused output is the IMU frame's
  true attitude (lagged, held, noisy, quantised).
* The inertia about the shifted centre of mass is kept at its nominal value (a parallel-axis
  change of m d² is 0.5 % for 8 mm); the IMU and the height sensor sit at the geometric centre,
  so the accelerometer also feels the lever-arm terms w' x r + w x (w x r) of r = -r_cg.
* A closed-loop record starts after 5 s of unlogged hover at ``base_height_m`` (from each motor at
  its own steady thrust, the integrators at zero): the controller has trimmed the vehicle, as a
  pilot would before a test, and a bias does not begin with a half-radian swing.  A thrust drift
  counts its time from the record's start (gain 1 there, 1 - 5 rate during the settle).
* The delayed commands are read at each RK4 step's midpoint: a delay is resolved to 0.25 ms.
* Not modelled (the paper's model has none): translational aerodynamic drag, a position loop (the
  vehicle drifts horizontally; nothing logged measures position), ground contact.  Wind gusts act
  as a coloured-noise force and torque in body axes.
"""

from __future__ import annotations

import math

import numpy as np

from bench.vehicle import load_vehicle

from .controller import FlightController
from .kernel import OUTPUTS as K_OUTPUTS
from .kernel import P_INDEX, X_INDEX, Kernel
from .record import Record
from .references import open_loop_command, references
from .spec import AXES, CATALOGUE, ROT_AXES, FlightSpec, effect_items

H = 0.0005                 # RK4 step [s]
FUSION_WC_RP = 1.0         # rad/s, roll/pitch correction of the fusion by gravity (ours)
FUSION_WC_YAW = 0.1        # rad/s, yaw correction by the magnetometer (ours)
SETTLE_S = 5.0             # s of unlogged closed-loop hover before a record starts (ours)
FUSION_PHASE_STEPS = 20    # fusion phase drawn in [0, 20) steps of 0.5 ms (one 100 Hz period)
_FREE = {"flight": (1, 1, 1, 1, 1, 1), "stand_roll": (0, 0, 0, 1, 0, 0),
         "stand_pitch": (0, 0, 0, 0, 1, 0), "stand_yaw": (0, 0, 0, 0, 0, 1),
         "stand_altitude": (0, 0, 1, 0, 0, 0)}
_STAND_LOOP = {"stand_roll": "roll", "stand_pitch": "pitch", "stand_yaw": "yaw",
               "stand_altitude": "altitude"}
#: single-axis effects -> the kernel's per-axis parameter (value: the effect's second key)
_AXIS_PARAM = {"actuator_lag": "ILAG", "saturation": "ISAT", "rate_limit": "IRATE", "deadzone": "IDEAD",
               "input_bias": "IBIAS", "gain_error": "IGAIN", "backlash": "IBACK",
               "viscous_damping": "VISC", "coulomb_friction": "COUL"}
_PER_INERTIA = ("viscous_damping", "coulomb_friction")   # indexed by rotational axis
_AXIS_CMD = {"collective": "f_t_cmd", "roll": "tau_x_cmd", "pitch": "tau_y_cmd", "yaw": "tau_z_cmd"}


def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body <- rotated frame (the paper's R for Euler angles)."""
    cf, sf, ct, st, cp, sp = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf],
                     [sp * ct, cp * cf + sp * st * sf, -cp * sf + sp * st * cf],
                     [-st, ct * sf, ct * cf]])


def mix(f, tx, ty, tz):
    """Eq. 10: the four motor commands of the axis commands (not clamped)."""
    return f - tx - tz, f - ty + tz, f + tx - tz, f + ty + tz


def vehicle_params(spec: FlightSpec, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """The kernel's parameter vector for ``spec`` and the sensor steps per output."""
    v = load_vehicle()
    P = Kernel.params()

    def put(name, value, i=0):
        P[P_INDEX[name] + i] = value

    rate = spec.log_rate_hz
    put("H", H)
    put("TC", 1.0 / rate)
    put("MASS", v.mass_kg)
    put("G", v.gravity_m_s2)
    put("IXX", v.ixx_kg_m2)
    put("IYY", v.iyy_kg_m2)
    put("IZZ", v.izz_kg_m2)
    put("ARM", v.arm_length_m)
    put("BT", v.thrust_gain_n)
    put("BD", v.drag_gain_nm)
    put("KT", v.thrust_coeff)
    hover = v.hover_command
    delays = {"roll": v.delay_s.roll, "pitch": v.delay_s.pitch, "yaw": v.delay_s.yaw,
              "collective": v.delay_s.altitude}
    for i in range(4):
        put("WM", v.motor_cutoff_rad_s, i)
        put("EFF", 1.0, i)
        put("IGAIN", 1.0, i)
    for i, u in enumerate((hover, 0.0, 0.0, 0.0)):
        put("U0", u, i)
    mount = np.eye(3)
    sensors = spec.sensors
    steps = sensors.steps()
    put("FWC_RP", FUSION_WC_RP)
    put("FWC_Y", FUSION_WC_YAW)
    put("FLAG", 1.0 / sensors.fusion_lag_s if sensors.fusion_lag_s > 0 else 0.0)
    for i, f in enumerate(_FREE[spec.kind]):
        put("FREE", float(f), i)
    put("FUS_N", round(2000.0 / sensors.fusion_rate_hz))
    put("FUS_PH", float(rng.integers(0, FUSION_PHASE_STEPS)))
    put("TILT_MOTOR", -1.0)
    put("MODE_AXIS", -1.0)
    put("FLEX_MH", hover)
    for name, p in effect_items(spec.effects):
        ax = AXES.index(p["axis"]) if "axis" in p and p["axis"] in AXES else None
        rot = ROT_AXES.index(p["axis"]) if "axis" in p and p["axis"] in ROT_AXES else None
        if name in _AXIS_PARAM:   # single-axis effects: one value on one axis
            put(_AXIS_PARAM[name], p[CATALOGUE[name][1]], rot if name in _PER_INERTIA else ax)
        elif name == "motor_efficiency":
            put("EFF", p["efficiency"], p["motor"] - 1)
        elif name == "cg_offset":
            put("CGX", p["x_m"])
            put("CGY", p["y_m"])
        elif name == "imu_rotation":
            mount = rot_zyx(p["roll_rad"], p["pitch_rad"], p["yaw_rad"])
            put("MOUNT_ON", 1.0)
        elif name == "gyro_bias":
            for i, k in enumerate("pqr"):
                put("GBIAS", p[k], i)
        elif name == "accel_bias":
            for i, k in enumerate("xyz"):
                put("ABIAS", p[k], i)
        elif name == "thrust_drift":
            put("DRIFT", p["rate_per_s"])
            put("DRIFT_T0", 0.0 if spec.maneuver.style == "open_chirp" else SETTLE_S)
        elif name == "rotational_drag":
            put("DLIN", p["linear"], rot)
            put("DQUAD", p["quadratic"], rot)
        elif name == "motor_lag":
            put("WM", p["cutoff_rad_s"], p["motor"] - 1)
        elif name == "input_delay":
            delays[p["axis"]] = p["delay_s"]
        elif name == "quantization":
            steps[p["output"]] = p["step"]
        elif name == "sensor_lag":
            put("LAG", p["cutoff_rad_s"], K_OUTPUTS.index(p["output"]))
        elif name == "bent_motor_mount":
            put("TILT_MOTOR", float(p["motor"] - 1))
            put("TILT", p["tilt_rad"])
        elif name == "ground_effect":
            put("GE_R", p["rotor_radius_m"])
        elif name == "propeller_flex":
            put("FLEX", p["kappa"])
        elif name == "imu_board_mode":
            put("MODE_AXIS", float(rot))
            put("MODE_WN", 2 * math.pi * p["freq_hz"])
            put("MODE_ZETA", p["damping"])
            put("MODE_GAIN", p["gain"])
        elif name == "rotor_inertia":
            put("JR", p["inertia_kg_m2"])
        elif name == "inertia_asymmetry":
            put("IYY", v.iyy_kg_m2 * p["iyy_factor"])
        # wind_gusts: an external wrench series, made in _wind()
    for i, ax in enumerate(AXES):
        put("DELAY", delays[ax], i)
    P[P_INDEX["MOUNT"]:P_INDEX["MOUNT"] + 9] = mount.ravel()
    return P, steps


def _wind(spec: FlightSpec, n: int) -> np.ndarray | None:
    gust = dict(effect_items(spec.effects)).get("wind_gusts")
    if gust is None:
        return None
    rng = np.random.default_rng([spec.seed, 3])
    a = math.exp(-gust["bandwidth_rad_s"] / spec.log_rate_hz)
    w = rng.standard_normal((n + 1, 6))
    y = np.empty_like(w)
    acc = np.zeros(6)
    for k in range(n + 1):    # first-order coloured noise, unit stationary variance
        acc = a * acc + math.sqrt(1 - a * a) * w[k]
        y[k] = acc
    y[:, :3] *= gust["force_n"]
    y[:, 3:] *= gust["torque_nm"]
    return np.ascontiguousarray(y)


def _initial_state(spec: FlightSpec, P: np.ndarray, hover: float) -> np.ndarray:
    x = Kernel.state()
    h0 = spec.maneuver.base_height_m if spec.kind in ("flight", "stand_altitude") else 0.0
    x[X_INDEX["Z"]] = -h0
    u0 = P[P_INDEX["U0"]:P_INDEX["U0"] + 4] * P[P_INDEX["IGAIN"]:P_INDEX["IGAIN"] + 4] \
        + P[P_INDEX["IBIAS"]:P_INDEX["IBIAS"] + 4]
    m0 = np.clip(mix(*u0), 0.0, 1.0)
    for i in range(4):
        x[X_INDEX["T"] + i] = P[P_INDEX["EFF"] + i] * P[P_INDEX["BT"]] * m0[i]
        x[X_INDEX["MC"] + i] = m0[i]
        x[X_INDEX["BACK"] + i] = u0[i]
        x[X_INDEX["ALAG"] + i] = u0[i]
        x[X_INDEX["RATE"] + i] = u0[i]
    if P[P_INDEX["COUL"]:P_INDEX["COUL"] + 3].any():
        x[X_INDEX["STUCK"]:X_INDEX["STUCK"] + 3] = 1.0
    # sensor lag states start at the outputs' steady values
    g = P[P_INDEX["G"]]
    M = P[P_INDEX["MOUNT"]:P_INDEX["MOUNT"] + 9].reshape(3, 3)
    gyro = P[P_INDEX["GBIAS"]:P_INDEX["GBIAS"] + 3]
    acc = M.T @ np.array([0.0, 0.0, -g]) + P[P_INDEX["ABIAS"]:P_INDEX["ABIAS"] + 3]
    ini = np.concatenate([np.zeros(3), gyro, acc, [h0]])
    if P[P_INDEX["MOUNT_ON"]]:
        Ri = M   # body level: the IMU frame's attitude is the mount itself
        ini[0:3] = (math.atan2(Ri[2, 1], Ri[2, 2]), -math.asin(Ri[2, 0]), math.atan2(Ri[1, 0], Ri[0, 0]))
    x[X_INDEX["FLAG"]:X_INDEX["FLAG"] + 3] = ini[0:3]
    x[X_INDEX["LAG"]:X_INDEX["LAG"] + 10] = ini
    return x


def open_loop(spec: FlightSpec, commands: np.ndarray, state: dict | None = None) -> dict:
    """Drive the truth vehicle with given axis commands, no controller, no sensor noise.

    commands: (n, 4) axis commands (f_t, tau_x, tau_y, tau_z), one row per log tick, held.
    state: initial state overrides by kernel state name (``{"P": 0.1, "PHI": 0.3}``).
    Returns ``{"time", "state": (n + 1, NX) at the ticks, "sensors": (n + 1, 10)}`` (continuous
    sensor outputs before noise, sampling and quantisation).  For physics checks.
    """
    kern = Kernel.shared()
    P, _ = vehicle_params(spec, np.random.default_rng([spec.seed, 2]))
    P[P_INDEX["DRIFT_T0"]] = 0.0     # no settle here: a drift counts from t = 0
    x = _initial_state(spec, P, P[P_INDEX["U0"]])
    for k, v in (state or {}).items():
        x[X_INDEX[k]] = v
    u = np.ascontiguousarray(commands, dtype=float)
    n = len(u)
    nsub = int(round(2000.0 / spec.log_rate_hz))
    wind = _wind(spec, n)
    latch, out = np.zeros(5), np.zeros(10)
    ptr = Kernel.ptr
    pP, px, pu, pl, po = ptr(P), ptr(x), ptr(u), ptr(latch), ptr(out)
    pw = ptr(wind) if wind is not None else None
    states, sensors = [x.copy()], []
    kern.advance_ptr(pP, px, 0, 0, pu, 0, pw, pl, po)
    sensors.append(out.copy())
    step = 0
    for k in range(n):
        step = kern.advance_ptr(pP, px, step, nsub, pu, k, pw, pl, po)
        states.append(x.copy())
        sensors.append(out.copy())
    return {"time": np.arange(n + 1) / spec.log_rate_hz, "state": np.array(states),
            "sensors": np.array(sensors)}


def simulate(spec: FlightSpec) -> Record:
    """Fly ``spec`` and return its record (deterministic for ``spec.seed``)."""
    kern = Kernel.shared()
    rng_noise = np.random.default_rng([spec.seed, 2])
    P, steps = vehicle_params(spec, rng_noise)
    hover = P[P_INDEX["U0"]]
    rate = spec.log_rate_hz
    n = int(round(spec.duration_s * rate))
    nsub = int(round(2000.0 / rate))
    dt = 1.0 / rate
    t = np.arange(n) * dt
    refs = references(spec, t)
    open_loop = spec.maneuver.style == "open_chirp"
    olc = open_loop_command(spec, t) if open_loop else None
    loops = ("roll", "pitch", "yaw", "altitude") if spec.kind == "flight" else (_STAND_LOOP[spec.kind],)
    ctl = FlightController(dt, hover, loops)
    stand_ax = {"stand_roll": 1, "stand_pitch": 2, "stand_yaw": 3, "stand_altitude": 0}.get(spec.kind)

    # closed loop: an unlogged settle in hover first, so the integrators have trimmed the vehicle
    # (and the fusion its bias error) when the record starts, as after a take-off
    n_pre = 0 if open_loop else int(round(SETTLE_S * rate))
    N = n_pre + n
    x = _initial_state(spec, P, hover)
    wind = _wind(spec, N)
    u_hist = np.zeros((N + 1, 4))
    latch = np.zeros(5)
    latch[2:5] = x[X_INDEX["FLAG"]:X_INDEX["FLAG"] + 3]
    out = np.zeros(10)
    sens = spec.sensors
    n_fusion = int(N / rate * sens.fusion_rate_hz) + 8
    eul_noise = (sens.euler_noise * rng_noise.standard_normal((n_fusion, 3))).tolist()
    gyro_noise = (sens.gyro_noise * rng_noise.standard_normal((N, 3))).tolist()
    acc_noise = (sens.accel_noise * rng_noise.standard_normal((N, 3))).tolist()
    h_noise = (sens.height_noise * rng_noise.standard_normal(N)).tolist()
    q = [steps[o] for o in K_OUTPUTS]
    ptr = Kernel.ptr
    pP, px, pu, pl, po = ptr(P), ptr(x), ptr(u_hist), ptr(latch), ptr(out)
    pw = ptr(wind) if wind is not None else None
    kern.advance_ptr(pP, px, 0, 0, pu, 0, pw, pl, po)   # the sensors at t = 0
    h0 = [float(refs["ref_height"][0])] * n_pre
    rphi, rth, rpsi = ([0.0] * n_pre + refs[k].tolist() for k in ("ref_phi", "ref_theta", "ref_psi"))
    rh = h0 + refs["ref_height"].tolist()
    ol = olc.tolist() if open_loop else None
    rows = []
    floor = math.floor
    two_pi = 2 * math.pi
    step = 0
    for k in range(N):
        c = int(latch[0])
        en = eul_noise[c]
        meas = []
        for j in range(3):
            s = q[j]
            val = latch[2 + j] + en[j]
            if j == 2:
                val = (val + math.pi) % two_pi - math.pi
            meas.append(s * floor(val / s + 0.5))
        gn, an = gyro_noise[k], acc_noise[k]
        for j in range(3):
            s = q[3 + j]
            meas.append(s * floor((out[3 + j] + gn[j]) / s + 0.5))
        for j in range(3):
            s = q[6 + j]
            meas.append(s * floor((out[6 + j] + an[j]) / s + 0.5))
        s = q[9]
        meas.append(s * floor((out[9] + h_noise[k]) / s + 0.5))
        if open_loop:
            u = [hover, 0.0, 0.0, 0.0]
            u[stand_ax] += ol[k]
        else:
            u = ctl.step(meas[0], meas[1], meas[2], meas[3], meas[4], meas[5], meas[9],
                         rphi[k], rth[k], rpsi[k], rh[k])
        u_hist[k] = u
        if k >= n_pre:
            rows.append((*u, *meas))
        step = kern.advance_ptr(pP, px, step, nsub, pu, k, pw, pl, po)
    data = np.array(rows)
    return _record(spec, t, data, refs, steps)


def _record(spec: FlightSpec, t, data, refs, steps) -> Record:
    cols = {"time": t}
    u = data[:, :4]
    if spec.commands == "axis":
        names = ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")
        keep = names if spec.kind == "flight" else \
            ("f_t_cmd",) + ((_AXIS_CMD[_STAND_LOOP[spec.kind]],) if spec.kind != "stand_altitude" else ())
        for i, nm in enumerate(names):
            if nm in keep:
                cols[nm] = u[:, i]
    else:
        for i, m in enumerate(mix(u[:, 0], u[:, 1], u[:, 2], u[:, 3])):
            cols[f"m{i + 1}_cmd"] = m
    logged = spec.logged_outputs()
    for j, o in enumerate(K_OUTPUTS):
        if o in logged:
            cols[o] = data[:, 4 + j]
    ref_of = {"phi": "ref_phi", "theta": "ref_theta", "psi": "ref_psi", "height": "ref_height"}
    if spec.maneuver.style != "open_chirp":
        for o, r in ref_of.items():
            if o in logged:
                cols[r] = refs[r]
    return Record(name=spec.name, columns=cols, meta=_meta(spec, steps))


def _meta(spec: FlightSpec, steps: dict) -> dict:
    """The sidecar: what a user knows about this record (never the hidden effects)."""
    nom = spec.nominal
    sens = spec.sensors
    known = {o: s for o, s in spec.sensors.steps().items()
             if o not in nom.unknown_steps and o in spec.logged_outputs()}
    return {
        "name": spec.name,
        "kind": spec.kind,
        "log_rate_hz": spec.log_rate_hz,
        "control_rate_hz": spec.log_rate_hz,
        "controller": "bench vehicle truth's cascaded PID (ours), at the log rate: the log holds "
                      "every command it issued",
        "commands": {
            "axis": "f_t_cmd (absolute collective), tau_x_cmd, tau_y_cmd, tau_z_cmd as issued, "
                    "before the per-axis delay",
            "motor": "m1_cmd..m4_cmd = eq. 10 of the issued axis commands, before the per-axis "
                     "delay and the [0, 1] clamp",
        }[spec.commands],
        "stand": None if spec.kind == "flight" else
        f"single-axis test stand ({spec.kind[6:]}): the other degrees of freedom are locked "
        "(Fig. 31 of the paper); other axis commands are zero, the collective is the hover command",
        "maneuver": spec.maneuver.describe(),
        "duration_s": spec.duration_s,
        "nominal": {
            "vehicle": nom.vehicle,
            "delay_s": dict(nom.delay_s),
            "sensors": {
                "imu": "BNO055", "mode": sens.mode,
                "euler": {"rate_hz": sens.fusion_rate_hz, "held": True,
                          "fusion_lag_s": sens.fusion_lag_s},
                "quantization": known,
            },
        },
    }
