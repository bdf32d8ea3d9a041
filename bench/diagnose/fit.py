"""Fit effect parameters by re-simulation (output error), alone and jointly.

Each effect's parameter is searched in a coordinate that makes the cost well-scaled (log for
cutoffs, rates and gains; fractions of the input's range for widths and limits): a coarse grid
first (cost surfaces of limits and quantisers are flat or jagged, and a delay's has side
minima), then a bounded Brent refinement around the best grid point.  Pairs are fitted jointly
-- coordinate passes from the single-effect optima, then Nelder-Mead on both -- so a delay
cannot absorb an unmodelled lag (mismatch_methods.md: a delay-only fit reports ~109 ms for a
60 ms delay + 15 rad/s lag).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.diagnose import solvers  # scipy.optimize's, without its 0.1-0.15 s import
from bench.diagnose.replay import Replay

#: an estimate this close to a search bound (fraction of the range) does not fit (ours: "the
#: motor pole is at 4.6 rad/s" on its 0.3 bound was a catch-all, not a finding)
BOUND_MARGIN = 0.02


@dataclass(frozen=True)
class Coord:
    """Search coordinate of one effect: ``value = to_value(z)`` for ``z`` in ``[lo, hi]``."""

    lo: float
    hi: float
    log: bool
    scale: float
    grid_n: int
    smooth: bool = True  # Brent refinement makes sense
    #: whether each end is physical (an estimate may sit there: a delay of 0, a limit never
    #: reached) or only where the search stops (an estimate there does not fit)
    physical: tuple = (False, False)

    def value(self, z: float) -> float:
        return float(np.exp(z) if self.log else z * self.scale)

    def z(self, value: float) -> float:
        return float(np.log(value) if self.log else value / self.scale)

    def grid(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.grid_n)

    def at_bound(self, value: float) -> bool:
        """An estimate within :data:`BOUND_MARGIN` of a search (not physical) end."""
        if self.log and not np.isfinite(value):
            return False
        z = self.z(value) if value > 0 or not self.log else -np.inf
        m = BOUND_MARGIN * (self.hi - self.lo)
        return bool((not self.physical[0] and z <= self.lo + m)
                    or (not self.physical[1] and z >= self.hi - m))


def coordinates(r: Replay) -> dict[str, Coord]:
    """Search ranges from the record (ours; wide enough for the paper's vehicle and rigs)."""
    u = r.u
    us = float(np.percentile(np.abs(u - np.median(u)), 99)) or r.u_max
    span = float(np.percentile(u, 99.5) - np.percentile(u, 0.5)) or us
    h = r.h
    acc = _accel_scale(r)
    du = r.du_max
    S, LO, HI = (False, False), (True, False), (False, True)
    return {
        "input_delay": Coord(0.0, 0.3 / 0.005, False, 0.005, int(0.3 / min(h, 0.005)) + 1,
                             physical=LO),
        # a lag at the fastest end is no lag the record can show
        "actuator_lag": Coord(np.log(0.5), np.log(min(2000.0, 2.0 / h)), True, 1.0, 31,
                              physical=HI),
        # a limit at the command's peak never engages
        "saturation": Coord(0.05, 1.0, False, r.u_max, 39, physical=HI),
        "rate_limit": Coord(np.log(0.02 * du), np.log(du), True, 1.0, 21, physical=HI),
        "deadzone": Coord(0.0, 0.5, False, us, 41, physical=LO),
        # a compensated bias shifts the whole command (its median sits at -bias), so the range
        # is the input's full magnitude, not its excursion about the median
        "input_bias": Coord(-1.0, 1.0, False, r.u_max, 41, physical=S),
        "gain_error": Coord(np.log(0.2), np.log(5.0), True, 1.0, 25, physical=S),
        "viscous_damping": Coord(0.0, 40.0, False, 1.0, 41, physical=LO),
        # log-spaced and fine: with sticking the cost has a narrow valley (+-10 % of the level)
        "coulomb_friction": Coord(np.log(1e-3 * acc), np.log(acc), True, 1.0, 31, physical=LO),
        "backlash": Coord(0.0, 1.0, False, span, 41, physical=LO),
        "quantization": Coord(0.0, 0.5, False, r.u_max, 201, smooth=False, physical=LO),
        "pole_error": Coord(np.log(0.3), np.log(3.0), True, 1.0, 25, physical=S),
    }


def _accel_scale(r: Replay) -> float:
    """Typical |angular acceleration| of the nominal prediction (friction search range)."""
    try:
        yhat = r.prediction({})[0]
    except Exception:  # pragma: no cover - defensive: degenerate record
        return 1.0
    d = yhat if r.model.order < 2 else np.gradient(yhat, r.h)
    a = np.gradient(d, r.h)
    return float(np.percentile(np.abs(a), 95)) or 1.0


@dataclass
class Fit:
    """A fitted effect set."""

    params: dict[str, float]
    sse: float
    n_eval: int


def _cost(r: Replay, base: dict, name: str, c: Coord, rows, z: float) -> float:
    p = dict(base)
    p[name] = c.value(z)
    return r.sse(p, rows)


def fit_one(r: Replay, name: str, coords: dict[str, Coord], *, base: dict | None = None,
            rows=None, start: float | None = None, local: bool = False) -> Fit:
    """Fit effect ``name`` alone (others fixed in ``base``).

    ``local`` refines around ``start`` only (held-out refits start from the full-data optimum).
    """
    base = dict(base or {})
    c = coords[name]
    n = 0
    if local and start is not None:
        z0 = c.z(start) if not (c.log and not np.isfinite(start)) else c.hi
        w = (c.hi - c.lo) / (c.grid_n - 1)
        zs = np.clip(z0 + w * np.linspace(-2, 2, 5), c.lo, c.hi)
    else:
        zs = c.grid()
    costs = np.array([_cost(r, base, name, c, rows, z) for z in zs])
    n += len(zs)
    i = int(np.argmin(costs))
    zb, cb = float(zs[i]), float(costs[i])
    if c.smooth and len(zs) > 2:
        lo = zs[max(i - 1, 0)]
        hi = zs[min(i + 1, len(zs) - 1)]
        if hi > lo:
            res = solvers.minimize_bounded(lambda z: _cost(r, base, name, c, rows, z), lo, hi,
                                           xatol=1e-4 * (c.hi - c.lo))
            n += res.nfev
            if res.fun < cb:
                zb, cb = float(res.x), float(res.fun)
    elif not c.smooth and len(zs) > 2:  # jagged: zoom in with finer grids around the best point
        # three zooms of 20x: a quantiser's step must be found to ~1e-6 of its range, or a
        # second effect (a 0.08 % gain error) gets "support" by realigning the rounding levels
        half = float(zs[1] - zs[0])
        for _ in range(3):
            fine = np.linspace(max(zb - half, c.lo), min(zb + half, c.hi), 21)
            fc = np.array([_cost(r, base, name, c, rows, z) for z in fine])
            n += fine.size
            j = int(np.argmin(fc))
            if fc[j] < cb:
                zb, cb = float(fine[j]), float(fc[j])
            half = float(fine[1] - fine[0])
    base[name] = c.value(zb)
    return Fit(base, cb, n)


def fit_set(r: Replay, names: tuple[str, ...], coords: dict[str, Coord], *,
            start: dict[str, float], rows=None, passes: int = 2, local: bool = False) -> Fit:
    """Fit several effects jointly: coordinate passes, then Nelder-Mead on all of them."""
    params = {k: start[k] for k in names}
    n = 0
    sse = r.sse(params, rows)
    for i in range(passes):
        for name in names:
            others = {k: v for k, v in params.items() if k != name}
            # first pass searches each parameter's whole range; later ones refine locally
            f = fit_one(r, name, coords, base=others, rows=rows, start=params[name],
                        local=local or i > 0)
            n += f.n_eval
            if f.sse <= sse:
                params, sse = f.params, f.sse
    # joint polish: the coordinate passes zig-zag on correlated pairs (delay vs lag)
    cs = [coords[k] for k in names]

    def z_of(k, c):
        v = params[k]
        if c.log and not np.isfinite(v):
            return c.hi
        return float(np.clip(c.z(v), c.lo, c.hi))

    z0 = np.array([z_of(k, c) for k, c in zip(names, cs)])

    def cost(z):
        z = np.clip(z, [c.lo for c in cs], [c.hi for c in cs])
        return r.sse({k: c.value(zi) for k, c, zi in zip(names, cs, z)}, rows)

    if all(c.smooth for c in cs):
        step = np.array([(c.hi - c.lo) / (c.grid_n - 1) for c in cs])
        simplex = np.vstack([z0] + [z0 + np.diag(step)[i] for i in range(len(cs))])
        res = solvers.nelder_mead(cost, simplex, xatol=1e-4, fatol=1e-6 * sse, maxfev=120)
        n += res.nfev
        if res.fun < sse:
            z = np.clip(res.x, [c.lo for c in cs], [c.hi for c in cs])
            params = {k: c.value(zi) for k, c, zi in zip(names, cs, z)}
            sse = float(res.fun)
    return Fit(params, sse, n)
