"""Cascade lead-lag compensators (paper Fig. 7 structure, eq. 32-35).

Usage: ``CascadeCompensator("controller", inner={"gain": 0.02, "zeros": [-5.0], "poles":
[-50.0]}, outer={"gain": 4.0, "zeros": [], "poles": []}, axis="roll")`` (zeros and poles in rad/s);
usually built from a controller file (``controllers/roll_leadlag.yaml``).

``rate_ref = C_o(s) (r - angle)``, ``cmd = C_i(s) (rate_ref - rate)``.  Each continuous C(s) is
discretised at ``rate_hz`` with python-control's ``c2d`` (default Tustin: it keeps a stable
continuous compensator stable and maps its integrator to z = 1) and run as a discrete
state-space recursion.  The discretisation is kept in the gains cache
(:mod:`bench.control.gains_cache`): a run of a compensator designed before does not import
python-control.  The altitude compensator is ours (the paper shows one in Fig. 42 but
gives no equation), designed to the Table 5 height row.

Anti-windup (clamping): while ``cmd`` is at its limit and the inner error would push it further,
the inner compensator's state is frozen (its integrator stops).
"""

from __future__ import annotations

import math

import numpy as np

from bench.control.base import RateBlock
from bench.control.gains_cache import cached
from bench.cosim.block import Port
from bench.errors import ConfigError


def zpk_tf(spec: dict):
    """Continuous ``control.TransferFunction`` of ``{gain, zeros, poles}`` (rad/s)."""
    import control

    z = np.asarray(spec.get("zeros", ()), float)
    p = np.asarray(spec.get("poles", ()), float)
    if z.size > p.size:
        raise ConfigError(f"compensator: improper, {z.size} zeros and {p.size} poles")
    num = float(spec["gain"]) * np.poly(z) if z.size else np.array([float(spec["gain"])])
    den = np.poly(p) if p.size else np.array([1.0])
    return control.tf(num, den)


def discretize(spec: dict, h: float, method: str):
    """Discrete (A, B, C, D) of the ``{gain, zeros, poles}`` C(s) at step ``h`` [s] (cached c2d)."""
    def c2d():
        import control

        tf = zpk_tf(spec)
        # the matched pole-zero map is defined on a transfer function only (python-control
        # refuses it on a state-space system): map the poles and zeros, then realise
        sysd = control.ss(control.c2d(tf, h, method="matched")) if method == "matched" \
            else control.c2d(control.ss(tf), h, method=method)
        return tuple(np.asarray(m, float) for m in (sysd.A, sysd.B, sysd.C, sysd.D))

    roots = [np.asarray(spec.get(k, ()), float) for k in ("zeros", "poles")]
    if roots[0].size > roots[1].size:  # checked before the cache: an improper C(s) has no entry
        zpk_tf(spec)
    if method == "matched" and np.any(roots[1] == 0):  # the controller file refuses it at load
        raise ConfigError("method: matched keeps the DC gain, which a compensator with a pole at "
                          "s = 0 does not have; use tustin or zoh for it")
    return cached("c2d", (float(spec["gain"]), *roots, float(h), method), c2d,
                  libraries=("control",))


class _DiscreteSS:
    """x[k+1] = A x + B e, v = C x + D e (SISO)."""

    def __init__(self, spec: dict, h: float, method: str):
        A, B, C, D = discretize(spec, h, method)
        self.A = A
        self.B = B[:, 0]
        self.C = C[0]
        self.D = float(D[0, 0])
        self.x = np.zeros(self.A.shape[0])

    def out(self, e: float) -> float:
        return float(self.C @ self.x) + self.D * e

    def update(self, e: float) -> None:
        self.x = self.A @ self.x + self.B * e


class CascadeCompensator(RateBlock):
    """Cascade of two continuous compensators, discretised at ``rate_hz``.

    Parameters
    ----------
    name : str
    inner, outer : dict
        ``{gain, zeros, poles}`` of C_i(s) and C_o(s) [rad/s].
    axis : {"roll", "pitch", "yaw", "altitude"}
        Port names/units (altitude: height, climb_rate [m, m/s]).
    limit : float
        Limit of the command around ``offset`` [1, normalised] (0.5).
    offset : float
        Added to the limited command [1] (altitude: the hover command, eq. 13).
    rate_limit : float
        Limit of the rate reference [rad/s; altitude m/s] (ours; ``inf`` = none).
    method : {"tustin", "zoh", "matched"}
        Discretisation of each C(s).

    Ports
    -----
    inputs ref, angle, rate (altitude: ref, height, climb_rate); outputs cmd [1], rate_ref.
    """

    def __init__(self, name: str, *, inner: dict, outer: dict, axis: str = "roll",
                 limit: float = 0.5, offset: float = 0.0, rate_limit: float = math.inf,
                 method: str = "tustin", rate_hz: float = 100.0, step_s: float | None = None):
        if axis == "altitude":
            a, r = ("height", "m"), ("climb_rate", "m/s")
        elif axis in ("roll", "pitch", "yaw"):
            a, r = ("angle", "rad"), ("rate", "rad/s")
        else:
            raise ConfigError(f"axis: expected roll, pitch, yaw or altitude, got {axis!r}")
        self.inputs = (Port("ref", a[1]), Port(*a), Port(*r))
        self.outputs = (Port("cmd", "1"), Port("rate_ref", r[1]))
        super().__init__(name, rate_hz=rate_hz, step_s=step_s)
        if method not in ("tustin", "zoh", "matched"):
            raise ConfigError(f"method: expected tustin, zoh or matched, got {method!r}")
        self._specs = (dict(inner), dict(outer))
        self.Ci = _DiscreteSS(inner, self.h, method)
        self.Co = _DiscreteSS(outer, self.h, method)
        self.limit, self.offset, self.rate_limit = float(limit), float(offset), float(rate_limit)
        self._e = np.zeros(2)
        self._v = 0.0

    def initialize(self, t0: float) -> None:
        self.Ci.x[:] = 0.0
        self.Co.x[:] = 0.0

    def _eval(self):
        r, a, w = self.u
        eo = r - a
        w_ref = min(max(self.Co.out(eo), -self.rate_limit), self.rate_limit)
        ei = w_ref - w
        v = self.Ci.out(ei)
        return eo, ei, w_ref, v

    def output(self, t: float) -> None:
        _, _, w_ref, v = self._eval()
        self.y[0] = self.offset + min(max(v, -self.limit), self.limit)
        self.y[1] = w_ref

    def update(self) -> None:
        eo, ei, _, v = self._eval()
        self.Co.update(eo)
        # clamping: freeze the inner state while saturated and the error pushes further out
        if (v >= self.limit and ei > 0) or (v <= -self.limit and ei < 0):
            return
        self.Ci.update(ei)

    def transfer_function(self):
        """C(s) with cmd = -C(s) angle for r = 0: C_i(s) (C_o(s) + s) (for margins)."""
        import control

        Ci_tf, Co_tf = (zpk_tf(spec) for spec in self._specs)
        return Ci_tf * (Co_tf + control.tf("s"))
