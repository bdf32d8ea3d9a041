"""The three scipy.optimize solvers the diagnosis calls, without importing scipy.optimize.

Usage::

    from bench.diagnose import solvers

    res = solvers.minimize_bounded(f, lo, hi, xatol=1e-4)       # minimize_scalar(method="bounded")
    res = solvers.nelder_mead(f, simplex, xatol=1e-4, fatol=1e-6, maxfev=120)  # minimize("Nelder-Mead")
    root = solvers.brentq(f, a, b, xtol=1e-6)                   # scipy.optimize.brentq
    res.x, res.fun, res.nfev

``import scipy.optimize`` imports scipy.sparse, scipy.spatial (for its global optimisers), the
linear-programming solvers and more: 0.1-0.15 s here, a third of a short diagnosis's start-up
above the import floor (issue 18 item 4), for three functions -- the bounded Brent refinement
and the Nelder-Mead polish of the fits (:mod:`bench.diagnose.fit`) and Brent's root finder of
the profile intervals (:mod:`bench.diagnose.uncertainty`).  Each here is scipy's algorithm step
for step (scipy 1.11-1.17: ``_minimize_scalar_bounded``, ``_minimize_neldermead``, the C
``brentq``): the same floating-point operations in the same order, the same stopping tests, the
same evaluation count, so it evaluates the same points and returns scipy's bits
(tests/perf/test_perf_solvers.py compares the points evaluated, the results and a whole
diagnosis with scipy's functions patched back in).

Decisions
---------
Only what the diagnosis uses: the bounded search with an absolute tolerance (scipy's default
500 evaluations); Nelder-Mead from a given initial simplex, without bounds or callbacks, with the
standard coefficients (reflection 1, expansion 2, contraction and shrink 1/2); the root finder
with scipy's default relative tolerance (4 eps) and 100 iterations.  Errors are scipy's: a
``ValueError`` for bad bounds or a bracket without a sign change, a ``RuntimeError`` when the
root finder does not converge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

#: scipy's constants of the bounded search: sqrt of its machine epsilon, the golden section
SQRT_EPS = np.sqrt(2.2e-16)
GOLDEN = 0.5 * (3.0 - np.sqrt(5.0))
#: the root finder's relative tolerance (scipy's minimum and default) and iterations
BRENTQ_RTOL = 4 * np.finfo(float).eps
BRENTQ_MAXITER = 100


@dataclass(frozen=True)
class Result:
    """What a minimiser found: the argument ``x``, ``fun`` = f(x), evaluations ``nfev``."""

    x: Any
    fun: Any
    nfev: int


def minimize_bounded(fun: Callable[[float], float], lo: float, hi: float, *, xatol: float = 1e-5,
                     maxfev: int = 500) -> Result:
    """Minimise ``fun`` on ``[lo, hi]``: Brent's method (golden sections and parabolic steps),
    as ``scipy.optimize.minimize_scalar(fun, bounds=(lo, hi), method="bounded",
    options={"xatol": xatol})``.

    Parameters
    ----------
    fun : callable
        f(x) -> float.
    lo, hi : float
        Finite bounds, ``lo <= hi`` [x's unit].
    xatol : float
        Absolute tolerance on x [x's unit].
    maxfev : int
        Most evaluations.
    """
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if lo > hi:
        raise ValueError("The lower bound exceeds the upper bound.")
    a, b = lo, hi
    # xf: the best point so far, nfc the second best, fulc the previous second best
    fulc = a + GOLDEN * (b - a)
    nfc = xf = fulc
    rat = e = 0.0
    x = xf
    fx = fun(x)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = SQRT_EPS * np.abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while np.abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if np.abs(e) > tol1:  # a parabola through the three points, if it steps inside
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = np.abs(q)
            r = e
            e = rat
            if np.abs(p) < np.abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (np.sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = True
        if golden:
            e = a - xf if xf >= xm else b - xf
            rat = GOLDEN * e
        x = xf + (np.sign(rat) + (rat == 0)) * np.maximum(np.abs(rat), tol1)
        fu = fun(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = SQRT_EPS * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfev:
            break
    return Result(x=xf, fun=fx, nfev=num)


class _Exhausted(Exception):
    """The evaluation budget is spent."""


def nelder_mead(fun: Callable[[np.ndarray], float], simplex, *, xatol: float = 1e-4,
                fatol: float = 1e-4, maxfev: int | None = None) -> Result:
    """Minimise ``fun`` from the initial ``simplex`` (N + 1 vertices of N coordinates), as
    ``scipy.optimize.minimize(fun, simplex[0], method="Nelder-Mead",
    options={"initial_simplex": simplex, "xatol": ..., "fatol": ..., "maxfev": ...})``.

    Stops when every vertex is within ``xatol`` of the best in every coordinate and every value
    within ``fatol`` of the best one [fun's unit], or after ``maxfev`` evaluations (default
    200 N, and then also 200 N iterations).
    """
    sim = np.atleast_2d(simplex).copy()
    sim = np.asarray(sim, dtype=sim.dtype if np.issubdtype(sim.dtype, np.inexact) else np.float64)
    if sim.ndim != 2 or sim.shape[0] != sim.shape[1] + 1:
        raise ValueError("`initial_simplex` should be an array of shape (N+1,N)")
    n = sim.shape[1]
    maxiter = np.inf if maxfev is not None else n * 200
    maxfev = n * 200 if maxfev is None else maxfev
    calls = 0

    def f(x):
        nonlocal calls
        if calls >= maxfev:
            raise _Exhausted
        calls += 1
        fx = fun(np.copy(x))
        return fx if np.isscalar(fx) else np.asarray(fx).item()

    fsim = np.full((n + 1,), np.inf, dtype=float)
    try:
        for k in range(n + 1):
            fsim[k] = f(sim[k])
    except _Exhausted:
        pass
    finally:
        ind = np.argsort(fsim)
        sim, fsim = np.take(sim, ind, 0), np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim, sim = np.take(fsim, ind, 0), np.take(sim, ind, 0)
    iterations = 1
    while calls < maxfev and iterations < maxiter:
        try:
            if (np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol
                    and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol):
                break
            xbar = np.add.reduce(sim[:-1], 0) / n  # centroid of all but the worst
            xr = 2 * xbar - 1 * sim[-1]  # reflection
            fxr = f(xr)
            shrink = False
            if fxr < fsim[0]:
                xe = 3 * xbar - 2 * sim[-1]  # expansion
                fxe = f(xe)
                if fxe < fxr:
                    sim[-1], fsim[-1] = xe, fxe
                else:
                    sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-2]:
                sim[-1], fsim[-1] = xr, fxr
            else:
                if fxr < fsim[-1]:
                    xc = 1.5 * xbar - 0.5 * sim[-1]  # outside contraction
                    fxc = f(xc)
                    if fxc <= fxr:
                        sim[-1], fsim[-1] = xc, fxc
                    else:
                        shrink = True
                else:
                    xcc = 0.5 * xbar + 0.5 * sim[-1]  # inside contraction
                    fxcc = f(xcc)
                    if fxcc < fsim[-1]:
                        sim[-1], fsim[-1] = xcc, fxcc
                    else:
                        shrink = True
                if shrink:  # towards the best vertex
                    for j in range(1, n + 1):
                        sim[j] = sim[0] + 0.5 * (sim[j] - sim[0])
                        fsim[j] = f(sim[j])
            iterations += 1
        except _Exhausted:
            pass
        ind = np.argsort(fsim)
        sim, fsim = np.take(sim, ind, 0), np.take(fsim, ind, 0)
    return Result(x=sim[0], fun=np.min(fsim), nfev=calls)


def brentq(f: Callable[[float], float], a: float, b: float, *, xtol: float = 2e-12,
           rtol: float = BRENTQ_RTOL, maxiter: int = BRENTQ_MAXITER) -> float:
    """A root of ``f`` in ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs), as
    ``scipy.optimize.brentq(f, a, b, xtol=xtol)``: inverse quadratic and linear interpolation
    safeguarded by bisection, to ``xtol + rtol |x|`` [x's unit]."""
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < BRENTQ_RTOL:
        raise ValueError(f"rtol too small ({rtol:g} < {BRENTQ_RTOL:g})")

    def g(x: float) -> float:
        fx = f(x)
        if np.isnan(fx):
            raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
        return float(fx)

    # xcur: the best estimate, xpre the previous one, xblk the other end of the bracket
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = g(xpre), g(xcur)
    if fpre * fcur > 0:
        raise ValueError("f(a) and f(b) must have different signs")
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and (math.copysign(1.0, fpre) < 0) != (math.copysign(1.0, fcur) < 0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # linear interpolation
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # inverse quadratic interpolation
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            bound = abs(spre) if abs(spre) < 3 * abs(sbis) - delta else 3 * abs(sbis) - delta
            if 2 * abs(stry) < bound:  # a good short step
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = g(xcur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {xcur}")
