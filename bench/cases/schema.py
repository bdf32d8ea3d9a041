"""The test-case file: what to fly, against which controller, with which specs.

Usage: ``case = load_case("cases/roll_lqg.yaml")`` (every problem at once, with file:line).

``bench schema case`` writes the JSON Schema of :class:`Case` so editors can complete and check case
files.  Paths inside a case are relative to the case file's folder (:mod:`bench.workspace`).
Units: SI (angles in rad; ``amplitude_deg`` is accepted for humans).

Every number has a range checked at load (ours; ``bench schema case`` lists them): times within
the longest run (3600 s), delays up to 10 s, rates up to 100 kHz, at most 10 million master steps
per run (3600 s at 0.36 ms), forces and torques up to 100 kN / 100 kN m.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from bench import workspace
from bench.cases.specs import SpecRow
from bench.yamlio import bounded

#: longest run [s] and most master steps a case may ask for (ours: an hour; 10 million steps
#: keep a run's memory bounded, ~80 MB per recorded signal)
MAX_DURATION_S = 3600.0
MAX_STEPS = 10_000_000
Time = bounded(0.0, MAX_DURATION_S, "s")
Span = bounded(0.0, MAX_DURATION_S, "s", low_open=True)
Delay = bounded(0.0, 10.0, "s")
Frequency = bounded(0.0, 1e4, "Hz")
Rate = bounded(0.0, 1e5, "Hz", low_open=True)
Variance = bounded(0.0, 1e6)

Axis = Literal["roll", "pitch", "yaw", "altitude", "position"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PlantSpec(_Strict):
    """Exactly one of ``fmu``, ``python`` or ``card``."""

    fmu: str | None = Field(None, description="path to an FMU (built from the folder <name>/ beside it if "
                                                      "missing or stale), or bench:quadrotor.fmu (shipped)")
    python: Literal["quadrotor", "linear_axis"] | None = Field(None, description="a Python plant")
    card: str | None = Field(None, description="a model card (bench diagnose writes them)")
    params: str | None = Field(None, description="vehicle parameter file (default: the paper's)")
    overrides: dict[str, float | dict[str, float]] = Field(
        default_factory=dict, description="vehicle parameters to change (checked against the "
                                          "vehicle's ranges)")
    rig: Literal["free", "roll", "pitch", "yaw", "altitude"] | None = Field(
        None, description="single-axis test rig (paper Fig. 31); default: the case's axis rig")
    motor: bool = Field(True, description="linear_axis only: include the motor lag (eq. 28-31)")

    @model_validator(mode="after")
    def _exactly_one(self):
        given = [k for k in ("fmu", "python", "card") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(f"give exactly one of fmu, python, card; got {', '.join(given) or 'none'}")
        return self


class Noise(_Strict):
    """Additive white noise: exactly one of ``variance`` (the paper's R) or ``sigma``."""

    variance: Variance | None = None
    sigma: bounded(0.0, 1e3) | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.variance is None) == (self.sigma is None):
            raise ValueError("give exactly one of variance or sigma")
        return self

    @property
    def std(self) -> float:
        """Standard deviation [unit of the signal], from ``sigma`` or ``variance``."""
        return self.sigma if self.sigma is not None else math.sqrt(self.variance)


class Sensors(_Strict):
    """Measurement model: noise per measured signal, sample rate, seed."""

    rate_hz: Rate = Field(100.0, description="sensor sample rate (the paper logged at 100 Hz)")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    noise: dict[Literal["angle", "rate", "height", "acc", "x", "y"], Noise] = Field(default_factory=dict)


class Stimulus(_Strict):
    """The reference the controller tracks."""

    kind: Literal["step", "doublet", "chirp", "square"] = "step"
    amplitude: bounded(-1e3, 1e3, "rad or m") | None = Field(
        None, description="rad (attitude) or m (altitude, position)")
    amplitude_deg: bounded(-360.0, 360.0, "deg") | None = Field(
        None, description="attitude amplitude in degrees")
    time_s: Time = Field(1.0, description="start time")
    width_s: Span = Field(2.0, description="doublet: duration of each half")
    f0_hz: Frequency = 0.1
    f1_hz: Frequency = 2.0
    duration_s: Span = Field(10.0, description="chirp duration")
    side_m: bounded(0.0, 1e4, "m", low_open=True) = Field(1.0, description="square: side length")
    leg_s: Span = Field(8.0, description="square: time per side")
    window_s: Span | None = Field(None, description="metrics window after each step "
                                                    "(default: until the next step or the end)")

    @model_validator(mode="after")
    def _amp(self):
        if (self.amplitude is None) == (self.amplitude_deg is None):
            if self.kind != "square":
                raise ValueError("give exactly one of amplitude (SI) or amplitude_deg")
        return self

    @property
    def amplitude_si(self) -> float:
        """The step's size in SI: rad (from ``amplitude_deg`` too) or m."""
        if self.amplitude_deg is not None:
            return math.radians(self.amplitude_deg)
        return self.amplitude if self.amplitude is not None else self.side_m


class Fault(_Strict):
    """A motor efficiency change at ``time_s`` (e.g. motor 2 drops to 0.7 at t = 5 s)."""

    time_s: Time
    motor: int = Field(ge=1, le=4)
    efficiency: bounded(0.0, 1.0)


class Disturbance(_Strict):
    """External force [N] / torque [N·m] (eq. 3-4 f_w, τ_w) applied over [time_s, time_s + duration_s)."""

    time_s: Time
    duration_s: Span
    force_n: list[bounded(-1e5, 1e5, "N")] = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                                   min_length=3, max_length=3)
    torque_nm: list[bounded(-1e5, 1e5, "N m")] = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                                       min_length=3, max_length=3)


class Dispersion(_Strict):
    """How a Monte Carlo sweep draws one parameter (exactly one form).

    ``uniform_rel: 0.2`` = nominal × U(0.8, 1.2); ``uniform: [lo, hi]`` absolute bounds;
    ``normal_rel: 0.05`` = nominal × N(1, 0.05²).  Delays are drawn on the master's tick grid.
    """

    uniform_rel: bounded(0.0, 1.0, high_open=True) | None = None
    uniform: tuple[float, float] | None = None
    normal_rel: bounded(0.0, 1.0) | None = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("uniform_rel", "uniform", "normal_rel") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of uniform_rel, uniform, normal_rel; got {given or 'none'}")
        if self.uniform is not None and self.uniform[0] > self.uniform[1]:
            raise ValueError(f"uniform bounds reversed: {self.uniform}")
        return self


class Variant(_Strict):
    """Another plant/delay to fly the same controller against (paper Fig. 38 comparisons)."""

    name: str
    plant: PlantSpec | None = None
    delay_s: Delay | None = None


class Case(_Strict):
    """A declarative test case (``bench run CASE.yaml``)."""

    name: str
    description: str = ""
    axis: Axis
    plant: PlantSpec
    controller: str = Field(description="controllers/*.yaml file")
    inner: dict[Literal["roll", "pitch", "altitude"], str] = Field(
        default_factory=dict, description="position cases: inner-loop controller files per axis")
    estimator: bool = Field(True, description="use the controller file's estimator when it has one")
    estimator_input: Literal["delayed", "undelayed"] = Field(
        "delayed", description="which command the estimator sees (delayed = what the plant receives)")
    delay_s: Delay | Literal["paper"] = Field("paper", description="command-path delay [s]; paper = "
                                             "vehicle file")
    sensors: Sensors = Field(default_factory=Sensors)
    stimulus: Stimulus
    disturbances: list[Disturbance] = Field(default_factory=list)
    faults: list[Fault] = Field(default_factory=list)
    duration_s: Span
    step_s: bounded(1e-6, 0.1, "s") = 0.001
    specs: str | SpecRow = Field(description="a row of testcases/specs.yaml, or inline limits")
    expect: Literal["pass", "fail"] = "pass"
    reason: str | None = Field(None, description="required with expect: fail")
    record: str | bool = Field(True, description="true = <log folder>/<case file stem>.mcap; a file "
                                                 "name (inside the log folder); false = no log")
    variants: list[Variant] = Field(default_factory=list)
    dispersions: dict[str, Dispersion] = Field(
        default_factory=dict, description="Monte Carlo dispersions (bench sweep): vehicle parameter "
                                          "names or delay_s")
    hil: dict | None = Field(None, description="HIL session settings (bench hil)")

    @field_validator("record")
    @classmethod
    def _log_name(cls, v):
        # a log name, never a path: a case file must not make bench write outside the log folder
        if isinstance(v, str) and not (workspace.SAFE_NAME.fullmatch(v.removesuffix(".mcap"))
                                       and ".." not in v):
            raise ValueError("expected true, false or a plain file name inside the log folder "
                             "(letters, digits, _ . + -; no folders)")
        return v

    @model_validator(mode="after")
    def _checks(self):
        if self.expect == "fail" and not (self.reason and self.reason.strip()):
            raise ValueError("expect: fail needs a reason: saying why the design fails its spec")
        if self.duration_s / self.step_s > MAX_STEPS:
            raise ValueError(f"duration_s / step_s is {self.duration_s / self.step_s:.3g} master "
                             f"steps; at most {MAX_STEPS:,} per run")
        if self.stimulus.time_s >= self.duration_s:
            raise ValueError(f"stimulus.time_s {self.stimulus.time_s} is not before duration_s "
                             f"{self.duration_s}")
        if self.axis == "position" and not self.inner:
            raise ValueError("a position case needs inner: {roll: ..., pitch: ...} controller files")
        if self.stimulus.kind == "square" and self.axis != "position":
            raise ValueError("stimulus kind square is a position trajectory (axis: position)")
        return self


def load_case(path: str | Path) -> Case:
    """Read and validate a case file (every problem at once, with file:line)."""
    from bench.yamlio import load_yaml, validate

    p = Path(path)
    return validate(Case, load_yaml(p), source=str(p))


def resolve(path: str, case_file: str | Path) -> Path:
    """Resolve a path written in a case file: absolute, or relative to the case file's folder."""
    return workspace.resolve(path, case_file)
