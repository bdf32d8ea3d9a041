"""Transport delay from command to response onset (Sec. 3.1.5, Fig. 22-24; 60 ms roll and yaw).

Usage: ``fit = estimate_delay(t, m_cmd, thrust)`` (``bench identify delay``); ``fit.delay_s`` [s],
``fit.cutoff_rad_s`` [rad/s] of the lag fitted with it, ``fit.fit_percent`` [%].

Decisions
---------
The paper reads the delay off plots "from the command given to the start of the output response".
Reading an onset by a threshold is biased by the response's own lag (a lag rises slowly), and a
delay-only fit absorbs an unmodelled lag (docs/design.md, "Fitting records").  So the delay is
fitted *jointly* with the response dynamics, by output error, on the model

    y = K · ω / (s^N (s + ω)) · e^(−sτ) u  +  free response (1, t, …, t^(N−1), e^(−ωt))

with N integrators (0: thrust or speed; 1: a rate; 2: an angle from a torque command on an
open-loop rig). τ and ω are found by a grid search with K and the free-response terms solved
linearly (variable projection), then refined by Nelder-Mead. τ is not restricted to whole samples:
the command is shifted by linear interpolation.

Works for step and chirp records. Closed-loop flight records need a closed-loop model and are not
handled here.

A delay is reported only when it is identified: the joint model must explain at least
:data:`MIN_FIT_PERCENT` of the response (ours; a clean record gives ~100 %, a noisy stand record
80-99 %), and the delay must lie inside the searched range, not at its upper end.  Otherwise the
record (a spike, a corrupt cell, the wrong columns, a delay beyond ``--max-delay``) is refused
with one line instead of a number that looks like a result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.sysid.fit import (
    fit_percent,
    free_response_basis,
    lag_response,
    response_record,
)
from bench.sysid.motor import cutoff_grid

#: least output-error fit [%] of the joint model for the delay to count as identified (ours)
MIN_FIT_PERCENT = 50.0


@dataclass(frozen=True)
class DelayFit:
    """Estimated delay with the lag it was fitted with.

    Attributes
    ----------
    delay_s : float
        τ [s].
    cutoff_rad_s : float
        ω of the response lag fitted jointly [rad/s].
    gain : float
        K.
    fit_percent : float
        Output-error fit of the joint model [%].
    simulated : ndarray
        Model output.
    """

    delay_s: float
    cutoff_rad_s: float
    gain: float
    fit_percent: float
    simulated: np.ndarray


def _shift(t, u, tau):
    return np.interp(t - tau, t, u, left=u[0])


def estimate_delay(t, u, y, *, integrators: int = 0, max_delay_s: float = 0.5,
                   source: str = "") -> DelayFit:
    """Estimate the transport delay τ from ``u`` to ``y``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s], uniformly sampled.
    u, y : array_like, shape (n,)
        Command and response (any units).
    integrators : int
        N, integrators between command and response (0, 1 or 2).
    max_delay_s : float
        Largest delay searched [s].

    Raises
    ------
    DataError
        Too few points, a constant command or response, NaN, non-uniform sampling, a record
        shorter than ``max_delay_s``; or a delay that is not identified (fit below
        :data:`MIN_FIT_PERCENT`, or at the upper end of the search).
    """
    from scipy.optimize import minimize

    t, u, y, h = response_record(t, u, y, source=source)
    if integrators not in (0, 1, 2):
        raise DataError(f"integrators: expected 0, 1 or 2, got {integrators!r}")
    if not 0 < max_delay_s < t[-1] - t[0]:
        raise DataError(f"{source + ': ' if source else ''}max delay: expected a positive delay "
                        f"shorter than the record ({t[-1] - t[0]:g} s), got {max_delay_s:g} s")

    def solve(tau, w):
        ud = _shift(t, u, tau)
        A = np.column_stack([lag_response(ud, h, w, integrators=integrators),
                             free_response_basis(t, w, integrators=integrators)])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        yhat = A @ coef
        return float(np.sum((y - yhat) ** 2)), coef, yhat

    taus = np.arange(0.0, max_delay_s + h / 2, max(h, max_delay_s / 100))
    ws = cutoff_grid(h)[::3]
    # Grid: the model is LTI, so the response to the shifted command is the shifted response to
    # (u − u0) plus the response to the constant u0 held before the record: one filter per ω.
    grid = np.empty((len(taus), len(ws)))
    u0 = u[0]
    for j, w in enumerate(ws):
        base = u0 * lag_response(np.ones_like(u), h, w, integrators=integrators)
        dev = lag_response(u - u0, h, w, integrators=integrators)
        free = free_response_basis(t, w, integrators=integrators)
        for i, tau in enumerate(taus):
            A = np.column_stack([base + np.interp(t - tau, t, dev, left=0.0), free])
            coef, *_ = np.linalg.lstsq(A, y, rcond=None)
            grid[i, j] = np.sum((y - A @ coef) ** 2)
    i, j = np.unravel_index(int(np.argmin(grid)), grid.shape)
    tau_step = taus[1] - taus[0] if len(taus) > 1 else h

    lo_w, hi_w = np.log(ws[0]), np.log(ws[-1])
    scale = max(float(grid[i, j]), 1e-300)  # relative cost, so fatol is relative

    def cost(p):
        # keep the simplex inside the searched box with a finite penalty (Nelder-Mead has no bounds)
        tau, logw = float(np.clip(p[0], 0, max_delay_s)), float(np.clip(p[1], lo_w, hi_w))
        out = abs(p[0] - tau) / tau_step + abs(p[1] - logw)
        return solve(tau, np.exp(logw))[0] * (1 + out) / scale

    sol = minimize(cost, x0=[taus[i], np.log(ws[j])], method="Nelder-Mead",
                   options={"initial_simplex": [[taus[i], np.log(ws[j])],
                                                [taus[i] + tau_step, np.log(ws[j])],
                                                [taus[i], np.log(ws[j]) + 0.3]],
                            "xatol": 1e-4, "fatol": 1e-9, "maxiter": 300})
    tau = float(np.clip(sol.x[0], 0, max_delay_s))
    w = float(np.exp(np.clip(sol.x[1], lo_w, hi_w)))
    _, coef, yhat = solve(tau, w)
    fit = DelayFit(tau, w, float(coef[0]), fit_percent(y, yhat), yhat)
    where = f"{source}: " if source else ""
    if not fit.fit_percent >= MIN_FIT_PERCENT:
        raise DataError(f"{where}delay not identified: the delay-plus-lag model explains "
                        f"{fit.fit_percent:.1f} % of the response (at least {MIN_FIT_PERCENT:g} % "
                        f"needed); check the columns, the integrators and for corrupt samples")
    if tau >= max_delay_s - 0.5 * tau_step:
        raise DataError(f"{where}delay not identified: the best fit is at the search limit "
                        f"{max_delay_s:g} s; raise --max-delay if the delay can be that long")
    return fit
