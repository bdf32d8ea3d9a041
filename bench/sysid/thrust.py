"""Static thrust and drag coefficients from a test stand (Sec. 3.1.3, eq. 5-9, Fig. 14-17).

Usage: ``fit = fit_static(m_star_cmd, omega_rad_s, thrust_n)`` (``bench identify thrust``):
``fit.b_omega`` [rad/s per M*], ``fit.coeff`` K_T, ``fit.gain`` b_T [N per M_cmd].

One record of steady points: ESC command, propeller speed ω [rad/s] and load-cell thrust [N] (or
torque [N·m]). Three straight lines through the origin, as the equations have no offset:

* b_ω from ω = b_ω M*_cmd (eq. 7, Fig. 14),
* K_T (K_d) from T = K_T ω² (eq. 5; Q = K_d ω², eq. 6; Fig. 15, 17a),
* b_T (b_d) from T = b_T M_cmd with M_cmd = (M*_cmd)² (eq. 8-9 DC gain; Fig. 16, 17b),

and the consistency of the two routes to the DC gain, |b_ω² K_T − b_T| / b_T in % (the paper: 8.4546
vs 8.8381, 4.34 %; drag 4 %). Like the paper, the direct fit b_T is the one kept.

``r2`` is the smallest of the three fits' coefficients of determination (ours: one bad line in
three should show).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.sysid.fit import as_series, r2_score, require_varying, same_length


@dataclass(frozen=True)
class StaticFit:
    """Result of a thrust or drag fit.

    Attributes
    ----------
    kind : str
        ``"thrust"`` or ``"drag"``.
    coeff : float
        K_T [N/(rad/s)²] or K_d [N·m/(rad/s)²].
    gain : float
        b_T [N per M_cmd] or b_d [N·m per M_cmd] (direct fit).
    b_omega : float
        b_ω [rad/s per M*_cmd].
    consistency_percent : float
        100·|b_ω² K − b| / b.
    r2 : float
        Worst coefficient of determination of the three lines.
    r2_each : dict
        ``{"b_omega", "coeff", "gain"}`` → r2 of each line.
    """

    kind: str
    coeff: float
    gain: float
    b_omega: float
    consistency_percent: float
    r2: float
    r2_each: dict
    m_star: np.ndarray
    speed: np.ndarray
    load: np.ndarray


def consistency_percent(b_omega: float, coeff: float, gain: float) -> float:
    """100·|b_ω² K − b| / b [%]: how far the speed route to the DC gain is from the direct fit."""
    return 100.0 * abs(b_omega ** 2 * coeff - gain) / abs(gain)


def _through_origin(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    slope = float(x @ y / (x @ x))
    return slope, r2_score(y, slope * x)


def fit_static(command, speed, load, *, kind: str = "thrust", modified: bool = False,
               source: str = "") -> StaticFit:
    """Fit b_ω, K_T (K_d) and b_T (b_d) to steady test-stand points.

    Parameters
    ----------
    command : array_like, shape (n,)
        Motor command: M*_cmd (PWM, 0-1) or, with ``modified``, M_cmd = (M*_cmd)².
    speed : array_like, shape (n,)
        Propeller speed ω [rad/s].
    load : array_like, shape (n,)
        Thrust [N] (``kind="thrust"``) or drag torque [N·m] (``kind="drag"``).
    modified : bool
        ``command`` is already M_cmd.

    Raises
    ------
    DataError
        Fewer than 3 points, a constant command, NaN, a command outside [0, 1].
    """
    if kind not in ("thrust", "drag"):
        raise ValueError(f"kind: expected 'thrust' or 'drag', got {kind!r}")
    u = as_series(command, "command", min_points=3, source=source)
    w = as_series(speed, "speed", min_points=3, source=source)
    f = as_series(load, "torque" if kind == "drag" else "thrust", min_points=3, source=source)
    same_length(("command", u), ("speed", w), (kind, f), source=source)
    require_varying(u, "command", source=source)
    if np.min(u) < 0 or np.max(u) > 1:
        bad = u[(u < 0) | (u > 1)][0]
        raise DataError(f"{source + ': ' if source else ''}command: expected a normalised command "
                        f"in [0, 1], got {bad:g}")
    m_cmd = u if modified else u ** 2
    m_star = np.sqrt(m_cmd)
    b_omega, r2_w = _through_origin(m_star, w)          # eq. (7)
    coeff, r2_k = _through_origin(w ** 2, f)            # eq. (5) / (6)
    gain, r2_b = _through_origin(m_cmd, f)              # eq. (8) / (9) DC gain
    consistency = consistency_percent(b_omega, coeff, gain)
    each = {"b_omega": r2_w, "coeff": r2_k, "gain": r2_b}
    return StaticFit(kind, coeff, gain, b_omega, consistency, min(each.values()), each,
                     m_star, w, f)
