"""The ``hil:`` section of a test case: links, protocols, motor mapping, rates, limits, safety.

Example (``testcases/hil_roll_emulated.yaml``)::

    hil:
      rate_hz: 100                      # loop rate (BNO055 fusion rate)
      emulated: {faults: []}            # start the emulated rig and use its ptys
      can: {interface: slcan, channel: /dev/ttyACM0, bitrate: 1000000}   # or socketcan / can0
      esc: {protocol: dronecan, node_id: 100, motors: [0, 1, 2, 3]}
      imu: {port: /dev/ttyUSB0, baud: 115200}
      limits: {max_command: 1.0, ramp_per_s: 20.0}
      envelope: {max_roll_rad: 0.785, max_pitch_rad: 0.785, max_rate_rad_s: 6.0}

Every key is checked (unknown keys are errors with the nearest valid one, file:line).  Values the
paper does not give (limits, timeouts, ramp, envelope) are ours.

Decisions
---------
Every watchdog, timeout, ramp, limit and pre-flight threshold is declared with :func:`bounded`: a
finite value inside a documented physical range, checked at load (``file:line: hil.imu.stale_periods:
expected a number >= 1 and <= 10 IMU periods, got 1000000000.0``, exit 2).  No key switches a
safety check off, and no value inside the ranges makes one ineffective: the widest IMU staleness
window is 10 periods of 20 ms (200 ms), the slowest ESC silence 1 s, the shortest failsafe hold
0.2 s.  :func:`safety_bounds` lists them (the README's bounds table is checked against it).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from bench.errors import ConfigError
from bench.yamlio import bounded as yaml_bounded
from bench.yamlio import bounded_int, load_yaml, validate


def bounded(default, lo: float, hi: float, unit: str, why: str, *, integer: bool = False,
            optional: bool = False) -> Any:
    """A safety setting: finite and within ``[lo, hi]`` (the project's :func:`bench.yamlio.bounded`),
    with its default, its reason, and a mark for :func:`safety_bounds`.

    Usage: ``stale_periods: bounded(3.0, 1, 10, "IMU periods", "imu_stale after this many ...")``.

    Parameters
    ----------
    default : float or int or None
    lo, hi : float
        The allowed range, in ``unit``.
    unit : str
        Unit of the value, as the error message and the README show it.
    why : str
        What the setting does and why the range is what it is (the field's description).
    integer : bool
        An integer setting.
    optional : bool
        ``null`` (``None``) is allowed too, meaning "the default rule" (documented in ``why``).
    """
    kind = bounded_int(lo, hi, unit) if integer else yaml_bounded(lo, hi, unit)
    return Annotated[kind | None if optional else kind,
                     Field(default, description=why, json_schema_extra={"safety": True})]


def format_bound(x: float) -> str:
    """A bound as the README writes it (``115200``, ``0.05``)."""
    return format(x, "g") if not float(x).is_integer() or abs(x) >= 1e9 else str(int(x))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EmulatedConfig(_Strict):
    """Start ``bench emulate rig`` as a subprocess and use its devices."""

    faults: list[str] = Field(default_factory=list, description="KIND@T[:P], see bench emulate rig --help")
    plant: str = Field("quadrotor", description="block kind of the emulated plant")
    params: dict = Field(default_factory=dict,
                         description="plant parameters (default rig: roll, input_mode: motors)")
    esc_timeout_s: bounded(0.1, 0.02, 1.0, "s",
                           "the emulated ESC's command timeout (real ESCs: 20 ms to 1 s)")
    log: str | None = Field(None, description="file name (inside the log folder) of the JSON-lines log "
                            "of what the devices saw (default <case file stem>_rig.jsonl)")
    realtime: bool = Field(True, description="the rig asks for SCHED_FIFO (when permitted)")
    command_delay_s: bounded(None, 0.0, 0.5, "s", "ESC-to-plant delay; null: the vehicle's delay_s for "
                             "the rig axis less the sensing path (Sec. 3.1.5)", optional=True)

    @field_validator("faults")
    @classmethod
    def _faults(cls, v):
        from bench.hil.emu_devices import Fault

        for f in v:
            Fault.parse(f)
        return v


class CanConfig(_Strict):
    """python-can bus: ``interface`` and ``channel`` plus any python-can option in ``options``."""

    interface: str = "slcan"
    channel: str | int | None = None
    bitrate: int | None = Field(1_000_000, ge=10_000, le=1_000_000,
                                description="CAN bit rate [bit/s] (DroneCAN: 1 Mbit/s)")
    send_timeout_s: bounded(0.05, 0.001, 0.1, "s", "a send blocked longer is can_error; at most the "
                            "ESCs' shortest command timeout (ours)")
    options: dict = Field(default_factory=dict, description="passed to can.Bus unchanged")


class EscConfig(_Strict):
    """ESC protocol, node id and priority, motor mapping, status and command timeouts [s]."""

    protocol: Literal["dronecan", "dbc"] = "dronecan"
    node_id: int = Field(100, ge=1, le=127, description="the bench's DroneCAN node id (ours)")
    priority: int = Field(16, ge=0, le=31)
    motors: list[int] = Field(default_factory=lambda: [0, 1, 2, 3], min_length=4, max_length=4,
                              description="RawCommand index of motors M1..M4 (eq. 10 numbering)")
    status_timeout_s: bounded(0.5, 0.05, 1.0, "s", "esc_silent after this long without an ESC Status "
                              "(ESCs report at 10-50 Hz; a motor unheard for a second is not supervised)")
    command_timeout_s: bounded(0.1, 0.04, 1.0, "s", "the ESC's own command timeout (declared: the "
                               "protection against a killed bench; the zero stream runs well inside it)")
    dbc: str | None = Field(None, description="DBC file (protocol dbc; default the bench's layout)")

    @field_validator("motors")
    @classmethod
    def _distinct(cls, v):
        if len(set(v)) != len(v) or min(v) < 0 or max(v) > 19:
            raise ValueError("expected 4 distinct RawCommand indices in 0..19")
        return v


class MappingConfig(_Strict):
    """BNO055 axes -> NED body frame (see :class:`bench.hil.bno055.ImuMapping`)."""

    @model_validator(mode="after")
    def _valid(self):
        from bench.hil.bno055 import ImuMapping

        ImuMapping.from_config(self.model_dump())  # rotation and Euler picks checked once, here
        return self

    axes: list[list[float]] = Field(default_factory=lambda: [[1, 0, 0], [0, -1, 0], [0, 0, -1]])
    euler: list[str] = Field(default_factory=lambda: ["pitch", "-roll", "heading"], min_length=3,
                             max_length=3, description="BNO055 angle (optionally '-') giving phi, theta, psi")
    offsets_rad: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)


class ImuConfig(_Strict):
    """BNO055 port and baud, fusion mode and rate [Hz], staleness window, request timeout [s]."""

    port: str | None = Field(None, description="serial device or pyserial URL")
    baud: bounded(115200, 9600, 4_000_000, "bit/s", "UART rate (the BNO055 talks 115200)", integer=True)
    mode: Literal["ndof", "imu"] = "ndof"
    fusion_rate_hz: bounded(100.0, 50.0, 200.0, "Hz", "rate of new IMU data; reads are paced to it "
                            "(BNO055 fusion output: 100 Hz)")
    stale_periods: bounded(3.0, 1.0, 10.0, "IMU periods", "imu_stale after this many IMU periods "
                           "without a sample (10 periods of at most 20 ms: blind for 200 ms at most)")
    timeout_s: bounded(0.008, 0.003, 0.05, "s", "per-request response timeout: above a burst's "
                       "2.6 ms of wire, below the staleness window")
    mapping: MappingConfig = Field(default_factory=MappingConfig)


class Limits(_Strict):
    """Command cap and ramp on M* (the ESC command after the square root, eq. 7-8)."""

    max_command: bounded(1.0, 0.01, 1.0, "M*", "cap on the ESC command M* (after sqrt)")
    ramp_per_s: bounded(20.0, 0.5, 50.0, "M*/s", "largest change of M* per second per motor, over "
                        "the time since the last send (50/s: 0 to full in 20 ms, ours)")


class EnvelopeConfig(_Strict):
    """The rig's attitude [rad] and rate [rad/s] envelope (``attitude_limit`` beyond it)."""

    max_roll_rad: bounded(math.radians(45), 0.05, 1.05, "rad", "attitude_limit beyond this |phi| "
                          "(default 45 deg, at most 60 deg; ours)")
    max_pitch_rad: bounded(math.radians(45), 0.05, 1.05, "rad", "attitude_limit beyond this |theta| "
                           "(default 45 deg, at most 60 deg; ours)")
    max_rate_rad_s: bounded(6.0, 0.5, 30.0, "rad/s", "attitude_limit beyond this |p|, |q|, |r| "
                            "(below the BNO055 gyro's 2000 deg/s = 34.9 rad/s full scale; ours)")


class Preflight(_Strict):
    """Pre-flight checks: time allowed [s], IMU samples, tilt at rest [rad], gravity tolerance."""

    timeout_s: bounded(3.0, 0.5, 30.0, "s", "time allowed for the checks")
    imu_samples: bounded(10, 3, 1000, "samples", "IMU samples that must arrive", integer=True)
    max_tilt_rad: bounded(0.35, 0.01, 0.5, "rad", "|phi|, |theta| at rest below this (inside the envelope)")
    gravity_tolerance: bounded(0.2, 0.01, 0.3, "of g", "| |acc| / g - 1 | below this at rest")


class MotorTest(_Strict):
    """``bench hil motor-test``: the command M* and how long [s]."""

    command: bounded(0.15, 0.01, 0.3, "M*", "M* during a motor test (low)")
    duration_s: bounded(3.0, 0.5, 10.0, "s", "how long the motor spins")


class HilConfig(_Strict):
    """The ``hil:`` section of a case (see the module docstring)."""

    rate_hz: bounded(100.0, 50.0, 2000.0, "Hz", "loop rate (default: the BNO055 fusion rate)")
    duration_s: bounded(None, 0.001, 3600.0, "s", "session length; null: the case's duration_s",
                        optional=True)
    emulated: bool | EmulatedConfig = False
    can: CanConfig = Field(default_factory=CanConfig)
    esc: EscConfig = Field(default_factory=EscConfig)
    imu: ImuConfig = Field(default_factory=ImuConfig)
    limits: Limits = Field(default_factory=Limits)
    envelope: EnvelopeConfig = Field(default_factory=EnvelopeConfig)
    preflight: Preflight = Field(default_factory=Preflight)
    motor_test: MotorTest = Field(default_factory=MotorTest)
    failsafe_s: bounded(0.5, 0.2, 10.0, "s", "zero commands sent for this long on every exit")
    record_raw: bool = Field(True, description="raw CAN frames and serial bytes to MCAP")
    realtime_priority: bool = Field(True, description="ask for SCHED_FIFO (noted when not permitted)")
    cpu: int | None = Field(None, ge=0, description="pin the loop to this CPU")

    @property
    def emulator(self) -> EmulatedConfig | None:
        """The emulated rig's settings (``emulated: true``: the defaults), ``None`` for real devices."""
        if self.emulated is True:
            return EmulatedConfig()
        return self.emulated or None

    @model_validator(mode="after")
    def _consistent(self):
        tilt = self.preflight.max_tilt_rad
        if tilt >= min(self.envelope.max_roll_rad, self.envelope.max_pitch_rad):
            raise PydanticCustomError("out_of_bounds", "preflight.max_tilt_rad {tilt} rad must be below the "
                                      "envelope's max_roll_rad and max_pitch_rad",
                                      {"tilt": format_bound(tilt)})
        if not self.emulator:
            paths = (("can.channel", self.can.channel), ("imu.port", self.imu.port))
            missing = [k for k, v in paths if v is None]
            if missing:
                raise ValueError(f"a session on real devices needs {' and '.join(missing)} "
                                 "(or emulated: true)")
        return self


class _CaseHil(BaseModel):
    """The case's ``hil:`` key, so error locations read ``hil.imu.stale_periods``."""

    hil: HilConfig


def safety_bounds(model=HilConfig, prefix: str = "hil") -> list[tuple[str, Any, float, float, str, str]]:
    """Every bounded setting as ``(path, default, lo, hi, unit, why)``, in declaration order."""
    rows = []
    for name, f in model.model_fields.items():
        extra = f.json_schema_extra if isinstance(f.json_schema_extra, dict) else {}
        if extra.get("safety"):
            schema = model.model_json_schema()["properties"][name]
            rng = next((o for o in schema.get("anyOf", [schema]) if "minimum" in o), schema)
            rows.append((f"{prefix}.{name}", f.default, rng["minimum"], rng["maximum"], rng["unit"],
                         f.description))
            continue
        for sub in _models(f.annotation):
            rows += safety_bounds(sub, f"{prefix}.{name}")
    return rows


def _models(ann):
    from typing import get_args

    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return [m for a in get_args(ann) for m in _models(a)]


def load_hil(case, case_file) -> HilConfig:
    """Validate the case's ``hil:`` section (with the case file's lines in errors)."""
    if case.hil is None:
        raise ConfigError(f"{case_file}: no hil: section (links, protocols, rates); "
                          "see README 'Hardware in the loop'")
    doc = load_yaml(case_file)
    return validate(_CaseHil, {"hil": case.hil}, source=str(case_file), lines_from=doc).hil
