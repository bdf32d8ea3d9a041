"""What a truth record is made of: the flight's specification and the answer a diagnosis should give.

    spec = FlightSpec(name="clean_steps_1", category="clean", seed=1, duration_s=60,
                      log_rate_hz=200, maneuver=Maneuver(style="steps"),
                      effects={"motor_efficiency": {"motor": 2, "efficiency": 0.85}})
    expect = Expect(kind="set", effects=spec.effects)

``effects`` maps an effect name to its parameters (the catalogue vocabulary of
``docs/vehicle_truth.md``, or one of :data:`OUT_OF_CATALOGUE`); a name that occurs more
than once (three quantised Euler outputs) maps to a list of parameter dicts.

Decisions
---------
* Axis commands are ordered (collective, roll, pitch, yaw) = (f_t, tau_x, tau_y, tau_z) as in
  eq. 10 and 11; rotational axes are (roll, pitch, yaw) = body (x, y, z).
* Single-axis input-side effects act on the *delayed* axis command before the mixing, in the order
  gain_error, input_bias, deadzone, backlash, actuator_lag, rate_limit, saturation (ours; for one
  effect the order does not matter, a delay commutes with all of them).
* ``coulomb_friction {axis, level}`` and ``viscous_damping {axis, coefficient}`` are stated per unit
  of that axis's inertia (rad/s² and 1/s), as the single-axis catalogue states them; they are a rig
  bearing's friction, so they belong on test-stand records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

#: command axes in the order of eq. 10 / 11
AXES = ("collective", "roll", "pitch", "yaw")
ROT_AXES = ("roll", "pitch", "yaw")
#: measurement columns (the quadrotor plant's port names)
OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height")
KINDS = ("flight", "stand_roll", "stand_pitch", "stand_yaw", "stand_altitude")

#: catalogue effects and their parameter keys (vehicle level, then single-axis with an axis key)
CATALOGUE: dict[str, tuple[str, ...]] = {
    "motor_efficiency": ("motor", "efficiency"),
    "cg_offset": ("x_m", "y_m"),
    "imu_rotation": ("roll_rad", "pitch_rad", "yaw_rad"),
    "gyro_bias": ("p", "q", "r"),
    "accel_bias": ("x", "y", "z"),
    "thrust_drift": ("rate_per_s",),
    "rotational_drag": ("axis", "linear", "quadratic"),
    "motor_lag": ("motor", "cutoff_rad_s"),
    "input_delay": ("axis", "delay_s"),
    "quantization": ("output", "step"),
    "sensor_lag": ("output", "cutoff_rad_s"),
    "actuator_lag": ("axis", "cutoff_rad_s"),
    "saturation": ("axis", "limit"),
    "rate_limit": ("axis", "rate_per_s"),
    "deadzone": ("axis", "width"),
    "input_bias": ("axis", "bias"),
    "gain_error": ("axis", "factor"),
    "viscous_damping": ("axis", "coefficient"),
    "coulomb_friction": ("axis", "level"),
    "backlash": ("axis", "width"),
}

#: physical effects deliberately NOT in the catalogue (ours), with their parameter keys
OUT_OF_CATALOGUE: dict[str, tuple[str, ...]] = {
    # motor's thrust axis tilted by tilt_rad towards the tangential (yaw) direction
    "bent_motor_mount": ("motor", "tilt_rad"),
    # thrust x 1/(1 - (R/4h)^2) near the ground (Cheeseman-Bennett), R = rotor_radius_m
    "ground_effect": ("rotor_radius_m",),
    # static thrust b_T M (1 - kappa (M - M_hover)): the blades twist off at high thrust
    "propeller_flex": ("kappa",),
    # IMU board on a compliant mount: a lightly damped rotation of the sensor about one axis
    "imu_board_mode": ("axis", "freq_hz", "damping", "gain"),
    # turbulence: filtered white force [N] and torque [N m] on the body, bandwidth in rad/s
    "wind_gusts": ("force_n", "torque_nm", "bandwidth_rad_s"),
    # rotor + prop inertia: gyroscopic torque -omega x h and the spin-up reaction about z
    "rotor_inertia": ("inertia_kg_m2",),
    # I_yy not equal to I_xx (a battery mounted along x), the paper assumed them equal
    "inertia_asymmetry": ("iyy_factor",),
}

IDENTIFYING_KEYS = ("motor", "axis", "output")


def effect_items(effects: dict[str, Any]) -> list[tuple[str, dict]]:
    """Flatten ``{name: params | [params, ...]}`` into ``[(name, params), ...]``."""
    out = []
    for name, params in effects.items():
        for p in params if isinstance(params, (list, tuple)) else [params]:
            out.append((name, dict(p)))
    return out


def check_effects(effects: dict[str, Any]) -> None:
    """Raise ValueError for an unknown effect, a missing/unknown key or a bad axis/output/motor."""
    for name, params in effect_items(effects):
        keys = CATALOGUE.get(name) or OUT_OF_CATALOGUE.get(name)
        if keys is None:
            raise ValueError(f"effect {name!r}: not in the catalogue nor the out-of-catalogue list")
        if set(params) != set(keys):
            raise ValueError(f"effect {name!r}: expected keys {sorted(keys)}, got {sorted(params)}")
        if "motor" in params and params["motor"] not in (1, 2, 3, 4):
            raise ValueError(f"effect {name!r}: motor must be 1..4, got {params['motor']!r}")
        if "output" in params and params["output"] not in OUTPUTS:
            raise ValueError(f"effect {name!r}: output must be one of {OUTPUTS}")
        if "axis" in params:
            allowed = ROT_AXES if name in ("rotational_drag", "viscous_damping", "coulomb_friction",
                                           "imu_board_mode") else AXES
            if name in ("saturation", "rate_limit", "deadzone", "backlash"):
                allowed = ROT_AXES   # their limits are symmetric about zero: torque commands only
            if params["axis"] not in allowed:
                raise ValueError(f"effect {name!r}: axis must be one of {allowed}, got {params['axis']!r}")


@dataclass(frozen=True)
class Maneuver:
    """The references the flight controller follows (or, open loop, the command it plays).

    style: ``steps`` | ``chirps`` | ``mixed`` | ``gentle`` (smoothed steps, little excitation above
    ~2 rad/s) | ``open_chirp`` (test stand only: the axis command itself is a tapered chirp).
    scale: amplitude factor (1: roll/pitch steps up to 0.12 rad, yaw 0.4 rad, height 0.4 m).
    base_height_m / low_height_m: hover height, and the lowest height an altitude segment visits.
    """

    style: str = "steps"
    scale: float = 1.0
    base_height_m: float = 1.0
    low_height_m: float | None = None
    axes: tuple[str, ...] = ("roll", "pitch", "yaw", "altitude")

    def describe(self) -> dict:
        return {"style": self.style, "scale": self.scale, "base_height_m": self.base_height_m,
                "low_height_m": self.low_height_m, "axes": list(self.axes)}


@dataclass(frozen=True)
class Sensors:
    """The truth's sensors (the device as it is; :class:`Nominal` says what the user knows).

    mode: BNO055 unit selection, ``deg`` (Euler 1/16 deg, gyro 1/16 dps) or ``rad`` (1/900).
    Noise standard deviations per sample: gyro 5.236e-3 rad/s (Sec. 3.2.1, the datasheet's
    output noise), accelerometer 0.71 m/s² (variance 0.505, Fig. 27), height 5.8 mm (variance
    3.385e-5, Fig. 26), fused Euler 3e-4 rad (ours).  Fusion output 100 Hz, held between updates,
    with a first-order fusion lag of 5 ms (ours).
    """

    mode: str = "deg"
    gyro_noise: float = 5.236e-3
    accel_noise: float = 0.71
    height_noise: float = 5.8e-3
    euler_noise: float = 3e-4
    fusion_rate_hz: float = 100.0
    fusion_lag_s: float = 0.005

    def steps(self) -> dict[str, float]:
        """The device's output resolution per column (BNO055 units, protocols notes)."""
        ang = math.radians(1 / 16) if self.mode == "deg" else 1 / 900
        return {"phi": ang, "theta": ang, "psi": ang, "p": ang, "q": ang, "r": ang,
                "acc_x": 0.01, "acc_y": 0.01, "acc_z": 0.01, "height": 0.001}


@dataclass(frozen=True)
class Nominal:
    """The card the user gives: the paper's vehicle, the delays and the sensor steps they know.

    unknown_steps: outputs whose quantisation the user does not state (they believe them exact).
    """

    vehicle: str = "fmus/quadrotor/params.yaml"
    delay_s: tuple[tuple[str, float], ...] = (("roll", 0.06), ("pitch", 0.06), ("yaw", 0.06),
                                              ("collective", 0.0))
    unknown_steps: tuple[str, ...] = ()


@dataclass(frozen=True)
class FlightSpec:
    """One truth record: what is flown, what is hidden in the vehicle, what is logged.

    kind: ``flight`` (6-DOF, closed loop) or a single-axis test stand (``stand_roll``,
    ``stand_pitch``, ``stand_yaw``, ``stand_altitude``: the other degrees of freedom locked).
    commands: ``axis`` logs f_t_cmd, tau_x_cmd, tau_y_cmd, tau_z_cmd; ``motor`` logs m1_cmd..m4_cmd
    (eq. 10 of the axis commands, before the per-axis delay and the [0, 1] clamp).
    outputs: the measurement columns logged (default: all ten; a stand logs its axis only).
    """

    name: str
    category: str
    seed: int
    duration_s: float = 60.0
    log_rate_hz: float = 200.0
    kind: str = "flight"
    maneuver: Maneuver = field(default_factory=Maneuver)
    effects: dict = field(default_factory=dict)
    sensors: Sensors = field(default_factory=Sensors)
    nominal: Nominal = field(default_factory=Nominal)
    commands: str = "axis"
    outputs: tuple[str, ...] | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.commands not in ("axis", "motor"):
            raise ValueError(f"{self.name}: commands must be 'axis' or 'motor'")
        n = 2000.0 / self.log_rate_hz
        if abs(n - round(n)) > 1e-9 or not 100 <= self.log_rate_hz <= 500:
            raise ValueError(f"{self.name}: log_rate_hz must be 100..500 and divide 2000 Hz")
        check_effects(self.effects)

    def logged_outputs(self) -> tuple[str, ...]:
        if self.outputs is not None:
            return tuple(self.outputs)
        return {"flight": OUTPUTS, "stand_roll": ("phi", "p"), "stand_pitch": ("theta", "q"),
                "stand_yaw": ("psi", "r"), "stand_altitude": ("height", "acc_z")}[self.kind]


@dataclass(frozen=True)
class Expect:
    """The answer a diagnosis should give on a record.

    kind: ``clean`` (no_missing_physics), ``set`` (mismatch with exactly ``effects``), ``tie`` (the
    record cannot separate ``effects`` from each set in ``alternatives``: ``indistinguishable``
    with the truth among the tied sets is right, the truth alone is right too), ``ooc`` (the
    physics is not in the catalogue: ``unexplained`` is right, and so is naming only effects in
    ``alternatives``, the acceptable nearest physical entries; an empty tuple means only
    ``unexplained`` is right).  Alternatives list effect names with their identifying keys
    (motor/axis/output) where those matter, parameters being free.
    """

    kind: str
    effects: dict = field(default_factory=dict)
    alternatives: tuple = ()
    note: str = ""
