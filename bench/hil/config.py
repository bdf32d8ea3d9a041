"""The ``hil:`` section of a test case: links, protocols, motor mapping, rates, limits, safety.

Example (``testcases/hil_roll_emulated.yaml``)::

    hil:
      rate_hz: 100                      # loop rate (BNO055 fusion rate)
      emulated: {faults: []}            # start the emulated rig and use its ptys
      can: {interface: slcan, channel: /dev/ttyACM0, bitrate: 1000000}   # or socketcan / can0
      esc: {protocol: dronecan, node_id: 100, motors: [0, 1, 2, 3]}
      imu: {port: /dev/ttyUSB0, baud: 115200}
      limits: {max_command: 1.0, ramp_per_s: 20.0}

Every key is checked (unknown keys are errors with the nearest valid one, file:line).  Values the
paper does not give (limits, timeouts, ramp) are ours.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EmulatedConfig(_Strict):
    """Start ``bench emulate rig`` as a subprocess and use its devices."""

    faults: list[str] = Field(default_factory=list, description="KIND@T[:P], see bench emulate rig --help")
    plant: str = Field("quadrotor", description="block kind of the emulated plant")
    params: dict = Field(default_factory=dict, description="plant parameters (default rig: roll, input_mode: motors)")
    esc_timeout_s: float = Field(0.1, gt=0, description="the emulated ESC's command timeout")
    log: str | None = Field(None, description="JSON-lines log of what the devices saw (default logs/<case>_rig.jsonl)")
    realtime: bool = Field(True, description="the rig asks for SCHED_FIFO (when permitted)")
    command_delay_s: float | None = Field(None, ge=0, description="ESC-to-plant delay; default the "
                                          "vehicle's delay_s for the rig axis (0.06 s roll, Sec. 3.1.5)")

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
    bitrate: int | None = Field(1_000_000, description="CAN bit rate (DroneCAN: 1 Mbit/s)")
    send_timeout_s: float = Field(0.05, gt=0, description="a send blocked longer is can_error (ours)")
    options: dict = Field(default_factory=dict, description="passed to can.Bus unchanged")


class EscConfig(_Strict):
    protocol: Literal["dronecan", "dbc"] = "dronecan"
    node_id: int = Field(100, ge=1, le=127, description="the bench's DroneCAN node id (ours)")
    priority: int = Field(16, ge=0, le=31)
    motors: list[int] = Field(default_factory=lambda: [0, 1, 2, 3], min_length=4, max_length=4,
                              description="RawCommand index of motors M1..M4 (eq. 10 numbering)")
    status_timeout_s: float = Field(0.5, gt=0, description="esc_silent after this long without Status")
    command_timeout_s: float = Field(0.1, gt=0, description="the ESC's own command timeout (declared; "
                                     "the protection against a killed bench)")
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
    port: str | None = Field(None, description="serial device or pyserial URL")
    baud: int = Field(115200, gt=0)
    mode: Literal["ndof", "imu"] = "ndof"
    fusion_rate_hz: float = Field(100.0, gt=0, description="BNO055 fusion output rate")
    stale_periods: float = Field(3.0, gt=0, description="imu_stale after this many IMU periods without a sample")
    timeout_s: float = Field(0.008, gt=0, description="per-request response timeout (a burst is ~2.6 ms of wire)")
    mapping: MappingConfig = Field(default_factory=MappingConfig)


class Limits(_Strict):
    max_command: float = Field(1.0, gt=0, le=1, description="cap on the ESC command M* (after sqrt)")
    ramp_per_s: float = Field(20.0, gt=0, description="max change of M* per second per motor (ours)")


class Preflight(_Strict):
    timeout_s: float = Field(3.0, gt=0, description="time allowed for the checks")
    imu_samples: int = Field(10, ge=1, description="IMU samples that must arrive")
    max_tilt_rad: float = Field(0.35, gt=0, description="|phi|, |theta| at rest below this")
    gravity_tolerance: float = Field(0.2, gt=0, description="| |acc| / g - 1 | below this at rest")


class MotorTest(_Strict):
    command: float = Field(0.15, gt=0, le=0.3, description="M* during a motor test (low)")
    duration_s: float = Field(3.0, gt=0, le=10)


class HilConfig(_Strict):
    rate_hz: float = Field(100.0, gt=0, le=2000, description="loop rate (default: BNO055 fusion rate)")
    duration_s: float | None = Field(None, gt=0, description="default: the case's duration_s")
    emulated: bool | EmulatedConfig = False
    can: CanConfig = Field(default_factory=CanConfig)
    esc: EscConfig = Field(default_factory=EscConfig)
    imu: ImuConfig = Field(default_factory=ImuConfig)
    limits: Limits = Field(default_factory=Limits)
    preflight: Preflight = Field(default_factory=Preflight)
    motor_test: MotorTest = Field(default_factory=MotorTest)
    failsafe_s: float = Field(0.5, gt=0, description="zero commands sent for this long on every exit")
    record_raw: bool = Field(True, description="raw CAN frames and serial bytes to MCAP")
    realtime_priority: bool = Field(True, description="ask for SCHED_FIFO (noted when not permitted)")
    cpu: int | None = Field(None, ge=0, description="pin the loop to this CPU")

    @property
    def emulator(self) -> EmulatedConfig | None:
        if self.emulated is True:
            return EmulatedConfig()
        return self.emulated or None

    @model_validator(mode="after")
    def _devices(self):
        if not self.emulator:
            missing = [k for k, v in (("can.channel", self.can.channel), ("imu.port", self.imu.port)) if v is None]
            if missing:
                raise ValueError(f"a session on real devices needs {' and '.join(missing)} "
                                 "(or emulated: true)")
        return self


def load_hil(case, case_file) -> HilConfig:
    """Validate the case's ``hil:`` section (with the case file's lines in errors)."""
    from bench.errors import ConfigError
    from bench.yamlio import load_yaml, validate

    if case.hil is None:
        raise ConfigError(f"{case_file}: no hil: section (links, protocols, rates); see README 'Hardware in the loop'")
    doc = load_yaml(case_file)
    return validate(HilConfig, case.hil, source=str(case_file), lines_from=doc.get("hil"))
