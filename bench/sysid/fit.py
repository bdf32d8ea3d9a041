"""Shared pieces of every identification: input checks, goodness of fit, LTI simulation.

Usage: ``t, u, y, h = response_record(t, u, y, source="stand.csv")``;
``fit_percent(y, lag_response(u, h, 15.36))`` [%] scores a lag of 15.36 rad/s against the record.

Goodness of fit:

* ``r2`` — coefficient of determination, 1 − SS_res / SS_tot (SS_tot about the mean).
* ``fit_percent`` — 100 · (1 − ‖y − ŷ‖ / ‖y − ȳ‖), the NRMSE fit MATLAB ``compare`` prints. The
  paper's "R² 67.25 %" for the motor model (Sec. 3.1.4) reads like this one.
"""

from __future__ import annotations

import numpy as np

from bench.errors import DataError


def as_series(values, name: str, *, min_points: int, source: str = "") -> np.ndarray:
    """Return ``values`` as a finite 1-D float array with at least ``min_points`` samples.

    Raises
    ------
    DataError
        Not 1-D, fewer than ``min_points`` samples, or a NaN/Inf (with its index).
    """
    where = f"{source}: " if source else ""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise DataError(f"{where}{name}: expected a 1-D series, got shape {x.shape}")
    if x.size < min_points:
        raise DataError(f"{where}{name}: expected at least {min_points} points, got {x.size}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise DataError(f"{where}{name}: expected finite numbers, got {x[bad[0]]} at sample {bad[0]}")
    return x


def require_varying(x: np.ndarray, name: str, *, source: str = "") -> None:
    """Raise a DataError when ``x`` is constant (nothing to fit a slope or a response to)."""
    if np.ptp(x) <= 1e-12 * max(1.0, float(np.max(np.abs(x)))):
        where = f"{source}: " if source else ""
        raise DataError(f"{where}{name}: expected a varying signal, got a constant {x[0]:g}")


def same_length(*pairs: tuple[str, np.ndarray], source: str = "") -> None:
    """Raise a DataError when the named series differ in length."""
    n = {name: len(x) for name, x in pairs}
    if len(set(n.values())) > 1:
        where = f"{source}: " if source else ""
        raise DataError(f"{where}expected series of equal length, got "
                        + ", ".join(f"{k}={v}" for k, v in n.items()))


def response_record(t, u, y, *, source: str = "") -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Check a command/response record: ``(t, u, y, h)`` with ``h`` its sample period [s].

    ``t`` [s], ``u`` and ``y`` (any units) must be finite 1-D series of at least 20 equal-length
    samples, uniformly sampled, with a command and a response that vary.

    Raises
    ------
    DataError
        The first of those checks that fails, naming the series.
    """
    t = as_series(t, "time", min_points=20, source=source)
    u = as_series(u, "input", min_points=20, source=source)
    y = as_series(y, "output", min_points=20, source=source)
    same_length(("time", t), ("input", u), ("output", y), source=source)
    require_varying(u, "input", source=source)
    require_varying(y, "output", source=source)
    return t, u, y, uniform_step(t, source=source)


def r2_score(y: np.ndarray, yhat: np.ndarray) -> float:
    """Coefficient of determination 1 − SS_res/SS_tot (1 = perfect, can be negative)."""
    ss_tot = float(np.sum((y - np.mean(y)) ** 2))
    ss_res = float(np.sum((y - yhat) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB ``compare`` fit: 100 · (1 − ‖y − ŷ‖ / ‖y − ȳ‖) [%]."""
    den = float(np.linalg.norm(y - np.mean(y)))
    return 100.0 * (1.0 - float(np.linalg.norm(y - yhat)) / den) if den > 0 else float("nan")


def uniform_step(t: np.ndarray, *, source: str = "", name: str = "time") -> float:
    """Sample period [s] of a uniformly sampled time base (1 % jitter tolerated).

    Raises
    ------
    DataError
        Non-uniform sampling (dynamic fits simulate on a fixed step; resample first).
    """
    dt = np.diff(t)
    h = float(np.median(dt))
    if h <= 0 or np.max(np.abs(dt - h)) > 0.01 * h:
        where = f"{source}: " if source else ""
        i = int(np.argmax(np.abs(dt - h)))
        raise DataError(f"{where}{name}: expected uniform sampling (step {h:g} s), got a step of "
                        f"{dt[i]:g} s at sample {i + 1}")
    return h


def lag_response(u: np.ndarray, h: float, cutoff_rad_s: float, *, integrators: int = 0) -> np.ndarray:
    """Zero-state response of ω/(s^N (s + ω)) to ``u`` held over each step (ZOH).

    This is exactly ``scipy.signal.lsim(..., interp=False)`` (the test checks it); the ZOH-discretised
    filter runs through ``scipy.signal.lfilter`` so an output-error fit can call it hundreds of
    times on a 60 s, 1 kHz record.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Input samples (held constant over each step of ``h`` s).
    h : float
        Sample period [s].
    cutoff_rad_s : float
        ω [rad/s] of the unit-DC-gain first-order lag.
    integrators : int
        N pure integrators in series (0 for a thrust record, 2 for an angle from a torque command).
    """
    from scipy.signal import cont2discrete, lfilter

    den = np.polymul([1.0, cutoff_rad_s], [1.0] + [0.0] * integrators)
    num_d, den_d, _ = cont2discrete(([cutoff_rad_s], den), h, method="zoh")
    return lfilter(np.ravel(num_d), den_d, u)


def free_response_basis(t: np.ndarray, cutoff_rad_s: float, *, integrators: int = 0) -> np.ndarray:
    """Homogeneous solutions of ω/(s^N (s + ω)) plus a constant offset, shape (n, k).

    Exactly the model's own free response (1, t, …, t^(N−1), e^(−ωt)) and one offset (a load-cell
    tare or an angle bias); a richer basis would silently absorb bias or drift (docs/design.md,
    "Fitting records").
    """
    tt = t - t[0]
    cols = [np.ones_like(tt)] + [tt ** k for k in range(1, integrators)] + [np.exp(-cutoff_rad_s * tt)]
    return np.column_stack(cols)
