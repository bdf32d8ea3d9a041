"""Setpoints for a truth flight: steps and chirps on every axis, alone and together.

    refs = references(spec, t)      # {"ref_phi", "ref_theta", "ref_psi", "ref_height"} on t [s]

A record starts with 2 s of hover, then single-axis segments (one axis moving, the others held) in
a seeded order over 45 % of the rest, then every axis at once until the end (``mixed``: chirps, then
steps).  Step holds are 1-2.4 s (altitude 1.5-3.8 s); chirps sweep 0.1 -> 1.2 Hz (yaw 1.0 Hz,
altitude 0.6 Hz at 0.6 of the amplitude, the slowest loop).  Amplitudes:
roll/pitch 0.12 rad, yaw 0.4 rad, height 0.4 m, times ``maneuver.scale`` (ours: inside the
small-angle regime of eq. 12 yet far above the sensor steps).  ``low_height_m`` adds a descent
towards the ground and back.  ``gentle`` smooths every step through a 1.5 rad/s second-order filter
(almost no excitation above 2 rad/s: a record that cannot tell a delay from a lag).
``open_chirp`` (test stands): no setpoint; the axis command is :func:`open_loop_command`.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from .spec import FlightSpec

AMPLITUDE = {"roll": 0.12, "pitch": 0.12, "yaw": 0.4, "altitude": 0.4}
#: chirps: amplitude share and top frequency [Hz] per axis (the altitude loop is the slowest)
CHIRP_SHARE = {"roll": 1.0, "pitch": 1.0, "yaw": 1.0, "altitude": 0.6}
CHIRP_TOP_HZ = {"roll": 1.2, "pitch": 1.2, "yaw": 1.0, "altitude": 0.6}
_REF = {"roll": "ref_phi", "pitch": "ref_theta", "yaw": "ref_psi", "altitude": "ref_height"}
_STAND_AXIS = {"stand_roll": "roll", "stand_pitch": "pitch", "stand_yaw": "yaw",
               "stand_altitude": "altitude"}


def _steps(rng, t, t0, t1, amp, mean_hold=2.0):
    """Piecewise-constant random levels in [t0, t1): holds of 0.6..1.5 x mean_hold s, 30 % at zero."""
    out = np.zeros_like(t)
    s = t0
    while s < t1:
        hold = rng.uniform(0.6, 1.5) * mean_hold
        level = 0.0 if rng.random() < 0.3 else amp * rng.choice([-1, 1]) * rng.uniform(0.35, 1.0)
        out[(t >= s) & (t < min(s + hold, t1))] = level
        s += hold
    return out


def _chirp(rng, t, t0, t1, amp, f0=0.1, f1=1.2):
    """A linear chirp f0 -> f1 Hz over [t0, t1), tapered in and out over 1 s."""
    out = np.zeros_like(t)
    m = (t >= t0) & (t < t1)
    tau = t[m] - t0
    T = t1 - t0
    phase = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / T * tau ** 2)
    taper = np.clip(np.minimum(tau, T - tau) / 1.0, 0, 1)
    out[m] = amp * taper * np.sin(phase)
    return out


def _smooth(x, dt, w=1.5):
    """Two cascaded first-order filters at w rad/s (critically damped), from the first value."""
    a = np.exp(-w * dt)
    y = lfilter([1 - a], [1, -a], x - x[0]) + x[0]
    return lfilter([1 - a], [1, -a], y - y[0]) + y[0]


def _axes(spec: FlightSpec) -> tuple[str, ...]:
    if spec.kind != "flight":
        return (_STAND_AXIS[spec.kind],)
    return tuple(spec.maneuver.axes)


def references(spec: FlightSpec, t: np.ndarray) -> dict[str, np.ndarray]:
    """The four setpoints on the time base ``t`` (seeded by ``spec.seed``)."""
    man = spec.maneuver
    rng = np.random.default_rng([spec.seed, 1])
    refs = {k: np.zeros_like(t) for k in _REF.values()}
    refs["ref_height"][:] = man.base_height_m
    if man.style == "open_chirp":
        return refs
    axes = _axes(spec)
    if not axes:   # hover only
        return refs
    T = float(t[-1]) + (t[1] - t[0])
    start = 2.0
    single_end = start + 0.45 * (T - start) if len(axes) > 1 else T
    order = list(rng.permutation(len(axes)))
    seg = (single_end - start) / len(axes)
    style = man.style
    for j, i in enumerate(order):
        ax = axes[i]
        a0, a1 = start + j * seg, start + (j + 1) * seg
        amp = AMPLITUDE[ax] * man.scale
        kind = style if style in ("steps", "chirps", "gentle") else ("steps" if j % 2 == 0 else "chirps")
        hold = 2.5 if ax == "altitude" else 1.6
        if kind == "chirps":
            sig = _chirp(rng, t, a0, a1, amp * CHIRP_SHARE[ax], f1=CHIRP_TOP_HZ[ax])
        else:
            sig = _steps(rng, t, a0, a1, amp, hold)
        refs[_REF[ax]] += sig
    if len(axes) > 1:   # combined: every axis at once, steps then chirps (or one style only)
        mid = single_end + 0.5 * (T - single_end)
        for ax in axes:
            amp = AMPLITUDE[ax] * man.scale * 0.8
            if style in ("steps", "gentle"):
                hold = rng.uniform(2.5, 3.5) if ax == "altitude" else rng.uniform(1.5, 2.5)
                refs[_REF[ax]] += _steps(rng, t, single_end, T, amp, mean_hold=hold)
            elif style == "chirps":
                refs[_REF[ax]] += _chirp(rng, t, single_end, T, amp * CHIRP_SHARE[ax],
                                         f0=rng.uniform(0.05, 0.2),
                                         f1=CHIRP_TOP_HZ[ax] * rng.uniform(0.7, 1.2))
            else:
                refs[_REF[ax]] += _chirp(rng, t, single_end, mid, amp * CHIRP_SHARE[ax], f0=0.1,
                                         f1=CHIRP_TOP_HZ[ax] * rng.uniform(0.7, 1.2))
                refs[_REF[ax]] += _steps(rng, t, mid, T, amp)
    if man.low_height_m is not None and "altitude" in axes:
        # a slow descent towards the ground, held, and back (ground effect is felt there)
        dip = np.zeros_like(t)
        d0, d1 = start + 0.2 * (T - start), start + 0.35 * (T - start)
        dip[(t >= d0) & (t < d1)] = man.low_height_m - man.base_height_m
        e0, e1 = start + 0.75 * (T - start), start + 0.85 * (T - start)
        dip[(t >= e0) & (t < e1)] = man.low_height_m - man.base_height_m
        refs["ref_height"] = np.where(dip != 0, man.base_height_m + dip, refs["ref_height"])
    if style == "gentle":
        dt = float(t[1] - t[0])
        for k in refs:
            refs[k] = _smooth(refs[k], dt)
    return refs


#: open-loop stand chirp amplitude per axis command at scale 1 (ours: ~0.1 rad at 0.3 Hz)
OPEN_AMPLITUDE = {"roll": 0.003, "pitch": 0.003, "yaw": 0.04, "altitude": 0.01}


def open_loop_command(spec: FlightSpec, t: np.ndarray) -> np.ndarray:
    """The axis command of an open-loop stand chirp (0.3 -> 3 Hz, tapered), ``scale`` x amplitude."""
    rng = np.random.default_rng([spec.seed, 1])
    amp = OPEN_AMPLITUDE[_STAND_AXIS[spec.kind]] * spec.maneuver.scale
    T = float(t[-1])
    f0, f1 = rng.uniform(0.3, 0.5), 3.0
    # the command is the derivative of a tapered chirp over its frequency: its integral (the
    # free axis's rate) is then zero-mean, so the stand does not wander off
    y = _chirp(rng, t, 0.5, T, 1.0, f0=f0, f1=f1)
    f = f0 + (f1 - f0) * np.clip((t - 0.5) / (T - 0.5), 0, 1)
    return amp * np.gradient(y, t) / (2 * np.pi * f)
