"""First-order motor model from a chirp record (Sec. 3.1.4, Table 2, eq. 8 and 26).

Usage: ``fit = fit_motor(t, m_cmd, thrust)`` (``bench identify motor``): ``fit.gain`` b_T [N per
M_cmd], ``fit.cutoff_rad_s`` ω_m [rad/s]; ``compare(fit, t2, u2, y2).fit_percent`` on a validation record.

Model: T / M_cmd = b / (s/ω_m + 1), fitted in the time domain on the *simulated* output (output
error, as MATLAB ``compare`` scores it), not on one-step predictions. The paper used ``tfest``
(frequency-domain fitting); the output-error fit scores the same model on what a simulation of it
would show.

Besides b and ω_m the fit estimates two nuisance terms per record (ours): a constant offset (load
cell tare) and the lag's initial state (the record need not start at rest). The validation record
(Table 2's square-wave chirp) is simulated with the identified b and ω_m and only those two
nuisance terms re-estimated, as ``compare`` re-estimates initial conditions.

The simulation is :func:`bench.sysid.fit.lag_response` (ZOH, identical to ``scipy.signal.lsim``
with ``interp=False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.sysid.fit import (
    fit_percent,
    free_response_basis,
    lag_response,
    r2_score,
    response_record,
)


@dataclass(frozen=True)
class MotorFit:
    """Identified motor model b/(s/ω_m + 1).

    Attributes
    ----------
    cutoff_rad_s : float
        ω_m [rad/s].
    gain : float
        b (b_T for a thrust record) [output unit per M_cmd].
    r2, fit_percent : float
        Goodness on the identification record (r2 as a fraction, fit in %).
    simulated : ndarray
        Simulated output on the identification record.
    """

    cutoff_rad_s: float
    gain: float
    r2: float
    fit_percent: float
    simulated: np.ndarray


@dataclass(frozen=True)
class Comparison:
    """The model simulated on another record."""

    r2: float
    fit_percent: float
    simulated: np.ndarray


def _linear(u, t, h, w, y, integrators=0):
    """Best gain and nuisance terms for a fixed ω: the model is linear in them."""
    A = np.column_stack([lag_response(u, h, w, integrators=integrators),
                         free_response_basis(t, w, integrators=integrators)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return coef, A @ coef


def cutoff_grid(h: float) -> np.ndarray:
    """Starting values for ω [rad/s]: 0.05 rad/s up to a quarter of the Nyquist frequency."""
    return np.geomspace(0.05, 0.25 * np.pi / h, 60)


def fit_motor(t, u, y, *, source: str = "") -> MotorFit:
    """Fit b and ω_m of b/(s/ω_m + 1) from ``u`` (M_cmd) to ``y`` (thrust) by output error.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s], uniformly sampled, n ≥ 20.
    u : array_like, shape (n,)
        Command M_cmd (held over each sample).
    y : array_like, shape (n,)
        Measured output (thrust [N] or torque [N·m]).

    Raises
    ------
    DataError
        Too few points, a constant input or output, NaN, non-uniform sampling.
    """
    from scipy.optimize import least_squares

    t, u, y, h = response_record(t, u, y, source=source)
    # variable projection on a grid of ω gives a start that does not depend on a guess
    costs = [np.sum((y - _linear(u, t, h, w, y)[1]) ** 2) for w in cutoff_grid(h)]
    w0 = float(cutoff_grid(h)[int(np.argmin(costs))])
    (b0, c0, x00), _ = _linear(u, t, h, w0, y)

    def residual(p):
        b, logw, c, x0 = p
        w = np.exp(logw)
        return b * lag_response(u, h, w) + free_response_basis(t, w) @ [c, x0] - y

    sol = least_squares(residual, x0=[b0, np.log(w0), c0, x00], x_scale="jac")
    b, w = float(sol.x[0]), float(np.exp(sol.x[1]))
    if not (np.isfinite(b) and np.isfinite(w)) or w > np.pi / h:
        raise DataError(f"{source + ': ' if source else ''}motor: no first-order fit (cut-off "
                        f"{w:g} rad/s is beyond the Nyquist frequency {np.pi / h:g} rad/s)")
    yhat = sol.fun + y
    return MotorFit(w, b, r2_score(y, yhat), fit_percent(y, yhat), yhat)


def compare(fit: MotorFit, t, u, y, *, source: str = "") -> Comparison:
    """Simulate the identified model on another record (validation) and score it.

    Only the offset and the initial state are re-estimated; b and ω_m are the identified ones.
    """
    t, u, y, h = response_record(t, u, y, source=source)
    w = fit.cutoff_rad_s
    free = free_response_basis(t, w)
    forced = fit.gain * lag_response(u, h, w)
    nuis, *_ = np.linalg.lstsq(free, y - forced, rcond=None)
    yhat = forced + free @ nuis
    return Comparison(r2_score(y, yhat), fit_percent(y, yhat), yhat)
