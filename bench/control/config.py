"""Schema of controller files (``controllers/*.yaml``), for ``bench design`` and the loader.

Usage: ``cfg = load_controller("controllers/roll_lqg.yaml")`` (:mod:`bench.control.loader`)
validates a file against :class:`ControllerFile`.

One file describes one controller of one axis, optionally with its estimator.  ``type`` selects
the section that must be present:

=========  =================  ====================================================
type       section            block built
=========  =================  ====================================================
pid        ``pid``            :class:`bench.control.pid.CascadePID`
leadlag    ``compensator``    :class:`bench.control.compensator.CascadeCompensator`
lqr        ``lq``             :class:`bench.control.lq.LQServo` on measured states
lqg        ``lq`` (+          :class:`bench.control.lq.LQServo` on Kalman estimates
           ``estimator``)     (position: :class:`bench.control.lq.PositionLQG`)
=========  =================  ====================================================

``source: paper`` marks values taken from the paper (with ``reference``: table/equation);
``source: ours`` marks values the paper does not give (docs/design.md: label what is ours).
The JSON Schema is written by ``bench schema controller``.

Every number is finite and within a range checked at load (ours, listed by ``bench schema
controller``): gains and weights up to 1e12 (LQ weights >= 0, R > 0), zeros and poles within
1e6 rad/s, rates up to 100 kHz, delays up to 10 s, the command limit up to 1 (normalised, Sec.
3.3.1) and the tilt limit up to 90 deg.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from bench.yamlio import bounded

Gain = bounded(-1e12, 1e12)
Weight = bounded(0.0, 1e12)
Root = bounded(-1e6, 1e6, "rad/s")
Rate = bounded(0.0, 1e5, "Hz", low_open=True)
Matrix = list[list[bounded(-1e12, 1e12)]]

Axis = Literal["roll", "pitch", "yaw", "altitude", "position"]
Source = Literal["paper", "ours"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PIDGains(_Strict):
    """Gains of one PID loop (Tables 6-7)."""

    kp: Gain = 0.0
    ki: Gain = Field(0.0, description="integral gain [1/s]")
    kd: Gain = Field(0.0, description="derivative gain [s]")


class PIDSection(_Strict):
    """Cascade PID (Fig. 7): inner loop on the rate, outer loop on the angle."""

    inner: PIDGains
    outer: PIDGains
    derivative_cutoff_hz: Rate = Field(20.0, description="derivative filter cut-off (ours)")
    rate_limit: bounded(0.0, 1e4, "rad/s", low_open=True) | None = Field(
        None, description="limit of the rate reference [rad/s]")


class ZPK(_Strict):
    """C(s) = gain * prod(s - z) / prod(s - p); zeros and poles in rad/s (real, as printed)."""

    gain: Gain
    zeros: list[Root] = Field(default_factory=list, max_length=20)
    poles: list[Root] = Field(default_factory=list, max_length=20)

    @model_validator(mode="after")
    def _proper(self):
        if len(self.zeros) > len(self.poles):
            raise ValueError(f"improper transfer function: {len(self.zeros)} zeros, "
                             f"{len(self.poles)} poles")
        return self


class CompensatorSection(_Strict):
    """Cascade lead-lag compensators (eq. 32-35), discretised at ``rate_hz`` by ``method``."""

    inner: ZPK
    outer: ZPK
    method: Literal["tustin", "zoh", "matched"] = "tustin"
    rate_limit: bounded(0.0, 1e4, "rad/s", low_open=True) | None = Field(
        None, description="limit of the rate reference")

    @model_validator(mode="after")
    def _matched_needs_a_dc_gain(self):
        for part in ("inner", "outer"):
            if self.method == "matched" and 0.0 in getattr(self, part).poles:
                raise ValueError(f"method: matched keeps the DC gain, which {part} (a pole at s = 0) "
                                 "does not have; use tustin or zoh")
        return self


class LQSection(_Strict):
    """LQ servo weights (Tables 8-10): state weights then the integral weight."""

    Q: list[Weight] = Field(max_length=10, description="diagonal of Q, states then integrator "
                            "(as printed)")
    R: Gain | list[list[Gain]] = Field(
        description="input weight (must be positive definite)")
    integrator: bool = True
    predict_delay: bool = Field(False, description="predict across the plant delay (ours)")


class EstimatorSection(_Strict):
    """Kalman filter (eq. 22-25, Tables 3-4; position: ours)."""

    Q: Weight = Field(description="process noise variance w")
    R: list[bounded(0.0, 1e12, low_open=True)] = Field(
        min_length=1, max_length=3, description="measurement variances, one per measured state")
    measure: list[Literal["angle", "rate", "accel"]] | None = Field(
        None, description="measured states (default: angle, rate for attitude (eq. 22-24); "
        "angle = height and accel for altitude (eq. 25))")
    rate_hz: Rate = 100.0
    source: Source = "paper"
    reference: str | None = None
    attitude_model: str | None = Field(
        None, description="position only (ours): controller file (relative to this file) whose "
        "closed loop, ref -> angle plus the axis delay, models how the tilt follows the tilt "
        "command; the position filter is driven by that modelled tilt")


class Limits(_Strict):
    """Output limits: ``cmd`` (normalised, +-0.5, Sec. 3.3.1) or ``angle`` (position, 0.17 rad)."""

    cmd: bounded(0.0, 1.0, low_open=True) = 0.5
    angle_rad: bounded(0.0, 1.5708, "rad", low_open=True) = Field(
        0.17, description="position loop tilt limit (Sec. 3.4.1)")


class CustomModel(_Strict):
    """A design model given as matrices (``design_model: custom``): x' = A x + B u, y = x[0]."""

    A: Matrix
    B: Matrix

    @model_validator(mode="after")
    def _dims(self):
        n = len(self.A)
        if n not in (2, 3) or any(len(r) != n for r in self.A):
            raise ValueError(f"A: expected a 2x2 or 3x3 matrix (angle, rate[, accel]), got {n} rows")
        if len(self.B) != n or any(len(r) != 1 for r in self.B):
            raise ValueError(f"B: expected a {n}x1 column, got {self.B}")
        return self


class ControllerFile(_Strict):
    """A controller definition (``controllers/*.yaml``)."""

    name: str
    axis: Axis
    type: Literal["pid", "leadlag", "lqr", "lqg"]
    design_model: Literal["motor", "rigid", "double_integrator", "custom", "none"] = Field(
        "motor", description="design model: motor (eq. 28-31), rigid (eq. 14-17 without the "
        "motor), double_integrator (eq. 18-19), custom (matrices in 'model')")
    model: CustomModel | None = Field(None, description="design_model custom: A and B")
    rate_hz: Rate = Field(100.0, description="controller rate [Hz] (ours: 100 Hz)")
    source: Source
    reference: str | None = Field(None, description="table/equation the values come from")
    notes: str | None = None
    vehicle: str | None = Field(None, description="vehicle parameter file (default: the paper's)")
    delay_s: bounded(0.0, 10.0, "s") | None = Field(
        None, description="plant delay the design assumes [s] (default: the vehicle's delay "
                          "for the axis)")
    limits: Limits = Field(default_factory=Limits)
    pid: PIDSection | None = None
    compensator: CompensatorSection | None = None
    lq: LQSection | None = None
    estimator: EstimatorSection | None = None
    #: the file this was read from (set by the loader, for messages)
    _path: str | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _sections(self):
        need = {"pid": "pid", "leadlag": "compensator", "lqr": "lq", "lqg": "lq"}[self.type]
        if getattr(self, need) is None:
            raise ValueError(f"type {self.type!r} needs a {need!r} section")
        for other in ("pid", "compensator", "lq"):
            if other != need and getattr(self, other) is not None:
                raise ValueError(f"type {self.type!r} does not use a {other!r} section")
        if self.type == "lqg" and self.estimator is None:
            raise ValueError("type 'lqg' needs an 'estimator' section")
        if self.axis == "position" and (self.type != "lqg" or self.design_model != "double_integrator"):
            raise ValueError("axis 'position' is an lqg on design_model 'double_integrator'")
        if self.axis != "position" and self.design_model == "double_integrator":
            raise ValueError(f"design_model 'double_integrator' is for axis 'position', not {self.axis!r}")
        if (self.design_model == "custom") != (self.model is not None):
            raise ValueError("design_model 'custom' and a 'model' section go together")
        if self.type in ("lqr", "lqg") and self.design_model == "none":
            raise ValueError(f"type {self.type!r} needs a design model (motor or rigid)")
        if self.type == "lqg" and self.axis != "position" and self.design_model == "rigid":
            raise ValueError("an attitude/altitude lqg estimates the motor state: design_model 'motor'")
        return self
