"""The effect catalogue: physics a nominal model commonly leaves out.

Usage: ``apply_static("saturation", 0.3, u, h=0.005)`` (an input record clipped at ±0.3 in
its own unit); ``CATALOGUE["input_delay"].key`` is ``"delay_s"``.

Each effect has one parameter and an *absent* value at which the augmented model equals the
nominal one; names and keys are stable (the diagnosis output schema,
``docs/schemas/diagnose_output.schema.json``, uses them).  Effects act at one of three places:

* ``input``: on the recorded command before the plant (delay, lag, saturation, rate limit,
  deadzone, bias, gain, backlash, quantization), in the physical order of
  :data:`INPUT_ORDER` (command electronics first, then transport delay, then the actuator);
* ``plant``: inside the rigid body, added to the angular acceleration (viscous damping,
  Coulomb friction), or a nominal parameter of the plant itself (``pole_error``);
* ``output``: on the measurement (sensor lag).

Sample-level implementations of the memoryless and rate-type nonlinearities live here; the
linear ones (delay, lags, damping) are folded into the discretised model by
:mod:`bench.plants.lti`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EffectKind:
    """One catalogue entry.

    Attributes
    ----------
    name : str
        Stable effect name (as in the diagnosis output).
    key : str
        Its single parameter key.
    unit : str
        Unit of the parameter (``"*"``: the unit of the input signal).
    stage : str
        ``"input"``, ``"plant"`` or ``"output"``.
    absent : float
        Parameter value at which the effect vanishes (``inf`` for limits and cutoffs).
    description : str
        One line for tables and the report.
    """

    name: str
    key: str
    unit: str
    stage: str
    absent: float
    description: str


CATALOGUE: dict[str, EffectKind] = {e.name: e for e in (
    EffectKind("input_delay", "delay_s", "s", "input", 0.0, "transport delay on the input"),
    EffectKind("actuator_lag", "cutoff_rad_s", "rad/s", "input", np.inf,
               "unit-gain first-order lag on the input"),
    EffectKind("saturation", "limit", "*", "input", np.inf, "symmetric limit on the input"),
    EffectKind("rate_limit", "rate_per_s", "*/s", "input", np.inf, "slew-rate limit on the input"),
    EffectKind("deadzone", "width", "*", "input", 0.0,
               "zero output for |u| < width, shifted beyond"),
    EffectKind("input_bias", "bias", "*", "input", 0.0, "constant added to the input"),
    EffectKind("gain_error", "factor", "1", "input", 1.0, "factor multiplying the input"),
    EffectKind("viscous_damping", "coefficient", "1/s", "plant", 0.0,
               "-c * rate added to the angular acceleration"),
    EffectKind("sensor_lag", "cutoff_rad_s", "rad/s", "output", np.inf,
               "unit-gain first-order lag on the measurement"),
    EffectKind("coulomb_friction", "level", "rad/s^2", "plant", 0.0,
               "-level * sign(rate) added to the angular acceleration; sticks while the "
               "applied acceleration is within +-level"),
    EffectKind("backlash", "width", "*", "input", 0.0, "play of total width on the input"),
    EffectKind("quantization", "step", "*", "input", 0.0, "input rounded to multiples of step"),
    # not missing physics but a wrong nominal parameter: fitted so that a card whose motor is
    # slower or faster than stated is not reported as an extra lag plus a gain error
    EffectKind("pole_error", "factor", "1", "plant", 1.0,
               "the model's slowest stable real pole (w_m) at factor x its value, unit DC gain kept"),
)}

@dataclass(frozen=True)
class VehicleEffectKind:
    """One vehicle-level catalogue entry (names and keys as vehicle cards write them).

    Attributes
    ----------
    name : str
    keys : tuple of str
        Its numeric parameters, in order.
    units : tuple of str
    selector : str or None
        ``motor`` (1..4), ``axis`` (roll|pitch|yaw, or collective too) or ``output`` (a sensor
        output): which part of the vehicle it acts on.
    absent : tuple of float
        Parameter values at which it vanishes (None: the vehicle's own value, e.g. w_m or the
        vehicle file's delay).
    description : str
    """

    name: str
    keys: tuple
    units: tuple
    selector: str | None
    absent: tuple
    description: str


VEHICLE_CATALOGUE: dict[str, VehicleEffectKind] = {e.name: e for e in (
    VehicleEffectKind("motor_efficiency", ("efficiency",), ("1",), "motor", (1.0,),
                      "that motor's thrust and drag torque x efficiency"),
    VehicleEffectKind("cg_offset", ("x_m", "y_m"), ("m", "m"), None, (0.0, 0.0),
                      "centre of mass off the geometric centre (body frame)"),
    VehicleEffectKind("imu_rotation", ("roll_rad", "pitch_rad", "yaw_rad"), ("rad",) * 3, None,
                      (0.0, 0.0, 0.0), "IMU mounted rotated (ZYX) relative to the body"),
    VehicleEffectKind("gyro_bias", ("p", "q", "r"), ("rad/s",) * 3, None, (0.0, 0.0, 0.0),
                      "constant offset of the gyro's rates"),
    VehicleEffectKind("accel_bias", ("x", "y", "z"), ("m/s^2",) * 3, None, (0.0, 0.0, 0.0),
                      "constant offset of the accelerometer's specific force"),
    VehicleEffectKind("thrust_drift", ("rate_per_s",), ("1/s",), None, (0.0,),
                      "all motors' thrust gain x (1 + rate t), e.g. battery sag"),
    VehicleEffectKind("rotational_drag", ("linear", "quadratic"), ("N m s/rad", "N m s^2/rad^2"),
                      "axis", (0.0, 0.0), "aerodynamic torque -(linear w + quadratic |w| w)"),
    VehicleEffectKind("motor_lag", ("cutoff_rad_s",), ("rad/s",), "motor", (None,),
                      "that motor's first-order cutoff w_m"),
)}

#: single-axis effects a vehicle card applies per axis (``axis`` key) or, for the output-side
#: ones, per sensor output (``output`` key)
AXIS_EFFECTS = ("input_delay", "actuator_lag", "saturation", "rate_limit", "deadzone",
                "input_bias", "gain_error", "backlash", "quantization", "viscous_damping",
                "coulomb_friction")
OUTPUT_EFFECTS = ("quantization", "sensor_lag")


def effect_keys(name: str) -> list[set]:
    """The parameter-key sets effect ``name`` accepts (any one of them)."""
    if name in VEHICLE_CATALOGUE:
        k = VEHICLE_CATALOGUE[name]
        out = [set(k.keys) | ({k.selector} if k.selector else set())]
        if name == "gyro_bias":  # with the fusion's time constants the diagnosis fitted
            out.append(set(k.keys) | {"fusion_rp_s", "fusion_yaw_s"})
        if name == "accel_bias":  # with the share of it the fused roll and pitch took up
            out.append(set(k.keys) | {"fusion_share"})
        return out
    key = CATALOGUE[name].key
    out = [{key}]
    if name in AXIS_EFFECTS:
        out.append({key, "axis"})
    if name in OUTPUT_EFFECTS:
        out.append({key, "output"})  # on a single-axis card too: quantization {output, step}
    return out


#: physical order of the input-side effects: command electronics (bias, gain, quantisation),
#: transport (delay), then the actuator's own nonlinearities and dynamics.  Delay commutes with
#: the memoryless ones on a zero-order-hold signal, so the order only matters for the others.
INPUT_ORDER = ("input_bias", "gain_error", "quantization", "input_delay", "deadzone", "backlash",
               "saturation", "rate_limit", "actuator_lag")


def apply_static(name: str, value: float, u: np.ndarray, h: float) -> np.ndarray:
    """Apply a sample-level input effect to ``u`` (held over each sample of ``h`` s).

    Linear dynamic effects (delay, lag) are handled by the discretisation and must not be
    passed here.

    Parameters
    ----------
    name : str
        Effect name.
    value : float
        Its parameter, in the unit of :attr:`EffectKind.unit` (``*``: the unit of ``u``).
    u : ndarray, shape (n,)
        Input samples.
    h : float
        Sample period [s] (for the rate limit).
    """
    if name == "input_bias":
        return u + value
    if name == "gain_error":
        return u * value
    if name == "saturation":
        return np.clip(u, -value, value) if np.isfinite(value) else u
    if name == "deadzone":
        w = abs(value)
        return np.sign(u) * np.maximum(np.abs(u) - w, 0.0)
    if name == "quantization":
        return np.round(u / value) * value if value > 0 else u
    if name == "rate_limit":
        return rate_limit_mean(u, value * h) if np.isfinite(value) else u
    if name == "backlash":
        return backlash(u, value)
    raise ValueError(f"{name} is not a sample-level input effect")


def rate_limit(u: np.ndarray, max_step: float) -> np.ndarray:
    """Limit the change between consecutive samples to ``max_step``.

    Output equals input up to the first too-fast change; from there one tight Python loop over
    plain floats (~0.2 us a sample: the fitter calls this a few hundred times per record).
    """
    u = np.asarray(u, float)
    if max_step <= 0:
        return np.full_like(u, u[0])
    lim = float(max_step)
    jumps = np.flatnonzero(np.abs(np.diff(u)) > lim)
    if jumps.size == 0:
        return u.copy()
    k0 = int(jumps[0]) + 1
    y = float(u[k0 - 1])
    out = u[:k0].tolist()
    append = out.append
    for x in u[k0:].tolist():
        d = x - y
        if d > lim:
            y += lim
        elif d < -lim:
            y -= lim
        else:
            y = x
        append(y)
    return np.array(out)


def rate_limit_mean(u: np.ndarray, max_step: float) -> np.ndarray:
    """A continuous-time rate limiter driven by a ZOH input, as per-sample means.

    With the input held over each sample, the limiter's output is a ramp of slope ``+-r``
    that either stays short of the input (start + sgn(d) r T / 2 on average) or meets it
    after ``|d| / r`` (mean ``u - d |d| / (2 r T)``), where ``d`` is the gap at the start of
    the sample.  Feeding these means to the ZOH model is accurate to O(T^2); the plain
    sample-level recursion would lag the physical limiter by half a sample.
    """
    end = rate_limit(u, max_step)
    if max_step <= 0:
        return end
    start = np.concatenate([end[:1], end[:-1]])
    d = u - start
    sat = np.abs(d) > max_step
    return np.where(sat, start + np.sign(d) * 0.5 * max_step, u - d * np.abs(d) / (2.0 * max_step))


def backlash(u: np.ndarray, width: float) -> np.ndarray:
    """Play of total ``width``: ``y_k = clip(y_{k-1}, u_k - w/2, u_k + w/2)``.

    Starts at the first input (ours: no information about the initial contact side).  A
    clip of a clip is a clip, so the recursion is an associative scan over (lo, hi) pairs:
    log2(n) vectorised passes instead of a Python loop.
    """
    half = 0.5 * abs(width)
    u = np.asarray(u, float)
    if half == 0:
        return u.copy()
    lo = u - half
    hi = u + half
    lo[0] = hi[0] = u[0]
    n = u.size
    shift = 1
    while shift < n:
        # compose map k with map k - shift (applied first): new bounds = old clamped into map k
        plo = lo[:-shift]
        phi = hi[:-shift]
        nlo = np.minimum(np.maximum(plo, lo[shift:]), hi[shift:])
        nhi = np.minimum(np.maximum(phi, lo[shift:]), hi[shift:])
        lo = np.concatenate([lo[:shift], nlo])
        hi = np.concatenate([hi[:shift], nhi])
        shift *= 2
    return lo  # after the full scan every map is constant (lo == hi) thanks to map 0


class InputChain:
    """The sample-level input effects of one input, streamed sample by sample (a Block's step).

    Same order and formulas as :func:`apply_static` on a whole record: bias, gain,
    quantisation, deadzone, backlash, saturation, then the rate limit's zero-order-hold mean
    (:func:`rate_limit_mean`).

    Parameters
    ----------
    effects : dict
        ``{name: value}`` of single-axis effects (others are ignored).
    """

    def __init__(self, effects: dict[str, float]):
        self.e = dict(effects)
        self.back = None
        self.rl = None

    def step(self, v: float, h: float) -> float:
        """The effects' output for the input ``v`` held over the next ``h`` [s]."""
        e = self.e
        if "input_bias" in e:
            v = v + e["input_bias"]
        if "gain_error" in e:
            v = v * e["gain_error"]
        if e.get("quantization", 0.0) > 0:
            v = float(np.round(v / e["quantization"]) * e["quantization"])
        if "deadzone" in e:
            v = float(np.sign(v) * max(abs(v) - e["deadzone"], 0.0))
        if e.get("backlash", 0.0) > 0:
            half = 0.5 * e["backlash"]
            if self.back is None:
                self.back = v
            self.back = min(max(self.back, v - half), v + half)
            v = self.back
        if "saturation" in e:
            v = min(max(v, -e["saturation"]), e["saturation"])
        if "rate_limit" in e:
            if self.rl is None:
                self.rl = v
            lim = e["rate_limit"] * h
            start = self.rl
            d = v - start
            self.rl = start + min(max(d, -lim), lim)
            v = start + np.sign(d) * 0.5 * lim if abs(d) > lim else v - d * abs(d) / (2 * lim)
        return float(v)
