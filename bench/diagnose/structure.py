"""What is left after the best explanation: is the residual still structured, and by what?

Usage::

    s = residual_structure(residual, signals, L=window_samples, names=outputs, axis_of=...)
    s["unexplained"], s["output"], s["signal"], s["z"]

A missing effect leaves a residual that follows something the vehicle did; noise does not.
For every output the residual is correlated with each signal of the flight (the commands two
samples earlier -- in closed loop the command at a sample already carries that sample's
measurement noise, which is feedback, not missing physics -- the predicted outputs and their
squares and products, time, the setpoints), both with each window's (1, t) removed (what a
window's free initial state absorbs).  Each correlation is judged on its effective sample size
(Bartlett: n (1 - r_e r_x) / (1 + r_e r_x) with the lag-1 autocorrelations of the residual and
the signal), ``z = |c| sqrt(n_eff)``.  An output whose largest ``z`` is above ``UNEXPLAINED_Z``
and whose structured part (``|c| ||e||``) is at least ``RELEVANCE_MIN`` of its own variation --
significant *and* relevant, the rule every effect must pass too -- makes the verdict
``unexplained``.

Decisions (ours): ``UNEXPLAINED_Z`` = 8 -- with a few hundred correlations per record the
largest |z| of pure noise is about 4; the clean development twins gave at most the figure the
README states, so 8 leaves a margin for the model imperfections a correct nominal still has.
An output's own prediction is not a test signal for its own residual (the fit made them
orthogonal).
"""

from __future__ import annotations

import numpy as np

from bench.diagnose import locate
from bench.diagnose.select import RELEVANCE_MIN

UNEXPLAINED_Z = 8.0


def detrend(x: np.ndarray, L: int) -> np.ndarray:
    """Remove each window's (1, t) fit."""
    n = x.size // L * L
    X = x[:n].reshape(-1, L)
    t = np.arange(L) - 0.5 * (L - 1)
    a = X.mean(axis=1, keepdims=True)
    b = (X * t).sum(axis=1, keepdims=True) / np.sum(t * t)
    return (X - a - b * t).reshape(-1)


def _lag1(x: np.ndarray) -> float:
    d = float(np.dot(x, x))
    return float(np.dot(x[1:], x[:-1]) / d) if d > 0 else 0.0


def residual_structure(res: np.ndarray, signals: dict, *, L: int, names: list,
                       t: np.ndarray, floors, u: np.ndarray, h: float, y: np.ndarray | None = None,
                       axis_of: dict | None = None, threshold: float = UNEXPLAINED_Z,
                       relevance_min: float = RELEVANCE_MIN) -> dict:
    """The residual's largest correlation with a signal of the flight.

    Parameters
    ----------
    res : ndarray (p, n)
        Residual per output (the best explanation's).
    signals : dict
        Test signals ``{label: (n,)}``; labels starting with an output's name (``"phi ..."``,
        ``"|phi| ..."``) are not tested against that output.
    L : int
        Window length [samples].
    names : list of str
        Output names.
    t, u : ndarray (n,)
        Time [s] and a command (for the windows' regime tags).
    floors : sequence of float
        Noise floor per output (for the windows where the residual stands out, and the unit of
        each output's ``amplitude``: the structured part's rms per sample over the floor).
    y : ndarray (p, n), optional
        The measured outputs: the structured part of a residual must also be relevant, at
        least ``relevance_min`` of its output's variation (the single-axis selection's floor:
        a 0.3 % imperfection of a high-SNR record is the nominal model's accuracy, not
        unexplained physics).
    """
    tests = {k: detrend(v, L) for k, v in signals.items() if np.ptp(v) > 0}
    best = {"z": 0.0}
    per_output = {}
    for i, o in enumerate(names):
        e = detrend(res[i], L)
        se = np.sqrt(np.dot(e, e))
        if se == 0:
            continue
        scale = float(np.linalg.norm(y[i] - y[i].mean())) if y is not None else np.inf
        rho_e = _lag1(e)
        top = (0.0, None, 0.0)
        for k, x in tests.items():
            if k.startswith(f"{o} ") or k.startswith(f"|{o}|"):
                continue
            sx = np.sqrt(np.dot(x, x))
            if sx == 0:
                continue
            c = float(np.dot(e, x) / (se * sx))
            rr = rho_e * _lag1(x)
            n_eff = e.size * (1 - rr) / (1 + rr)
            z = abs(c) * np.sqrt(max(n_eff, 1.0))
            if z > abs(top[0]):
                top = (z, k, c)
        share = abs(top[2]) * se / scale if scale > 0 else 0.0
        # the structured part's rms per sample, in units of the output's noise floor
        amplitude = abs(top[2]) * se / (float(floors[i]) * np.sqrt(e.size))
        per_output[o] = {"z": round(top[0], 2), "signal": top[1], "correlation": round(top[2], 4),
                         "share": round(float(share), 5), "amplitude": round(float(amplitude), 4),
                         "axis": (axis_of or {}).get(o)}
        if top[0] > best["z"]:
            best = {"output": o, **per_output[o]}
    best["unexplained"] = bool(any(v["z"] > threshold and v["share"] >= relevance_min
                                   for v in per_output.values()))
    best["threshold"] = threshold
    best["per_output"] = per_output
    if best.get("output"):
        i = names.index(best["output"])
        wins = locate.windows(t, res[i], float(floors[i]), u, best["output"], h=h)
        best["windows"] = [{"t0": w["t0"], "t1": w["t1"]} for w in wins[:10]]
    return best
