"""Moments of inertia from pendulum swings (Hong et al. 2023, Sec. 2.3 and 3.1.2).

Usage: ``fit_pendulum(lengths_m, periods_s, mass_kg=1.789).inertia_kg_m2`` (I_xx or I_yy);
``fit_bifilar(lengths_m, periods_s, mass_kg=1.789, spacing_m=0.3).inertia_kg_m2`` (I_zz).

* Simple (compound) pendulum, eq. (20), for I_xx and I_yy: the vehicle hangs at a distance
  Δd + d₀ below the pivot (Δd measured, d₀ — fixing point to centre of gravity — unknown)::

      T² = (mΔd² + 2md₀Δd + I + md₀²) / (mg/(4π²) · (Δd + d₀))

  Nonlinear in d₀, so I and d₀ are found together by ``scipy.optimize.least_squares`` on the T²
  residuals (the paper fits eq. (20) "using the least square approximation").
* Bifilar pendulum, eq. (21), for I_zz: two wires of length Δh + h₀ spaced D apart::

      T² = 16π² I_zz / (m g D²) · (Δh + h₀)

  Linear in Δh: slope and intercept by linear least squares give I_zz and h₀. The paper does not
  give D (docs/design.md), so the user passes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.sysid.fit import as_series, r2_score, require_varying, same_length


@dataclass(frozen=True)
class InertiaFit:
    """Result of a pendulum fit.

    Attributes
    ----------
    inertia_kg_m2 : float
        Moment of inertia about the swing axis through the centre of gravity [kg·m²].
    offset_m : float
        d₀ (simple) or h₀ (bifilar) [m].
    r2 : float
        Coefficient of determination of the T² fit.
    lengths_m, periods_s : ndarray
        The data the fit used (for plots).
    """

    inertia_kg_m2: float
    offset_m: float
    r2: float
    lengths_m: np.ndarray
    periods_s: np.ndarray

    def t2_model(self, lengths_m: np.ndarray, *, mass_kg: float, gravity_m_s2: float,
                 kind: str, spacing_m: float | None = None) -> np.ndarray:
        """Fitted T² [s²] at ``lengths_m`` (eq. 20 or 21)."""
        if kind == "bifilar":
            return _t2_bifilar(lengths_m, self.inertia_kg_m2, self.offset_m, mass_kg,
                               gravity_m_s2, spacing_m)
        return _t2_simple(lengths_m, self.inertia_kg_m2, self.offset_m, mass_kg, gravity_m_s2)


def _t2_simple(dd, inertia, d0, m, g):
    # eq. (20), written term by term as printed
    num = m * dd ** 2 + 2 * m * d0 * dd + inertia + m * d0 ** 2
    return num / (m * g / (4 * np.pi ** 2) * (dd + d0))


def _t2_bifilar(dh, inertia, h0, m, g, spacing):
    return 16 * np.pi ** 2 * inertia / (m * g * spacing ** 2) * (dh + h0)  # eq. (21)


def _check(lengths, periods, mass_kg, source):
    L = as_series(lengths, "length", min_points=3, source=source)
    T = as_series(periods, "period", min_points=3, source=source)
    same_length(("length", L), ("period", T), source=source)
    require_varying(L, "length", source=source)
    if np.any(T <= 0):
        raise DataError(f"{source + ': ' if source else ''}period: expected positive seconds, "
                        f"got {T[T <= 0][0]:g}")
    if not mass_kg > 0:
        raise DataError(f"mass: expected a positive mass in kg, got {mass_kg!r}")
    return L, T


def fit_pendulum(lengths_m, periods_s, *, mass_kg: float, gravity_m_s2: float = 9.81,
                 source: str = "") -> InertiaFit:
    """Fit I (I_xx or I_yy) and d₀ of eq. (20) to measured swing periods.

    Parameters
    ----------
    lengths_m : array_like, shape (n,)
        Δd, wire length from the pivot to the vehicle's fixing point [m], n ≥ 3, not all equal.
    periods_s : array_like, shape (n,)
        Swing period T at each length [s].
    mass_kg : float
        Vehicle mass m [kg].
    gravity_m_s2 : float
        g [m/s²].

    Raises
    ------
    DataError
        Fewer than 3 points, all lengths equal, NaN, non-positive period or mass, or no physical fit.
    """
    from scipy.optimize import least_squares

    L, T = _check(lengths_m, periods_s, mass_kg, source)
    m, g = float(mass_kg), float(gravity_m_s2)
    t2 = T ** 2
    # For a given d0 the model is linear in I: (T² g/4π²)(Δd + d0) = (Δd + d0)² + I/m. A grid over
    # d0 with I from that linear fit gives a starting point without guessing the vehicle's size.
    lo = -float(np.min(L)) + 1e-4  # the CoG must stay below the pivot: Δd + d0 > 0
    best = None
    for d0 in lo + np.geomspace(1e-4, 10 * float(np.max(L)) + 1.0, 200):
        ell = L + d0
        inertia = m * float(np.mean(t2 * g / (4 * np.pi ** 2) * ell - ell ** 2))
        if inertia <= 0:
            continue
        cost = float(np.sum((_t2_simple(L, inertia, d0, m, g) - t2) ** 2))
        if best is None or cost < best[0]:
            best = (cost, inertia, d0)
    if best is None:
        raise DataError(f"{source + ': ' if source else ''}pendulum: the periods fit no positive "
                        f"inertia for mass {m:g} kg (check the units: metres and seconds)")
    sol = least_squares(lambda p: _t2_simple(L, p[0], p[1], m, g) - t2, x0=[best[1], best[2]],
                        bounds=([0.0, lo], [np.inf, np.inf]), x_scale="jac")
    inertia, d0 = (float(v) for v in sol.x)
    r2 = r2_score(t2, _t2_simple(L, inertia, d0, m, g))
    return InertiaFit(inertia, d0, r2, L, T)


def fit_bifilar(lengths_m, periods_s, *, mass_kg: float, spacing_m: float,
                gravity_m_s2: float = 9.81, source: str = "") -> InertiaFit:
    """Fit I_zz and h₀ of eq. (21) to measured twist periods.

    Parameters
    ----------
    lengths_m : array_like, shape (n,)
        Δh, measured wire length [m], n ≥ 3, not all equal.
    periods_s : array_like, shape (n,)
        Twist period T at each length [s].
    mass_kg : float
        Vehicle mass m [kg].
    spacing_m : float
        D, distance between the two wires [m] (not given by the paper).

    Raises
    ------
    DataError
        Fewer than 3 points, all lengths equal, NaN, non-positive period/mass/spacing, or a
        non-positive slope (periods that do not grow with the wire length).
    """
    L, T = _check(lengths_m, periods_s, mass_kg, source)
    if not spacing_m > 0:
        raise DataError(f"spacing: expected the wire spacing D in metres (> 0), got {spacing_m!r}")
    m, g, D = float(mass_kg), float(gravity_m_s2), float(spacing_m)
    t2 = T ** 2
    slope, intercept = np.polyfit(L, t2, 1)
    if slope <= 0:
        raise DataError(f"{source + ': ' if source else ''}bifilar: expected T² to grow with the "
                        f"wire length, got a slope of {slope:g} s²/m")
    inertia = float(slope * m * g * D ** 2 / (16 * np.pi ** 2))
    h0 = float(intercept / slope)
    r2 = r2_score(t2, _t2_bifilar(L, inertia, h0, m, g, D))
    return InertiaFit(inertia, h0, r2, L, T)
