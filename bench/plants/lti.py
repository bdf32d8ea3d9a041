"""Linear models for fast replay, discretised with a zero-order hold and an exact fractional delay.

Usage::

    model = with_actuator_lag(from_tf([2687.0], [1.0, 15.36, 0.0, 0.0]), cutoff=40.0)  # [rad/s]
    y = discrete_tf(model, h=0.005, delay_s=0.0612).simulate(u)   # (outputs, samples)

A model is continuous (A, B, C, D) plus the linear effects (actuator and sensor lags, damping,
a pole moved); :func:`discretize` makes it discrete for a record's sample period.

Decisions
---------
Why not a generic ODE solver: a 40 s record at 200 Hz is 8000 samples, and the catalogue needs
a few thousand re-simulations; ``lfilter`` on the exact ZOH discretisation costs ~0.1 ms per
simulation (scipy.signal's, without importing scipy.signal: :mod:`bench.plants.dsp`).  Why not
``control.c2d``: it has no fractional delay, and its object overhead dominates at this size.
The fractional delay ``d = (m + f) T`` of a ZOH input splits each sample interval: the older
sample acts for ``f T`` and the newer for ``(1 - f) T``, so

    x[k+1] = Phi x[k] + Gamma_1 u[k-m-1] + Gamma_0 u[k-m]
    Gamma_0 = int_0^{(1-f)T} e^{As} ds B,   Gamma_1 = e^{A(1-f)T} int_0^{fT} e^{As} ds B

(the modified z-transform), which is exact for a piecewise-constant input.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from bench.errors import ConfigError
from bench.plants.dsp import lfilter, ss2tf, tf2ss


@dataclass(frozen=True)
class LinearModel:
    """A continuous single-input model ``x' = A x + B u, y = C x + D u``.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes (n, n), (n, 1), (p, n), (p, 1).
    order : int
        How many integrations separate the angular acceleration from the output (2: the output
        is an angle, 1: a rate, 0: neither).  Plant-side effects (damping, friction) need it.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    order: int = 0

    @property
    def n_outputs(self) -> int:
        """Number of outputs (rows of ``C``)."""
        return self.C.shape[0]

    @property
    def n_states(self) -> int:
        """Number of states (size of ``A``)."""
        return self.A.shape[0]


def count_integrators(den) -> int:
    """Number of trailing zero coefficients of ``den`` (poles at s = 0)."""
    den = np.trim_zeros(np.asarray(den, float), "f")
    k = 0
    while k < len(den) - 1 and den[len(den) - 1 - k] == 0.0:
        k += 1
    return k


def from_tf(num, den, *, order: int | None = None) -> LinearModel:
    """Model from a continuous transfer function (descending powers of s)."""
    num = np.atleast_1d(np.asarray(num, float))
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0 or den[0] == 0:
        raise ConfigError("transfer function: den must have a non-zero leading coefficient")
    if np.trim_zeros(num, "f").size > den.size:
        raise ConfigError(f"transfer function: improper (num degree {np.trim_zeros(num, 'f').size - 1} "
                          f"> den degree {den.size - 1})")
    A, B, C, D = tf2ss(num, den)  # tiny leading numerator terms are trimmed, as scipy does
    if order is None:
        order = min(count_integrators(den), 2)
    return LinearModel(np.atleast_2d(A), np.reshape(B, (-1, 1)), np.atleast_2d(C),
                       np.reshape(D, (-1, 1)), order)


def from_ss(A, B, C, D, *, order: int | None = None) -> LinearModel:
    """Model from state-space matrices (single input)."""
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(C, float))
    D = np.asarray(D, float).reshape(C.shape[0], -1) if np.size(D) else np.zeros((C.shape[0], 1))
    if order is None:
        eig = np.linalg.eigvals(A) if A.size else np.array([])
        # numerical linearisations leave their integrators at ~1e-8 rather than exactly 0
        tol = 1e-6 * max(1.0, float(np.max(np.abs(eig)))) if eig.size else 0.0
        order = min(int(np.sum(np.abs(eig) < tol)), 2)
    return LinearModel(A, B, C, D, order)


def to_tf(model: LinearModel, output: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of one output."""
    num, den = ss2tf(model.A, model.B, model.C[output:output + 1], model.D[output:output + 1])
    return np.atleast_2d(num)[0], den


def with_damping(model: LinearModel, c: float) -> LinearModel:
    """Add ``-c * rate`` to the angular acceleration.

    With ``y = G u + s^-order a`` and ``a = -c s^(order-1) y`` this gives
    ``y = G s / (s + c) u`` for order 1 and 2 alike; one pole at 0 cancels against the ``s``.
    """
    if c == 0.0:
        return model
    if model.order < 1 or model.n_outputs != 1:
        raise ConfigError("viscous_damping needs a single-output model whose output is an angle "
                          "or a rate (a pole at s = 0)")
    num, den = to_tf(model)
    den = np.trim_zeros(den, "f")
    if den[-1] == 0.0:  # cancel s against the integrator exactly
        new_den = np.polymul(den[:-1], [1.0, c])
        new_num = num
    else:
        new_den = np.polymul(den, [1.0, c])
        new_num = np.polymul(num, [1.0, 0.0])
    out = from_tf(new_num, new_den, order=model.order)
    return replace(out, order=model.order)


def nominal_pole(model: LinearModel) -> float | None:
    """The slowest stable real pole of a single-output model [rad/s] (None when it has none).

    For the paper's axes K/(s^2 (s + w_m)) this is the motor's w_m (eq. 28-31).
    """
    if model.n_outputs != 1:
        return None
    _, den = to_tf(model)
    roots = np.roots(np.trim_zeros(den, "f"))
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    real = [-float(r.real) for r in roots
            if abs(r.imag) <= 1e-9 * scale and r.real < -1e-9 * scale]
    return min(real) if real else None


def with_pole_factor(model: LinearModel, factor: float) -> LinearModel:
    """Move the slowest stable real pole ``w`` to ``factor * w``, keeping that factor's unit DC
    gain: ``w / (s + w)`` becomes ``factor w / (s + factor w)`` (a first-order actuator whose
    bandwidth is off, as when the card's w_m is wrong)."""
    if factor == 1.0:
        return model
    w = nominal_pole(model)
    if w is None:
        raise ConfigError("pole_error needs a single-output model with a stable real pole")
    num, den = to_tf(model)
    den = np.trim_zeros(den, "f")
    rest, _ = np.polydiv(den, [1.0, w])  # exact: w is a root of den
    new_den = np.polymul(rest, [1.0, factor * w])
    out = from_tf(np.asarray(num) * factor, new_den, order=model.order)
    return replace(out, order=model.order)


def rate_output(model: LinearModel) -> LinearModel:
    """The model whose output is the rate of the first output (itself for a rate output).

    ``d/dt (C x) = C A x + C B u`` (``C B = 0`` for a strictly proper angle model)."""
    C = model.C[:1]
    if model.order < 2:
        return LinearModel(model.A, model.B, C, model.D[:1], model.order)
    return LinearModel(model.A, model.B, C @ model.A, C @ model.B, model.order - 1)


def plant_accel_path(model: LinearModel, c: float = 0.0) -> LinearModel:
    """The path from an added angular acceleration to the output: ``s^-order`` (with damping)."""
    den = np.zeros(model.order + 1)
    den[0] = 1.0
    m = from_tf([1.0], den, order=model.order)
    return with_damping(m, c) if c else m


def with_actuator_lag(model: LinearModel, cutoff: float) -> LinearModel:
    """Prepend ``cutoff / (s + cutoff)`` on the input (one extra state, first)."""
    if not np.isfinite(cutoff):
        return model
    n = model.n_states
    A = np.zeros((n + 1, n + 1))
    A[0, 0] = -cutoff
    A[1:, 1:] = model.A
    A[1:, :1] = model.B
    B = np.zeros((n + 1, 1))
    B[0, 0] = cutoff
    C = np.hstack([model.D, model.C])
    D = np.zeros_like(model.D)
    return LinearModel(A, B, C, D, model.order)


def with_sensor_lag(model: LinearModel, cutoff: float) -> LinearModel:
    """Append ``cutoff / (s + cutoff)`` on every output (one extra state per output, last)."""
    if not np.isfinite(cutoff):
        return model
    n, p = model.n_states, model.n_outputs
    A = np.zeros((n + p, n + p))
    A[:n, :n] = model.A
    A[n:, :n] = cutoff * model.C
    A[n:, n:] = -cutoff * np.eye(p)
    B = np.vstack([model.B, cutoff * model.D])
    C = np.hstack([np.zeros((p, n)), np.eye(p)])
    return LinearModel(A, B, C, np.zeros((p, 1)), model.order)


def expm_small(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: Taylor (order 14) with scaling and squaring.

    ``scipy.linalg.expm`` costs ~0.3 ms on a 5x5 matrix (Pade setup); the fitter needs
    thousands of them.  With ||M / 2^s||_1 <= 0.5 the truncation error is below 1e-16.
    """
    norm = float(np.max(np.sum(np.abs(M), axis=0))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    X = M / (2.0 ** s)
    n = M.shape[0]
    I = np.eye(n)
    E = I + X / 14.0
    for k in range(13, 0, -1):
        E = I + (X @ E) / k
    for _ in range(s):
        E = E @ E
    return E


def _zoh_parts(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A tau}, int_0^tau e^{As} ds B) from one matrix exponential."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm_small(M * tau)
    return E[:n, :n], E[:n, n:]


def discretize(model: LinearModel, h: float, delay_s: float = 0.0):
    """Exact ZOH discretisation with a fractional input delay.

    Returns
    -------
    Phi, Gamma0, Gamma1 : ndarray
        ``x[k+1] = Phi x[k] + Gamma0 u[k-m] + Gamma1 u[k-m-1]``.
    m : int
        Whole samples of delay.
    f : float
        Fraction of a sample, in [0, 1).
    """
    if delay_s < 0:
        raise ConfigError(f"input delay must be >= 0 s, got {delay_s}")
    ratio = delay_s / h
    m = int(np.floor(ratio + 1e-9))
    f = max(ratio - m, 0.0)
    if f < 1e-9:
        f = 0.0
    Phi, G_new = _zoh_parts(model.A, model.B, (1.0 - f) * h)
    if f == 0.0:
        return Phi, G_new, np.zeros_like(G_new), m, 0.0
    E_f, G_old_f = _zoh_parts(model.A, model.B, f * h)
    Phi_full = Phi @ E_f
    return Phi_full, G_new, Phi @ G_old_f, m, f


@dataclass(frozen=True)
class DiscreteTF:
    """Per-output ``lfilter`` coefficients: ``b0`` on ``u[k-m]``, ``b1`` on ``u[k-m-1]``."""

    b0: np.ndarray  # (p, nb)
    b1: np.ndarray | None  # (p, nb) or None without a fractional part
    a: np.ndarray  # (na,)
    m: int

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Forced response from a zero state at the first sample, the input before it held at
        ``u[0]`` (it only matters through the delay line), shape (p, n)."""
        n = len(u)
        if self.m:
            us = np.concatenate([np.full(min(self.m, n), u[0]), u[:max(n - self.m, 0)]])
        else:
            us = u
        y = np.vstack([lfilter(bi, self.a, us) for bi in self.b0])
        if self.b1 is not None:
            uo = np.concatenate([us[:1], us[:-1]])
            y += np.vstack([lfilter(bi, self.a, uo) for bi in self.b1])
        return y


def discrete_tf(model: LinearModel, h: float, delay_s: float = 0.0) -> DiscreteTF:
    """lfilter coefficients of :func:`discretize`."""
    Phi, G0, G1, m, f = discretize(model, h, delay_s)
    p = model.n_outputs
    n = model.n_states
    if n == 0:
        return DiscreteTF(model.D.copy(), None, np.array([1.0]), m)
    Bd = np.hstack([G0, G1])
    # y[k] = C x[k] + D u_delayed(k h): with f > 0 the delayed input at the sample is the older one
    Dd = np.hstack([model.D, np.zeros_like(model.D)]) if f == 0.0 else \
        np.hstack([np.zeros_like(model.D), model.D])
    # SISO ss -> tf per (output, input): num = poly(Phi - b c) + (d - 1) poly(Phi), the
    # formula scipy.signal.ss2tf uses, without its per-call validation (it dominated the fits)
    a = np.poly(Phi)
    b0, b1 = [], []
    for i in range(p):
        c = model.C[i:i + 1]
        b0.append(np.poly(Phi - Bd[:, :1] @ c) + (Dd[i, 0] - 1.0) * a)
        b1.append(np.poly(Phi - Bd[:, 1:2] @ c) + (Dd[i, 1] - 1.0) * a)
    return DiscreteTF(np.vstack(b0), np.vstack(b1) if f > 0.0 else None, np.asarray(a), m)


@lru_cache(maxsize=4096)
def _cached_basis(key, h: float, length: int):
    A, C = key
    A = np.array(A)
    C = np.array(C)
    Phi = expm_small(A * h)
    n = A.shape[0]
    # Phi^0 .. Phi^(length-1) by doubling: log2(length) batched products
    pw = np.eye(n)[None]
    step = Phi
    while pw.shape[0] < length:
        pw = np.concatenate([pw, pw @ step])
        step = step @ step
    pw = pw[:length]
    return np.einsum("pn,jnm->pjm", C, pw)  # (p, length, n)


def free_response_basis(model: LinearModel, h: float, length: int) -> np.ndarray:
    """Columns spanning the homogeneous response ``C Phi^j x0`` over ``length`` samples.

    Returns shape (p, length, n): per output, per sample, per state.  This is *exactly* the
    model's homogeneous solution (for 1/(s^2 (s + w)): 1, t, e^(-w t)), never a richer one, so a
    constant bias or a drift is not absorbed (docs/design.md, "Fitting records").
    """
    key = (tuple(map(tuple, model.A)), tuple(map(tuple, model.C)))
    return _cached_basis(key, float(h), int(length))
