"""Replay a record's input through a (possibly augmented) linear model and score the residual.

Output error, not equation error: the *recorded* command is replayed through the model (for
closed-loop data the controller would hide errors in its own outputs; mismatch_methods.md).
With white measurement noise this stays consistent in closed loop, because the model's output
at sample k depends on commands up to k-1 only.

Integrating plants drift under open-loop replay, so the record is cut into contiguous windows
(1 s by default, ours) and each window gets a *free initial response*: the residual is projected
off the span of ``C Phi^j`` -- exactly the plant's homogeneous solution, with damping if that
effect is present.  Input-side states (delay line, actuator lag) are functions of the recorded
input alone, so they come from one global simulation and need no free parameters; every
input-side candidate therefore has the same number of nuisance parameters, and BIC compares
them fairly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.plants import lti
from bench.plants.effects import INPUT_ORDER, apply_static
from bench.plants.friction import friction_sim

#: effects applied sample by sample before the linear part
STATIC = tuple(n for n in INPUT_ORDER if n not in ("input_delay", "actuator_lag"))


@dataclass
class Record:
    """A record on a uniform time base.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s], uniform step ``h``.
    u : ndarray, shape (n,)
        Input (the recorded command).
    Y : ndarray, shape (p, n)
        Measured outputs.
    h : float
        Sample period [s].
    input_name : str
    output_names : list of str
    """

    t: np.ndarray
    u: np.ndarray
    Y: np.ndarray
    h: float
    input_name: str
    output_names: list[str]

    @property
    def n(self) -> int:
        return self.t.size


def time_base(signals, name: str, *, min_samples: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``(t_ref, t, h)``: signal ``name``'s time stamps [s], the uniform base the replay runs on
    (``t_ref`` itself, or resampled onto its median step ``h`` [s] when a step is more than 1 %
    off it).

    Raises
    ------
    DataError
        Fewer than ``min_samples`` samples, or time that does not increase (one line).
    """
    t_ref, _ = signals[name]
    if t_ref.size < min_samples:
        raise DataError(f"{signals.source}: signal {name!r} has {t_ref.size} samples, "
                        f"expected at least {min_samples}")
    dt = np.diff(t_ref)
    h = float(np.median(dt))
    if not h > 0:
        raise DataError(f"{signals.source}: time must increase")
    t = t_ref
    if np.max(np.abs(dt - h)) > 0.01 * h:
        t = t_ref[0] + h * np.arange(int(np.floor((t_ref[-1] - t_ref[0]) / h + 1e-9)) + 1)
    return t_ref, t, h


def prepare_record(signals, input_name: str, output_names: list[str]) -> Record:
    """Put the input and outputs of a :class:`bench.signals.Signals` on one uniform time base.

    The first output's time base is the reference.  The input is read as a zero-order hold (the
    last command at or before each sample: that is what the actuator saw); other outputs are
    interpolated linearly.  A non-uniform reference base is resampled onto its median step.
    """
    t_ref, t, h = time_base(signals, output_names[0], min_samples=50)
    Y = []
    for name in output_names:
        ti, yi = signals[name]
        Y.append(yi if (ti is t_ref and t is t_ref) else np.interp(t, ti, yi))
    tu, uu = signals[input_name]
    if tu is t_ref and t is t_ref:
        u = uu
    else:
        idx = np.searchsorted(tu, t + 1e-9 * h, side="right") - 1
        u = uu[np.clip(idx, 0, tu.size - 1)]
    return Record(np.asarray(t, float), np.asarray(u, float), np.vstack(Y).astype(float), h,
                  input_name, list(output_names))


def noise_sigma(y: np.ndarray) -> float:
    """Robust white-noise level from third differences (var(Δ³v) = 20 σ²; smooth motion adds
    little at the record rate).  Used to weight outputs and as the locator's noise floor."""
    d3 = np.diff(y, 3)
    mad = np.median(np.abs(d3 - np.median(d3)))
    s = 1.4826 * mad / np.sqrt(20.0)
    return float(max(s, 1e-12 * (np.std(y) + 1e-300)))


class Replay:
    """Scores effect sets on one record.

    Parameters
    ----------
    model : LinearModel
        Nominal continuous model.
    record : Record
    window_s : float
        Length of the free-response windows [s] (ours: 1 s, mismatch_methods.md).
    base : dict, optional
        Effects already in the model (kept in every candidate).
    """

    def __init__(self, model: lti.LinearModel, record: Record, *, window_s: float = 1.0,
                 base: dict[str, float] | None = None, steps: list | None = None):
        if model.n_outputs != record.Y.shape[0]:
            raise DataError(f"model has {model.n_outputs} outputs, record gives {record.Y.shape[0]}")
        self.model = model
        #: effects that are part of the nominal model (an augmented card being re-checked)
        self.base = dict(base or {})
        self.rec = record
        self.h = record.h
        L = int(round(window_s / record.h))
        L = max(L, 4 * (model.n_states + 2))
        self.L = L
        self.nw = record.n // L
        if self.nw < 2:
            raise DataError(f"record of {record.n} samples is shorter than two {window_s:g} s windows")
        self.n_used = self.nw * L
        self.sigma = np.array([noise_sigma(y) for y in record.Y])
        if steps:  # an output rounded by its device: its rounding error is part of the noise
            self.sigma = np.array([np.hypot(sg, (q or 0.0) / np.sqrt(12.0))
                                   for sg, q in zip(self.sigma, steps)])
        self.w = 1.0 / self.sigma
        self._tf_cache: dict = {}
        self._q_cache: dict = {}
        self._plant_cache: dict = {}
        Yc = record.Y[:, :self.n_used]
        self.Yw = self._windows(Yc)
        self.u = record.u
        self.u_max = float(np.max(np.abs(record.u))) or 1.0
        self.du_max = float(np.max(np.abs(np.diff(record.u))) / record.h) or 1.0

    # -- layout ------------------------------------------------------------------------------
    def _windows(self, Y: np.ndarray) -> np.ndarray:
        """(p, n_used) -> weighted (nw, p*L) with rows = windows."""
        p = Y.shape[0]
        Z = (Y[:, :self.n_used] * self.w[:, None]).reshape(p, self.nw, self.L)
        return Z.transpose(1, 0, 2).reshape(self.nw, p * self.L)

    def _unwindow(self, R: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`_windows` (unweighted), shape (p, n_used)."""
        p = self.model.n_outputs
        Z = R.reshape(self.nw, p, self.L).transpose(1, 0, 2).reshape(p, self.n_used)
        return Z / self.w[:, None]

    # -- model pieces ------------------------------------------------------------------------
    def plant(self, damping: float, pole: float = 1.0) -> lti.LinearModel:
        """The nominal plant with a moved pole (``pole_error``) and damping, in that order
        (cached: the free-response basis and the discretisation both ask for it)."""
        key = (float(damping), float(pole))
        m = self._plant_cache.get(key)
        if m is not None:
            return m
        m = lti.with_pole_factor(self.model, pole) if pole != 1.0 else self.model
        m = lti.with_damping(m, damping) if damping else m
        if "sensor_lag" in self.base:  # an augmented card's sensor lag: part of the plant states
            m = lti.with_sensor_lag(m, self.base["sensor_lag"])
        if len(self._plant_cache) > 256:
            self._plant_cache.clear()
        self._plant_cache[key] = m
        return m

    def _q(self, damping: float, pole: float = 1.0) -> np.ndarray:
        key = (round(float(damping), 12), round(float(pole), 12))
        q = self._q_cache.get(key)
        if q is None:
            if len(self._q_cache) > 256:
                self._q_cache.clear()
            O = lti.free_response_basis(self.plant(damping, pole), self.h, self.L)  # (p, L, n)
            M = (O * self.w[:, None, None]).reshape(-1, O.shape[2])
            U, s, _ = np.linalg.svd(M, full_matrices=False)
            q = U[:, s > s[0] * 1e-10]
            self._q_cache[key] = q
        return q

    def _dtf(self, delay: float, cutoff: float, damping: float, pole: float = 1.0,
             rate: bool = False) -> lti.DiscreteTF:
        """Discretised augmented model; ``rate``: its first output's rate (friction needs it)."""
        key = (round(float(delay), 12), round(float(cutoff), 9) if np.isfinite(cutoff) else None,
               round(float(damping), 12), round(float(pole), 12), rate)
        d = self._tf_cache.get(key)
        if d is None:
            m = lti.with_actuator_lag(self.plant(damping, pole), cutoff)
            if rate:
                m = lti.rate_output(m)
            d = lti.discrete_tf(m, self.h, delay)
            if len(self._tf_cache) > 2048:
                self._tf_cache.clear()
            self._tf_cache[key] = d
        return d

    def input_after(self, effects: dict[str, float]) -> np.ndarray:
        """The input after the sample-level input effects, in physical order."""
        u = self.u
        for name in STATIC:
            if name in effects:
                u = apply_static(name, effects[name], u, self.h)
        return u

    def forced(self, effects: dict[str, float]) -> np.ndarray:
        """Forced response of the augmented model from a zero state, shape (p, n)."""
        effects = {**self.base, **effects} if self.base else effects
        u = self.input_after(effects)
        d = self._dtf(effects.get("input_delay", 0.0), effects.get("actuator_lag", np.inf),
                      effects.get("viscous_damping", 0.0), effects.get("pole_error", 1.0))
        return d.simulate(u)

    # -- scoring -----------------------------------------------------------------------------
    def _project(self, E: np.ndarray, damping: float, pole: float = 1.0) -> np.ndarray:
        q = self._q(damping, pole)
        return E - (E @ q) @ q.T

    def residual(self, effects: dict[str, float]) -> np.ndarray:
        """Weighted residual after the free initial response of each window, (nw, p*L)."""
        effects = {**self.base, **effects} if self.base else effects
        damping = effects.get("viscous_damping", 0.0)
        pole = effects.get("pole_error", 1.0)
        return self._project(self.Yw - self._windows(self.simulate(effects)), damping, pole)

    def simulate(self, effects: dict[str, float]) -> np.ndarray:
        """Response of the augmented model from rest, friction included, shape (p, n)."""
        effects = {**self.base, **effects} if self.base else effects
        F = self.forced(effects)
        level = effects.get("coulomb_friction", 0.0)
        if level:
            f = friction_sim(self._applied_accel(effects), level,
                             effects.get("viscous_damping", 0.0), self.h)
            F = F + self._friction_response(f, effects.get("viscous_damping", 0.0))
        return F

    def _applied_accel(self, effects: dict[str, float]) -> np.ndarray:
        """Mean angular acceleration the input applies over each sample (before friction):
        ``(r[k+1] - r[k]) / h + c (r[k] + r[k+1]) / 2`` from the forced rate ``r`` (exact, the
        rate output ``C A x`` of the augmented model), as :class:`CardBlock` computes it."""
        damping = effects.get("viscous_damping", 0.0)
        u = self.input_after(effects)
        d = self._dtf(effects.get("input_delay", 0.0), effects.get("actuator_lag", np.inf),
                      damping, effects.get("pole_error", 1.0), rate=True)
        r = d.simulate(u)[0]
        r1 = np.concatenate([r[1:], r[-1:]])
        return (r1 - r) / self.h + damping * 0.5 * (r + r1)

    def _friction_response(self, f: np.ndarray, damping: float) -> np.ndarray:
        """Response of the output to the friction acceleration ``f`` (held over each sample)."""
        key = ("friction", round(float(damping), 12))
        d = self._tf_cache.get(key)
        if d is None:
            path = lti.plant_accel_path(self.model, damping)
            if "sensor_lag" in self.base:
                path = lti.with_sensor_lag(path, self.base["sensor_lag"])
            d = self._tf_cache[key] = lti.discrete_tf(path, self.h, 0.0)
        g = d.simulate(f)[0]
        return np.tile(g, (self.model.n_outputs, 1))

    def sse(self, effects: dict[str, float], rows: np.ndarray | None = None) -> float:
        R = self.residual(effects)
        if rows is not None:
            R = R[rows]
        return float(np.sum(R * R))

    def residual_series(self, effects: dict[str, float]) -> np.ndarray:
        """Unweighted residual y - ŷ per output, shape (p, n_used)."""
        return self._unwindow(self.residual(effects))

    def prediction(self, effects: dict[str, float]) -> np.ndarray:
        """ŷ (forced response plus each window's free response), shape (p, n_used)."""
        return self.rec.Y[:, :self.n_used] - self.residual_series(effects)

    def free_run(self, effects: dict[str, float], segment_s: float = 10.0) -> np.ndarray:
        """Prediction with one initial state per ``segment_s`` segment (ours: 10 s), the free
        response fitted over the whole segment -- what a user sees when the model flies the
        recorded input -- shape (p, n_used) (NaN after the last whole segment)."""
        effects = {**self.base, **effects} if self.base else effects
        S = max(self.L, int(round(segment_s / self.h)))
        S = min(S, self.n_used)
        nseg = self.n_used // S
        F = self.simulate(effects)[:, :self.n_used]
        plant = self.plant(effects.get("viscous_damping", 0.0), effects.get("pole_error", 1.0))
        O = lti.free_response_basis(plant, self.h, S)  # (p, S, n)
        M = (O * self.w[:, None, None]).reshape(-1, O.shape[2])
        U, sv, _ = np.linalg.svd(M, full_matrices=False)
        q = U[:, sv > sv[0] * 1e-10]
        out = np.full((self.rec.Y.shape[0], self.n_used), np.nan)
        for k in range(nseg):
            sl = slice(k * S, (k + 1) * S)
            E = ((self.rec.Y[:, sl] - F[:, sl]) * self.w[:, None]).reshape(-1)
            free = (q @ (q.T @ E)).reshape(-1, S) / self.w[:, None]
            out[:, sl] = F[:, sl] + free
        return out

    @property
    def n_samples(self) -> int:
        return self.n_used * self.model.n_outputs

    @property
    def n_nuisance(self) -> int:
        return self.nw * self._q(0.0).shape[1]
