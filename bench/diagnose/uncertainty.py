"""How well the record pins down each found parameter: profile-likelihood 95 % intervals.

For effect ``name`` of a fitted set, the profile cost ``P(v) = min over the other members of
SSE(v, others)`` rises from the optimum; with Gaussian residuals of variance ``s2`` the 95 %
interval is where ``P(v) - SSE_min < 3.84 s2`` (chi-square, one degree of freedom; Wilks).
A profile, not a curvature: delay and lag trade off against each other, so a conditional
interval (the other held fixed) would be far too narrow, and the costs of limits and
quantisers are not quadratic.  ``s2`` is the best set's SSE per sample, inflated by
``N / n_eff`` when the residual is correlated (the AR(1) effective sample size the selection
used), so a misfit the catalogue cannot express widens the interval instead of being ignored.
"""

from __future__ import annotations

import numpy as np

from bench.diagnose import solvers
from bench.diagnose.fit import Coord, fit_one
from bench.diagnose.replay import Replay

CHI2_95_1DOF = 3.841458820694124  # scipy.stats.chi2.ppf(0.95, 1)


def profile_interval(r: Replay, params: dict[str, float], sse: float, name: str,
                     coords: dict[str, Coord], *, n_eff: float | None = None) -> tuple[float, float]:
    """95 % profile interval of ``params[name]`` [the parameter's unit].

    Parameters
    ----------
    r : Replay
    params : dict
        The fitted set (``name`` and at most one other member, as the selection fits), at its
        optimum.
    sse : float
        Its SSE (weighted, as :meth:`Replay.sse`).
    name : str
        The member whose interval is wanted.
    coords : dict
        Search coordinates (:func:`bench.diagnose.fit.coordinates`); an interval that reaches
        the end of the search range stops there.
    n_eff : float, optional
        Effective sample size (default: all samples).

    Returns
    -------
    (low, high) : tuple of float
        Ordered parameter values.
    """
    c = coords[name]
    others = [k for k in params if k != name]
    s2 = sse / (n_eff or r.n_samples)
    level = sse + CHI2_95_1DOF * s2

    def cost(z: float) -> float:
        base = {**params, name: c.value(z)}
        if not others:
            return r.sse(base)
        f = fit_one(r, others[0], coords, base={k: v for k, v in base.items() if k != others[0]},
                    start=params[others[0]], local=True)
        return f.sse

    z0 = float(np.clip(c.z(params[name]), c.lo, c.hi))
    step = (c.hi - c.lo) / (c.grid_n - 1) / 4.0
    ends = []
    for sign in (-1.0, 1.0):
        z_in, z = z0, z0
        while True:
            z_next = float(np.clip(z + sign * step, c.lo, c.hi))
            if z_next == z:  # the search range ends inside the interval
                ends.append(z)
                break
            z = z_next
            if cost(z) > level:
                a, b = min(z_in, z), max(z_in, z)
                if (cost(a) - level) * (cost(b) - level) < 0:
                    ends.append(solvers.brentq(lambda q: cost(q) - level, a, b, xtol=1e-3 * step))
                else:  # a jagged (quantiser) cost re-crossed inside the step: keep the outer end
                    ends.append(z)
                break
            z_in = z
            step *= 1.5  # walk out faster on flat profiles
        step = (c.hi - c.lo) / (c.grid_n - 1) / 4.0
    lo, hi = sorted(c.value(z) for z in ends)
    return lo, hi
