"""Cascade PID (paper Fig. 7; gains Tables 6 and 7).

Usage: ``CascadePID("controller", inner={"kp": 0.05, "ki": 0.0, "kd": 0.0}, outer={"kp": 4.0,
"ki": 0.0, "kd": 0.0}, rate_hz=100)`` (gains per rad and per rad/s of error); usually built from
a controller file (``controllers/roll_pid.yaml``).

Outer loop: angle error -> rate reference.  Inner loop: rate error -> normalised command.  Each
loop is a discrete PID at ``rate_hz``:

* P on the error, I on the error (forward Euler sum), D on the *measurement* (no derivative kick
  on reference steps), through a first-order filter of time constant
  ``tau = 1 / (2 pi derivative_cutoff_hz)`` discretised by backward Euler:
  ``d[k] = (tau d[k-1] + (m[k] - m[k-1])) / (tau + h)`` (stable for any h, unity DC slope).
  The cut-off is ours (the paper gives none): 20 Hz, below the 50 Hz Nyquist of 100 Hz.
* Anti-windup by clamping (conditional integration): while the loop's output is at its limit,
  the integral is frozen whenever the error would drive the output further into the limit.
  The inner output is limited to +-``limit`` (0.5, Sec. 3.3.1); the outer output (rate
  reference) to +-``rate_limit`` [rad/s] (ours, default unlimited).
"""

from __future__ import annotations

import math

from bench.control.base import RateBlock
from bench.cosim.block import Port
from bench.errors import ConfigError


class PID:
    """One discrete PID loop with derivative on measurement and clamping anti-windup.

    Parameters
    ----------
    kp, ki, kd : float
        Gains (ki in 1/s, kd in s).
    h : float
        Sample period [s].
    tau : float
        Derivative filter time constant [s] (0: unfiltered backward difference).
    limit : float
        Output limit [unit of the output] (symmetric; ``inf`` for none).
    """

    def __init__(self, kp: float, ki: float, kd: float, *, h: float, tau: float,
                 limit: float = math.inf):
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.h, self.tau, self.limit = float(h), float(tau), float(limit)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: no integral, no derivative history."""
        self.i = 0.0          # integral term (already multiplied by ki)
        self.d = 0.0          # filtered derivative of the measurement
        self.m_prev = None    # previous measurement
        self.v = 0.0          # unlimited output at the last evaluation
        self._d_now = 0.0

    def output(self, e: float, m: float) -> float:
        """Output for error ``e`` and measurement ``m`` at the current sample (state unchanged)."""
        if self.m_prev is None:
            self._d_now = 0.0
        else:
            self._d_now = (self.tau * self.d + (m - self.m_prev)) / (self.tau + self.h)
        v = self.kp * e + self.i - self.kd * self._d_now
        self.v = v
        return min(max(v, -self.limit), self.limit)

    def update(self, e: float, m: float) -> None:
        """Advance the state by one sample (call after :meth:`output` with the same inputs)."""
        self.d, self.m_prev = self._d_now, m
        di = self.ki * self.h * e
        if (self.v >= self.limit and di > 0) or (self.v <= -self.limit and di < 0):
            return  # clamping: do not integrate further into saturation
        self.i += di


class CascadePID(RateBlock):
    """Cascade PID attitude controller (Fig. 7).

    Parameters
    ----------
    name : str
    inner, outer : dict
        ``{kp, ki, kd}`` of the rate loop and of the angle loop (Tables 6, 7).
    limit : float
        Command limit [1, normalised] (0.5, Sec. 3.3.1).
    rate_limit : float
        Limit of the outer loop's rate reference [rad/s] (ours; ``inf`` = none).
    derivative_cutoff_hz : float
        First-order derivative filter cut-off [Hz] (ours, 20 Hz).
    rate_hz, step_s : see :class:`~bench.control.base.RateBlock`.

    Ports
    -----
    inputs ref [rad], angle [rad], rate [rad/s]; outputs cmd [1], rate_ref [rad/s].
    """

    inputs = (Port("ref", "rad"), Port("angle", "rad"), Port("rate", "rad/s"))
    outputs = (Port("cmd", "1", "normalised torque command"),
               Port("rate_ref", "rad/s", "outer loop output"))

    def __init__(self, name: str, *, inner: dict, outer: dict, limit: float = 0.5,
                 rate_limit: float = math.inf, derivative_cutoff_hz: float = 20.0,
                 rate_hz: float = 100.0, step_s: float | None = None):
        super().__init__(name, rate_hz=rate_hz, step_s=step_s)
        if not derivative_cutoff_hz > 0:
            raise ConfigError(f"derivative_cutoff_hz: expected > 0, got {derivative_cutoff_hz!r}")
        tau = 1.0 / (2 * math.pi * derivative_cutoff_hz)
        self.tau = tau

        def loop(g, which, lim):
            unknown = set(g) - {"kp", "ki", "kd"}
            if unknown:
                raise ConfigError(f"{which}: unknown gain {sorted(unknown)[0]!r}; gains: kp, ki, kd")
            return PID(g.get("kp", 0.0), g.get("ki", 0.0), g.get("kd", 0.0), h=self.h, tau=tau,
                       limit=lim)

        self.inner = loop(dict(inner), "inner", float(limit))
        self.outer = loop(dict(outer), "outer", float(rate_limit))
        self.limit = float(limit)

    def initialize(self, t0: float) -> None:
        self.inner.reset()
        self.outer.reset()

    def output(self, t: float) -> None:
        r, angle, rate = self.u
        w_ref = self.outer.output(r - angle, angle)
        self.y[1] = w_ref
        self.y[0] = self.inner.output(w_ref - rate, rate)

    def update(self) -> None:
        r, angle, rate = self.u
        # recompute the outputs from the held inputs: the contract lets output() run twice
        w_ref = self.outer.output(r - angle, angle)
        self.inner.output(w_ref - rate, rate)
        self.outer.update(r - angle, angle)
        self.inner.update(w_ref - rate, rate)

    def transfer_function(self):
        """C(s) with u = -C(s) angle for r = 0 (for loop margins; the filter included)."""
        import control

        s = control.tf("s")
        F = 1 / (self.tau * s + 1)
        o, i = self.outer, self.inner
        Co = o.kp + (o.ki / s if o.ki else 0) + o.kd * s * F
        Ci = i.kp + (i.ki / s if i.ki else 0)
        return Ci * (Co + s) + i.kd * s * F * s


def pid_tf(inner: dict, outer: dict, derivative_cutoff_hz: float = 20.0):
    """:meth:`CascadePID.transfer_function` without building a block."""
    blk = CascadePID("_", inner=inner, outer=outer, derivative_cutoff_hz=derivative_cutoff_hz)
    return blk.transfer_function()

