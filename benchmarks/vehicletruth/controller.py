"""The truth's flight controller (ours): cascaded attitude loops and an altitude loop.

    ctl = FlightController(dt=0.005, hover=0.4803, loops=("roll", "pitch", "yaw", "altitude"))
    f_t, tau_x, tau_y, tau_z = ctl.step(meas, ref)

Designed by us against the paper's linear models with the 60 ms delay (eq. 28-31, Sec. 3.1.5):

* roll/pitch: angle P (K_o = 2.0 1/s) -> rate PID on the gyro (K_p 0.035, K_i 0.05, K_d 0.002,
  derivative on the measurement filtered at 40 rad/s).  Inner loop 52 deg phase margin, 9.7 dB
  gain margin, crossover 6 rad/s; outer 68 deg, 11.9 dB; step settles in ~2.3 s, no overshoot.
* yaw: angle P (1.5 1/s) -> rate PID (0.25, 0.15, 0.006): inner 60 deg / 15 dB, outer 61 deg.
* altitude (no delay, eq. 31): PID on the height error (K_p 0.25, K_i 0.04, K_d 0.18, the
  derivative filtered at 15 rad/s) plus the nominal hover command, divided by cos(phi) cos(theta);
  the setpoint is prefiltered at 2 rad/s (so the derivative sees no step).  43 deg phase
  margin, 16 dB gain margin, crossover 3.9 rad/s; a step settles in ~2.6 s, 7 % overshoot.
* torque commands limited to +-0.25 and the collective to [0.15, 0.85] (the paper limits its
  commands to 0.5 and specifies efforts < 0.3, Table 5); integrators clamped (anti-windup).

The controller runs at the log rate and sees exactly what is logged (the quantised, held Euler
output, the noisy gyro and height), so the log carries every command it issued.
"""

from __future__ import annotations

import math

GAINS = {
    "roll": {"ko": 2.0, "kp": 0.035, "ki": 0.05, "kd": 0.002, "wd": 40.0, "imax": 0.1},
    "pitch": {"ko": 2.0, "kp": 0.035, "ki": 0.05, "kd": 0.002, "wd": 40.0, "imax": 0.1},
    "yaw": {"ko": 1.5, "kp": 0.25, "ki": 0.15, "kd": 0.006, "wd": 40.0, "imax": 0.1},
    "altitude": {"kp": 0.25, "ki": 0.04, "kd": 0.18, "wd": 15.0, "wref": 2.0, "imax": 0.15},
}
TORQUE_LIMIT = 0.25
COLLECTIVE_LIMITS = (0.15, 0.85)
RATE_REF_LIMIT = 3.0   # rad/s


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class _RateLoop:
    """Angle P -> rate PID with derivative on the filtered measured rate."""

    def __init__(self, g: dict, dt: float):
        self.g, self.dt = g, dt
        self.i = 0.0
        self.rf = None
        self.a = math.exp(-g["wd"] * dt)

    def step(self, angle_err: float, rate: float) -> float:
        g = self.g
        rref = max(-RATE_REF_LIMIT, min(RATE_REF_LIMIT, g["ko"] * angle_err))
        e = rref - rate
        if self.rf is None:
            self.rf = rate
        prev = self.rf
        self.rf = self.a * self.rf + (1 - self.a) * rate
        d = -(self.rf - prev) / self.dt
        u = g["kp"] * e + self.i + g["kd"] * d
        if abs(u) < TORQUE_LIMIT:   # integrate only while unsaturated (anti-windup)
            self.i = max(-g["imax"], min(g["imax"], self.i + g["ki"] * e * self.dt))
        return max(-TORQUE_LIMIT, min(TORQUE_LIMIT, u))


class _AltitudeLoop:
    def __init__(self, g: dict, dt: float, hover: float):
        self.g, self.dt, self.hover = g, dt, hover
        self.i = 0.0
        self.href = None
        self.ef = None
        self.ar = math.exp(-g["wref"] * dt)
        self.ad = math.exp(-g["wd"] * dt)

    def step(self, ref: float, h: float, phi: float, theta: float) -> float:
        g = self.g
        if self.href is None:
            self.href, self.ef = ref, ref - h
        self.href = self.ar * self.href + (1 - self.ar) * ref
        e = self.href - h
        prev = self.ef
        self.ef = self.ad * self.ef + (1 - self.ad) * e
        de = (self.ef - prev) / self.dt
        u = self.hover + g["kp"] * e + self.i + g["kd"] * de
        tilt = max(0.5, math.cos(phi) * math.cos(theta))
        lo, hi = COLLECTIVE_LIMITS
        f = u / tilt
        if lo < f < hi:
            self.i = max(-g["imax"], min(g["imax"], self.i + g["ki"] * e * self.dt))
        return max(lo, min(hi, f))


class FlightController:
    """Closed-loop commands (f_t, tau_x, tau_y, tau_z) from the measurements, one call per tick.

    loops: which loops are closed (a test stand closes only its axis; the rest hold trim: the
    hover collective and zero torque).
    """

    def __init__(self, dt: float, hover: float, loops=("roll", "pitch", "yaw", "altitude")):
        self.loops = set(loops)
        self.hover = hover
        self.roll = _RateLoop(GAINS["roll"], dt)
        self.pitch = _RateLoop(GAINS["pitch"], dt)
        self.yaw = _RateLoop(GAINS["yaw"], dt)
        self.alt = _AltitudeLoop(GAINS["altitude"], dt, hover)

    def step(self, phi, theta, psi, p, q, r, h, rphi, rtheta, rpsi, rh):
        L = self.loops
        tx = self.roll.step(rphi - phi, p) if "roll" in L else 0.0
        ty = self.pitch.step(rtheta - theta, q) if "pitch" in L else 0.0
        tz = self.yaw.step(_wrap(rpsi - psi), r) if "yaw" in L else 0.0
        f = self.alt.step(rh, h, phi, theta) if "altitude" in L else self.hover
        return f, tx, ty, tz
