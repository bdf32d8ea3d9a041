"""The concealed set of whole-vehicle truth records, and its development twins.

    from benchmarks.vehicletruth import CONCEALED, dev_twins
    for spec, expect in CONCEALED: ...          # score a diagnosis (benchmarks/diagnose.py)
    for spec, expect in dev_twins(1): ...       # develop and tune on these, never on CONCEALED

FROZEN 2026-12-18 08:31 UTC, before any diagnosis ran on it (101 records; seeds 15000-15100).
Never edit it: ``tests/vehicletruth/test_frozen.py`` checks every record against its fingerprint
taken at the freeze, so a simulator change that moves a record fails there.

Categories (``spec.category``): ``clean`` 22 multi-axis flights; ``vehicle`` 34, every
vehicle-level effect on a full flight at several magnitudes; ``axis`` 15, single-axis input-side
effects on a flight axis; ``two_effects`` 8; ``tie`` 3, records that by construction cannot
separate the truth from ``expect.alternatives``; ``ooc`` 7, physics not in the catalogue;
``stand`` 12 test-stand records (5 clean).

Record names are opaque (``vt000``...); the category and a readable label are in the entries
(``spec.category``, ``expect.note``), never in the record or its sidecar.  Seeds are 15000 + index;
twin k uses seed + k * 100000 and the name prefix ``dev<k>_``.

How to add a set: never edit a frozen entry or its seed.  Append a new tuple (``CONCEALED_2 =
...``) with fresh seeds, freeze it by writing its UTC time here before any diagnosis runs on it,
add its fingerprints beside ``tests/vehicletruth/concealed_fingerprint.json``, and score it
separately.
"""

from __future__ import annotations

import math
from dataclasses import replace

from .spec import Expect, FlightSpec, Maneuver, Nominal, Sensors

DEG = math.pi / 180
STEP_DEG = math.radians(1 / 16)      # BNO055 Euler step in degree mode
_EULER = ("phi", "theta", "psi")
_entries: list[tuple[FlightSpec, Expect]] = []


def _add(category, expect_kind, *, effects=None, alternatives=(), note="",
         expect_effects=None, **kw):
    i = len(_entries)
    kw.setdefault("maneuver", Maneuver(style="mixed"))
    spec = FlightSpec(name=f"vt{i:03d}", category=category, seed=15000 + i,
                      effects=effects or {}, **kw)
    exp = Expect(kind=expect_kind, effects=expect_effects if expect_effects is not None else (effects or {}),
                 alternatives=tuple(alternatives), note=note)
    _entries.append((spec, exp))


# --- clean multi-axis flights (22): styles, rates, sensor modes, command columns, durations ------
_styles = ("steps", "chirps", "mixed", "steps", "mixed", "chirps", "gentle", "mixed")
_rates = (200, 100, 250, 400, 500, 200, 100, 200, 250, 500, 200)
for j in range(22):
    style = _styles[j % len(_styles)]
    rate = _rates[j % len(_rates)]
    mode = "rad" if j % 3 == 1 else "deg"
    cmds = "motor" if j % 4 == 3 else "axis"
    dur = (40, 60, 75, 90, 50, 60)[j % 6]
    scale = (1.0, 0.7, 1.3, 1.0, 0.85, 1.15)[j % 6]
    _add("clean", "clean", duration_s=dur, log_rate_hz=rate, commands=cmds,
         maneuver=Maneuver(style=style, scale=scale), sensors=Sensors(mode=mode),
         note=f"clean {style} x{scale} {rate} Hz {mode} {cmds} commands {dur} s")

# --- every vehicle-level effect on a full flight, several magnitudes ------------------------------
_V = [
    ({"motor_efficiency": {"motor": 1, "efficiency": 0.85}}, "weak motor 1 (85 %)"),
    ({"motor_efficiency": {"motor": 2, "efficiency": 0.92}}, "weak motor 2 (92 %)"),
    ({"motor_efficiency": {"motor": 3, "efficiency": 0.8}}, "weak motor 3 (80 %), gentler manoeuvres",
     {"maneuver": Maneuver(style="chirps", scale=0.8)}),
    ({"motor_efficiency": {"motor": 4, "efficiency": 0.88}}, "weak motor 4 (88 %)"),
    ({"cg_offset": {"x_m": 0.0, "y_m": 0.008}}, "CG 8 mm right"),
    ({"cg_offset": {"x_m": 0.012, "y_m": 0.0}}, "CG 12 mm forward"),
    ({"cg_offset": {"x_m": 0.006, "y_m": -0.006}}, "CG 6 mm forward, 6 mm left"),
    ({"imu_rotation": {"roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": 3 * DEG}}, "IMU yawed 3 deg"),
    ({"imu_rotation": {"roll_rad": 2 * DEG, "pitch_rad": 0.0, "yaw_rad": 0.0}}, "IMU rolled 2 deg"),
    ({"imu_rotation": {"roll_rad": 1 * DEG, "pitch_rad": -1.5 * DEG, "yaw_rad": 2 * DEG}},
     "IMU rotated (1, -1.5, 2) deg"),
    ({"gyro_bias": {"p": 0.01, "q": 0.0, "r": 0.0}}, "gyro bias p 0.01 rad/s"),
    ({"gyro_bias": {"p": 0.0, "q": -0.008, "r": 0.005}}, "gyro bias q -0.008, r 0.005"),
    ({"gyro_bias": {"p": 0.0, "q": 0.0, "r": 0.015}}, "gyro bias r 0.015 rad/s"),
    ({"accel_bias": {"x": 0.15, "y": 0.0, "z": 0.0}}, "accel bias x 0.15 m/s2"),
    ({"accel_bias": {"x": 0.0, "y": -0.2, "z": 0.3}}, "accel bias y -0.2, z 0.3"),
    ({"thrust_drift": {"rate_per_s": -0.1 / 90}}, "battery sag -10 % over 90 s", {"duration_s": 90}),
    ({"thrust_drift": {"rate_per_s": -0.05 / 60}}, "battery sag -5 % over 60 s", {"duration_s": 60}),
    ({"thrust_drift": {"rate_per_s": -0.0015}}, "battery sag -0.15 %/s over 60 s", {"duration_s": 60}),
    ({"rotational_drag": {"axis": "roll", "linear": 0.01, "quadratic": 0.0}}, "roll drag linear 0.01"),
    ({"rotational_drag": {"axis": "yaw", "linear": 0.0, "quadratic": 0.05}}, "yaw drag quadratic 0.05"),
    ({"rotational_drag": {"axis": "pitch", "linear": 0.005, "quadratic": 0.02}},
     "pitch drag linear 0.005 + quadratic 0.02"),
    ({"rotational_drag": {"axis": "yaw", "linear": 0.02, "quadratic": 0.03}}, "yaw drag 0.02 + 0.03"),
    ({"motor_lag": {"motor": 2, "cutoff_rad_s": 8.0}}, "motor 2 slow (8 rad/s)"),
    ({"motor_lag": {"motor": 3, "cutoff_rad_s": 10.0}}, "motor 3 slow (10 rad/s)"),
    ({"motor_lag": {"motor": 1, "cutoff_rad_s": 11.0}}, "motor 1 slow (11 rad/s)"),
    ({"input_delay": {"axis": "roll", "delay_s": 0.09}}, "roll delay 90 ms"),
    ({"input_delay": {"axis": "yaw", "delay_s": 0.1}}, "yaw delay 100 ms"),
    ({"input_delay": {"axis": "pitch", "delay_s": 0.04}}, "pitch delay 40 ms"),
    ({"input_delay": {"axis": "collective", "delay_s": 0.05}}, "collective delay 50 ms"),
    ({"quantization": [{"output": o, "step": STEP_DEG} for o in _EULER]},
     "BNO055 1/16 deg Euler steps the card does not state", {"nominal": Nominal(unknown_steps=_EULER)}),
    ({"quantization": {"output": "height", "step": 0.01}}, "height sensor in 1 cm steps (card: 1 mm)"),
    ({"sensor_lag": {"output": "phi", "cutoff_rad_s": 20.0}}, "roll angle output lag 20 rad/s"),
    ({"sensor_lag": {"output": "height", "cutoff_rad_s": 5.0}}, "height sensor lag 5 rad/s"),
    ({"sensor_lag": {"output": "r", "cutoff_rad_s": 15.0}}, "yaw gyro lag 15 rad/s"),
]
for j, item in enumerate(_V):
    eff, note = item[0], item[1]
    extra = dict(item[2]) if len(item) > 2 else {}
    extra.setdefault("log_rate_hz", (200, 250, 100, 500, 200)[j % 5])
    extra.setdefault("duration_s", 60)
    extra.setdefault("commands", "motor" if j % 5 == 2 else "axis")
    extra.setdefault("maneuver", Maneuver(style=("mixed", "steps", "chirps")[j % 3]))
    _add("vehicle", "set", effects=eff, note=note, **extra)

# --- single-axis input-side effects on a flight axis ---------------------------------------------
_A = [
    ({"saturation": {"axis": "roll", "limit": 0.008}}, "roll torque command saturates at 0.008"),
    ({"saturation": {"axis": "yaw", "limit": 0.12}}, "yaw torque command saturates at 0.12"),
    ({"rate_limit": {"axis": "roll", "rate_per_s": 0.1}}, "roll command rate limit 0.1/s"),
    ({"rate_limit": {"axis": "yaw", "rate_per_s": 0.8}}, "yaw command rate limit 0.8/s"),
    ({"deadzone": {"axis": "pitch", "width": 0.002}}, "pitch deadzone 0.002"),
    ({"deadzone": {"axis": "yaw", "width": 0.01}}, "yaw deadzone 0.01"),
    ({"input_bias": {"axis": "roll", "bias": 0.003}}, "roll command bias 0.003"),
    ({"input_bias": {"axis": "yaw", "bias": -0.01}}, "yaw command bias -0.01"),
    ({"input_bias": {"axis": "collective", "bias": 0.02}}, "collective bias 0.02"),
    ({"gain_error": {"axis": "pitch", "factor": 0.8}}, "pitch gain 0.8"),
    ({"gain_error": {"axis": "yaw", "factor": 1.2}}, "yaw gain 1.2"),
    ({"gain_error": {"axis": "collective", "factor": 0.9}}, "collective gain 0.9"),
    ({"backlash": {"axis": "roll", "width": 0.002}}, "roll backlash 0.002"),
    ({"backlash": {"axis": "yaw", "width": 0.02}}, "yaw backlash 0.02"),
    ({"actuator_lag": {"axis": "roll", "cutoff_rad_s": 10.0}}, "roll actuator lag 10 rad/s"),
]
for j, (eff, note) in enumerate(_A):
    _add("axis", "set", effects=eff, note=note, duration_s=60, log_rate_hz=(200, 100, 250)[j % 3],
         maneuver=Maneuver(style=("mixed", "steps", "chirps")[j % 3]))

# --- two-effect combinations ----------------------------------------------------------------------
_C = [
    ({"motor_efficiency": {"motor": 2, "efficiency": 0.85},
      "input_delay": {"axis": "roll", "delay_s": 0.09}}, "weak motor 2 + roll delay 90 ms"),
    ({"cg_offset": {"x_m": 0.0, "y_m": 0.008},
      "imu_rotation": {"roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": 3 * DEG}}, "CG 8 mm + IMU yawed 3 deg"),
    ({"thrust_drift": {"rate_per_s": -0.1 / 90},
      "rotational_drag": {"axis": "yaw", "linear": 0.0, "quadratic": 0.05}}, "battery sag + yaw drag"),
    ({"gyro_bias": {"p": 0.0, "q": 0.0, "r": 0.01},
      "motor_lag": {"motor": 1, "cutoff_rad_s": 9.0}}, "gyro bias r + slow motor 1"),
    ({"quantization": [{"output": o, "step": STEP_DEG} for o in _EULER],
      "motor_efficiency": {"motor": 3, "efficiency": 0.85}}, "unstated 1/16 deg steps + weak motor 3"),
    ({"accel_bias": {"x": 0.2, "y": 0.0, "z": 0.0},
      "saturation": {"axis": "yaw", "limit": 0.12}}, "accel bias x + yaw saturation"),
    ({"sensor_lag": {"output": "height", "cutoff_rad_s": 5.0},
      "gain_error": {"axis": "pitch", "factor": 0.85}}, "height lag + pitch gain 0.85"),
    ({"input_delay": {"axis": "yaw", "delay_s": 0.1},
      "cg_offset": {"x_m": 0.01, "y_m": 0.0}}, "yaw delay 100 ms + CG 10 mm forward"),
]
for j, (eff, note) in enumerate(_C):
    kw = {"duration_s": 90 if "thrust_drift" in eff else 60, "log_rate_hz": (200, 250)[j % 2]}
    if "quantization" in eff:
        kw["nominal"] = Nominal(unknown_steps=_EULER)
    _add("two_effects", "set", effects=eff, note=note, **kw)

# --- records that by construction cannot separate two stories -------------------------------------
_add("tie", "tie", effects={"cg_offset": {"x_m": 0.0, "y_m": 0.008}},
     alternatives=({"input_bias": {"axis": "roll"}},),
     maneuver=Maneuver(style="mixed", axes=("roll", "pitch", "yaw")), duration_s=60,
     note="CG 8 mm right, altitude held: the collective never changes, so the CG's roll torque "
          "y_cg * f_t is a constant roll bias")
_add("tie", "tie", effects={"sensor_lag": {"output": "phi", "cutoff_rad_s": 15.0}},
     alternatives=({"actuator_lag": {"axis": "roll"}},),
     outputs=("phi", "theta", "psi", "height"), duration_s=60,
     note="roll angle output lag 15 rad/s, no gyro or accelerometer logged: a lag after the "
          "vehicle and one before it give the same angle")
_add("tie", "tie", effects={"input_delay": {"axis": "roll", "delay_s": 0.085}},
     alternatives=({"actuator_lag": {"axis": "roll"}},),
     maneuver=Maneuver(style="gentle"), duration_s=60,
     note="roll delay 85 ms on a gentle flight (no excitation above ~2 rad/s): a 25 ms delay and a "
          "40 rad/s lag differ by 0.1 % in gain there")

# --- physics deliberately not in the catalogue ----------------------------------------------------
_add("ooc", "ooc", effects={"bent_motor_mount": {"motor": 2, "tilt_rad": 1.5 * DEG}},
     alternatives=({"input_bias": {"axis": "yaw"}},),
     note="motor 2 mount bent 1.5 deg tangentially: a yaw torque r T2 sin(a), nearly constant")
_add("ooc", "ooc", effects={"ground_effect": {"rotor_radius_m": 0.15}},
     alternatives=({"gain_error": {"axis": "collective"}},),
     maneuver=Maneuver(style="mixed", base_height_m=0.6, low_height_m=0.15), duration_s=75,
     note="ground effect (R 0.15 m) on descents to 0.15 m: thrust +6.7 % there, none at 0.6 m")
_add("ooc", "ooc", effects={"propeller_flex": {"kappa": 0.4}},
     alternatives=tuple({"gain_error": {"axis": a}} for a in ("collective", "roll", "pitch", "yaw")),
     note="flexing propellers: thrust b_T M (1 - 0.4 (M - M_hover)), the gain falls with thrust")
_add("ooc", "ooc", effects={"imu_board_mode": {"axis": "roll", "freq_hz": 5.0, "damping": 0.05,
                                               "gain": 2.0}},
     note="IMU board rocking about x at 5 Hz (damping 0.05), driven by the roll acceleration")
_add("ooc", "ooc", effects={"wind_gusts": {"force_n": 0.4, "torque_nm": 0.01, "bandwidth_rad_s": 3.0}},
     note="turbulence: 0.4 N / 0.01 N m random wrench, 3 rad/s bandwidth")
_add("ooc", "ooc", effects={"rotor_inertia": {"inertia_kg_m2": 3e-5}},
     maneuver=Maneuver(style="mixed", scale=1.2),
     note="rotor inertia 3e-5 kg m2: gyroscopic -w x h and the spin-up reaction on yaw")
_add("ooc", "ooc", effects={"inertia_asymmetry": {"iyy_factor": 1.25}},
     alternatives=({"gain_error": {"axis": "pitch"}},),
     note="I_yy = 1.25 I_xx (battery along x): the pitch axis 20 % less responsive")

# --- test-stand records (Fig. 31): single axis, closed-loop steps or open-loop chirps -------------
_S = [
    ("stand_roll", "steps", {}, "roll stand, clean, closed-loop steps", 200),
    ("stand_pitch", "steps", {}, "pitch stand, clean, closed-loop steps (rad mode)", 100),
    ("stand_yaw", "open_chirp", {}, "yaw stand, clean, open-loop chirp", 200),
    ("stand_altitude", "steps", {}, "altitude rig, clean, closed-loop steps", 250),
    ("stand_roll", "open_chirp", {}, "roll stand, clean, open-loop chirp", 500),
    ("stand_roll", "steps", {"input_delay": {"axis": "roll", "delay_s": 0.085}},
     "roll stand, delay 85 ms", 200),
    ("stand_roll", "open_chirp", {"coulomb_friction": {"axis": "roll", "level": 0.15}},
     "roll stand bearing friction 0.15 rad/s2, open-loop chirp", 200),
    ("stand_yaw", "open_chirp", {"viscous_damping": {"axis": "yaw", "coefficient": 0.5}},
     "yaw stand viscous damping 0.5 1/s, open-loop chirp", 100),
    ("stand_pitch", "steps", {"saturation": {"axis": "pitch", "limit": 0.006}},
     "pitch stand saturation 0.006", 200),
    ("stand_altitude", "steps", {"actuator_lag": {"axis": "collective", "cutoff_rad_s": 8.0}},
     "altitude rig, collective lag 8 rad/s", 200),
    ("stand_yaw", "steps", {"backlash": {"axis": "yaw", "width": 0.02}}, "yaw stand backlash 0.02", 250),
    ("stand_roll", "steps", {"deadzone": {"axis": "roll", "width": 0.002}}, "roll stand deadzone 0.002", 200),
]
for j, (kind, style, eff, note, rate) in enumerate(_S):
    _add("stand", "clean" if not eff else "set", effects=eff, note=note, kind=kind, log_rate_hz=rate,
         duration_s=40, maneuver=Maneuver(style=style),
         sensors=Sensors(mode="rad" if j == 1 else "deg"))

CONCEALED: tuple[tuple[FlightSpec, Expect], ...] = tuple(_entries)


def dev_twins(k: int) -> tuple[tuple[FlightSpec, Expect], ...]:
    """The concealed specs with seeds + k * 100000 (k >= 1): for development and tuning only."""
    if int(k) < 1:
        raise ValueError(f"dev_twins: k must be >= 1 (k = 0 is the concealed set), got {k!r}")
    return tuple((replace(s, seed=s.seed + 100000 * int(k), name=f"dev{int(k)}_{s.name}"), e)
                 for s, e in CONCEALED)
