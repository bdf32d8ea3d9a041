"""Replay a whole-vehicle record through the nominal nonlinear vehicle and score the residual.

Usage::

    rec = prepare_vehicle_record(signals, card)
    r = VehicleReplay(card, rec)                 # anchors fitted for the nominal vehicle
    R = r.residuals([fx1, fx2])                  # (2, nw, p * L) weighted, projected

Output error on the *recorded* commands (all four), through the nonlinear vehicle
(:mod:`bench.plants.vehicle_model`, the Python plant's physics), so the coupling -- Euler
kinematics (tan(theta) r in the roll rate), the gyroscopic q r, tilt reducing the vertical
thrust -- is in the nominal model, not in the residual.

Drift of the integrating body (chosen: multiple shooting, not an observer): the record is cut
into windows (1 s, ours) and every window starts from its own body state (attitude, rates,
and height and climb rate when height is measured).  The states are fitted once for the
nominal vehicle (Gauss-Newton on the stacked windows, from the measured angles and rates),
and every candidate is then simulated from those same anchors while its residual is projected
off the span of the window's initial-state sensitivity (the linearised free response of the
body about the nominal trajectory).  This is the single-axis replay's free initial response
carried over to a nonlinear plant: to first order it *is* re-fitting each window's state for
each candidate, at the cost of one projection.  Why not an output-injection observer: its gain
trades drift against absorption with no clean limit, while the free response of the body spans
exactly what a wrong initial state can do -- a double integrator per axis (1, t), never t^2,
so a torque bias, a weak motor, a CG offset or battery sag is *not* absorbed (the test
``test_vehicle_windows_do_not_absorb_a_torque_bias`` holds this).  Input-side states (delay
lines, motor thrusts) are functions of the recorded commands alone and come from one global
simulation per candidate, so they cost no free parameters.  A sensor's own lag state is not: at
a window start it holds the lag's response to what came before the window, which the window
cannot know (a 5 rad/s height lag started from the window's steady ramp left a residual four
times the noise at every window start, which a spurious collective lag then fitted); so each
output's lag state is free per window too, its free response a^k (the first sample where the
output has no lag, the limit of a^k, so every candidate has the same free states).  Those free
directions differ in shape between candidates, so each soaked up a different bit of noise (about
+-16 chi^2 over 89 windows, which a spurious fast accelerometer lag won).  So every window's first
``ANCHOR_S`` (ours: 0.1 s, the stretch its anchor is read from) is a burn-in, for every output
and candidate alike: the free states are fitted on the whole window but only the samples after
it are scored, where a fast lag's free response has died out and absorbs nothing; and each
output's SSE is divided by its residual degrees of freedom (scored samples less the trace of
the free states' projection on them), so a slow lag's free response, still alive there, earns
no systematic share of the noise.

Scoring: each output i keeps its own unknown noise variance, so the likelihood is concentrated
to sum_i n_i ln(SSE_i / n_i) (no hand-set weights between radians, rad/s, m/s^2 and metres).
For the fits the outputs are weighted by the nominal residual's own scale (floored at the noise
floor), and windows are projected with those weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.diagnose.replay import noise_sigma, time_base
from bench.errors import DataError
from bench.plants import vehicle_model as vm

#: body states that can be free per window: attitude, rates, height (z) and climb rate (vz)
_ATT = (6, 7, 8, 9, 10, 11)
_HEIGHT = (2, 5)
#: measured stretch at each window start its state is read from [s] (ours)
ANCHOR_S = 0.1
#: warm-up of the input-side states before the first window [s] (ours)
WARMUP_S = 0.35
#: rows simulated at once (memory: rows x (L + 1) x 12 doubles, twice)
CHUNK_ROWS = 4000


@dataclass
class VehicleRecord:
    """A vehicle record on a uniform time base.

    Attributes
    ----------
    t : ndarray (n,)
        Time [s], step ``h``.
    U : ndarray (4, n)
        Axis commands (f_t, tau_x, tau_y, tau_z), motor commands converted (eq. 10).
    Y : ndarray (p, n)
        Measured outputs (``names``); psi unwrapped.
    h : float
    names : list of str
    motors : bool
        The record carried motor commands.
    others : dict
        Every other recorded column on the same time base (setpoints...), for the residual's
        correlation search.
    """

    t: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    h: float
    names: list
    motors: bool
    others: dict

    @property
    def n(self) -> int:
        return self.t.size


def prepare_vehicle_record(signals, card) -> VehicleRecord:
    """The record's commands and the card's outputs on the first output's time base (commands
    as a zero-order hold: the last value at or before each sample; outputs interpolated)."""
    outs = card.outputs
    cols = [card.column(o) for o in outs]
    _, t, h = time_base(signals, cols[0], min_samples=100)

    def on_base(name, hold):
        ti, yi = signals[name]
        if ti.size == t.size and np.array_equal(ti, t):
            return np.asarray(yi, float)
        if hold:
            idx = np.searchsorted(ti, t + 1e-9 * h, side="right") - 1
            return np.asarray(yi, float)[np.clip(idx, 0, ti.size - 1)]
        return np.interp(t, ti, yi)

    ports = card.inputs
    motors = ports == list(vm.MOTOR_PORTS)
    if motors:
        U = vm.axis_commands(np.vstack([on_base(card.column(p), True) for p in ports]), motors=True)
    else:  # unlogged axis commands (a test stand's other axes): hover collective, zero torque
        veh = card.vehicle_params()
        U = np.vstack([on_base(card.column(p), True) if p in ports else
                       np.full(t.size, veh.hover_command if p == "f_t_cmd" else 0.0)
                       for p in vm.COMMAND_PORTS])
    Y = np.vstack([on_base(c, False) for c in cols])
    for i, o in enumerate(outs):
        if o == "psi":
            Y[i] = np.unwrap(Y[i])
        if not np.all(np.isfinite(Y[i])):
            raise DataError(f"{signals.source}: {cols[i]!r} has non-finite values")
    if not np.all(np.isfinite(U)):
        raise DataError(f"{signals.source}: a command column has non-finite values")
    used = set(cols) | {card.column(p) for p in ports}
    others = {}
    for name in signals.columns:
        if name not in used and name not in ("time", "t"):
            try:
                others[name] = on_base(name, False)
            except (ValueError, DataError):  # pragma: no cover - a column that is not numeric
                continue
    return VehicleRecord(np.asarray(t, float), U, Y, h, list(outs), motors, others)


def lattice(y: np.ndarray) -> float | None:
    """The step of a quantised signal (all values on multiples of one step), or None.

    Model-free: an output that is rounded by its device (the BNO055's 1/16 deg or 1/900 rad
    Euler steps) takes values on a lattice; a noisy analogue signal does not.
    """
    d = np.abs(np.diff(y))
    d = d[d > 1e-12 * (np.max(np.abs(y)) + 1e-300)]
    if d.size < 20:
        return None
    q0 = float(np.percentile(d, 5))
    if not q0 > 0:
        return None
    k = np.round(d / q0)
    ok = (k >= 1) & (np.abs(d / q0 - k) < 0.05)
    if np.mean(ok) < 0.98:
        return None
    q = float(np.sum(d[ok] * k[ok]) / np.sum(k[ok] * k[ok]))
    phase = np.angle(np.mean(np.exp(2j * np.pi * y / q)))
    resid = (y / q - phase / (2 * np.pi))
    if np.max(np.abs(resid - np.round(resid))) > 0.02:
        return None
    if np.unique(np.round(resid)).size < 5:
        return None
    return q


def hold_period(y: np.ndarray) -> tuple[int, int] | None:
    """(samples per update, phase) of an output held between device updates (a 100 Hz fusion
    output in a 200 Hz log changes only every second sample), or None."""
    ch = np.flatnonzero(np.abs(np.diff(y)) > 0) + 1
    if ch.size < 50:
        return None
    for n in (2, 3, 4, 5):
        counts = np.bincount(ch % n, minlength=n)
        if counts.max() >= 0.98 * ch.size:
            return n, int(np.argmax(counts))
    return None


class VehicleReplay:
    """Scores vehicles (:class:`bench.plants.vehicle_model.Effects`) on one record.

    Parameters
    ----------
    card : ModelCard
        A vehicle card (vehicle file, rig, known sensors and effects).
    record : VehicleRecord
    window_s : float
        Window length [s] (ours: 1 s).
    base : Effects, optional
        The nominal vehicle's effects (default: the card's effects and sensors).
    """

    def __init__(self, card, record: VehicleRecord, *, window_s: float = 1.0,
                 base: vm.Effects | None = None):
        self.card = card
        self.vehicle = card.vehicle_params()
        self.rig = card.rig
        self.rec = record
        self.h = record.h
        self.names = record.names
        p = len(self.names)
        self.p = p
        L = max(int(round(window_s / record.h)), 20)
        self.L = L
        # input-side states (motor thrusts, delay lines) start from an assumption: the first
        # windows wait until it has decayed (WARMUP_S, ours: five motor time constants)
        self.k0 = int(np.ceil(WARMUP_S / record.h))
        self.nw = (record.n - 1 - self.k0) // L
        if self.nw < 4:
            raise DataError(f"record of {record.n} samples is shorter than four {window_s:g} s "
                            f"windows")
        self.n_used = self.nw * L
        #: samples at each window start that anchor its states and are not scored (ANCHOR_S)
        self.burn = int(min(max(round(ANCHOR_S / record.h), 5), L // 2))
        #: first sample of each window (a subset of windows keeps its own)
        self.starts = self.k0 + np.arange(self.nw) * L
        #: the samples the windows cover
        self.used = slice(self.k0, self.k0 + self.n_used)
        known = {k: v.model_dump() for k, v in card.sensors.items()}
        self.base = base if base is not None else vm.effects_of_card(card)
        # what the record itself says about its sensors (model-free): lattice steps, holds
        self.detected: dict[str, dict] = {}
        self.floor = np.empty(p)
        for i, o in enumerate(self.names):
            y = record.Y[i, :self.n_used]
            q = lattice(y)
            hold = hold_period(y)
            d = {}
            if q is not None:
                d["quantization"] = q
            if hold is not None:
                d["hold"] = hold
            self.detected[o] = d
            step = (known.get(o) or {}).get("quantization") or q or 0.0
            # noise (third differences of the device's own updates) and the rounding error
            s = float(np.hypot(noise_sigma(y[::hold[0]] if hold else y), step / np.sqrt(12.0)))
            self.floor[i] = max(s, 1e-9 * (np.std(y) + 1e-12))
        self._sensor_rates = self._sensor_rate_specs(known)
        self._thrust_cache: dict = {}
        self._holds: dict = {}
        self.Yw = self._windows(record.Y)  # (p, nw, L)
        self.free = self._free_states()
        self.sigma = self.floor.copy()
        self.anchors = self._initial_anchors()
        self._fit_anchors()

    # -- layout -------------------------------------------------------------------------------
    def _windows(self, Y: np.ndarray) -> np.ndarray:
        """(p, n) -> (p, nw, L)."""
        return Y[:, self.used].reshape(Y.shape[0], self.nw, self.L)

    def _sensor_rate_specs(self, known: dict) -> dict[str, dict]:
        """Per output: the sensor update (hold) the card states or the record shows."""
        out = {}
        for o in self.names:
            rate = (known.get(o) or {}).get("rate_hz")
            hold = self.detected[o].get("hold")
            if rate is None and hold is not None:
                rate = 1.0 / (hold[0] * self.h)
            if rate is None or rate * self.h > 0.999:  # not slower than the log: nothing held
                continue
            phase = 0.0
            if hold is not None:
                phase = self.rec.t[0] + hold[1] * self.h
            else:  # from where the record changes
                ch = np.flatnonzero(np.diff(self.rec.Y[self.names.index(o)]) != 0) + 1
                if ch.size:
                    ang = np.angle(np.mean(np.exp(2j * np.pi * self.rec.t[ch] * rate)))
                    phase = (ang / (2 * np.pi)) / rate
            out[o] = {"rate_hz": rate, "phase": phase}
        return out

    def _free_states(self) -> list[int]:
        moving = set(vm.RIG_STATES[self.rig])
        free = [i for i in _ATT if i in moving]
        if "height" in self.names:
            free += [i for i in _HEIGHT if i in moving]
        return free

    # -- anchors ------------------------------------------------------------------------------
    def _initial_anchors(self) -> np.ndarray:
        """Body state at each window start from the measurements, model-free: a quadratic fitted
        to each measured angle, rate and height over the window's first ``ANCHOR_S`` (ours:
        0.1 s) gives its value (and height's slope the climb rate); an angle without a rate
        gets the rate from its slope.  Unmeasured states start at zero."""
        A = np.zeros((12, self.nw))
        Y = self.rec.Y
        idx = {o: i for i, o in enumerate(self.names)}
        k = int(min(max(round(ANCHOR_S / self.h), 5), self.L))
        tt = np.arange(k) * self.h
        V = np.vander(tt, 3, increasing=True)  # 1, t, t^2
        pinv = np.linalg.pinv(V)  # (3, k)
        seg = self.starts[:, None] + np.arange(k)[None, :]

        def fit(i):
            return pinv @ Y[i][seg].T  # (3, nw): value, slope, curvature at the window start

        for name, st, rate in (("phi", 6, 9), ("theta", 7, 10), ("psi", 8, 11)):
            if name in idx:
                c = fit(idx[name])
                A[st] = c[0]
                A[rate] = c[1]  # replaced by the gyro below when it is measured (small angles)
        for name, st in (("p", 9), ("q", 10), ("r", 11)):
            if name in idx:
                A[st] = fit(idx[name])[0]
        if "height" in idx:
            c = fit(idx["height"])
            A[2], A[5] = -c[0], -c[1]
        moving = list(vm.RIG_STATES[self.rig])
        mask = np.zeros(12, bool)
        mask[moving] = True
        A[~mask] = 0.0
        return A

    def _reference(self) -> np.ndarray:
        """Attitude and rates along the record (12, n): measured where logged, else the
        nominal vehicle's simulation from the anchors."""
        ref = np.zeros((12, self.rec.n))
        idx = {o: i for i, o in enumerate(self.names)}
        missing = [st for name, st in (("phi", 6), ("theta", 7), ("psi", 8), ("p", 9), ("q", 10),
                                       ("r", 11)) if name not in idx]
        if missing:
            sim = self.state_trajectory(self.base)
            ref[missing, self.used] = sim[missing]
        for name, st in (("phi", 6), ("theta", 7), ("psi", 8), ("p", 9), ("q", 10), ("r", 11)):
            if name in idx:
                ref[st] = self.rec.Y[idx[name]]
        return ref

    def _fit_anchors(self) -> None:
        """The windows' free-response bases: the body's free response linearised along the
        *recorded* trajectory (variational equations of eq. 2, 4 and the vertical part of eq. 3:
        Euler kinematics, gyroscopic coupling, tilt in the vertical thrust), from each free
        initial state.  Along the record, not along the nominal vehicle's own trajectory: a
        vehicle that is wrong by a weak motor drifts far within a window, and the free response
        of what the vehicle really did is what a wrong initial state can add."""
        v = self.vehicle
        ref = self._reference()
        T, _ = vm.motor_thrusts(self.rec.U, self.h, v, self.base, t0=self.rec.t[0])
        ft = T[:self.rec.n].sum(axis=1)
        free = self.free
        nf = len(free)
        pos = {s: i for i, s in enumerate(free)}
        ixx, iyy, izz = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2
        m = v.mass_kg

        def jac(k):  # (nw, nf, nf) at sample offset k of every window
            g = self.starts + k
            phi, th, p, q, r = ref[6, g], ref[7, g], ref[9, g], ref[10, g], ref[11, g]
            sph, cph, sth, cth = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
            tth = sth / cth
            J = np.zeros((self.nw, nf, nf))

            def put(a, b, val):
                if a in pos and b in pos:
                    J[:, pos[a], pos[b]] = val

            put(6, 6, cph * tth * q - sph * tth * r)
            put(6, 7, (sph * q + cph * r) / cth ** 2)
            put(6, 9, 1.0)
            put(6, 10, sph * tth)
            put(6, 11, cph * tth)
            put(7, 6, -sph * q - cph * r)
            put(7, 10, cph)
            put(7, 11, -sph)
            put(8, 6, (cph * q - sph * r) / cth)
            put(8, 7, (sph * q + cph * r) * sth / cth ** 2)
            put(8, 10, sph / cth)
            put(8, 11, cph / cth)
            put(9, 10, -(izz - iyy) / ixx * r)
            put(9, 11, -(izz - iyy) / ixx * q)
            put(10, 9, -(ixx - izz) / iyy * r)
            put(10, 11, -(ixx - izz) / iyy * p)
            put(11, 9, -(iyy - ixx) / izz * q)
            put(11, 10, -(iyy - ixx) / izz * p)
            put(2, 5, 1.0)
            if self.rig == "free":
                put(5, 6, ft[g] / m * sph * cth)
                put(5, 7, ft[g] / m * cph * sth)
            return J

        Phi = np.broadcast_to(np.eye(nf), (self.nw, nf, nf)).copy()
        sens = np.zeros((self.nw, self.L, nf, nf))
        h = self.h
        Jk = jac(0)
        for k in range(self.L):
            sens[:, k] = Phi
            if k == self.L - 1:
                break
            Jn = jac(k + 1)
            Jm = 0.5 * (Jk + Jn)
            k1 = Jk @ Phi
            k2 = Jm @ (Phi + 0.5 * h * k1)
            k3 = Jm @ (Phi + 0.5 * h * k2)
            k4 = Jn @ (Phi + h * k3)
            Phi = Phi + (h / 6.0) * (k1 + 2 * (k2 + k3) + k4)
            Jk = Jn
        # outputs: angles and rates are states, height is -z; the accelerometer's lever arm is
        # second order (no free-response sensitivity)
        rows = {"phi": 6, "theta": 7, "psi": 8, "p": 9, "q": 10, "r": 11, "height": 2}
        Jw = np.zeros((self.nw, self.p, nf, self.L))
        for i, o in enumerate(self.names):
            st = rows.get(o)
            if st in pos:
                Jw[:, i] = sens[:, :, pos[st], :].transpose(0, 2, 1) * (-1.0 if o == "height" else 1.0)
        #: the body's free response at the outputs, before the sensors (nw, p, nf, L); the
        #: sensors (each candidate's own lags) act on it in :meth:`_basis`
        self._Jfree = Jw
        self._bases = {}

    def state_trajectory(self, fx: vm.Effects) -> np.ndarray:
        """Body states of vehicle ``fx`` simulated from the anchors, window by window,
        (12, n_used)."""
        nw, L, h = self.nw, self.L, self.h
        T, Th = vm.motor_thrusts(self.rec.U, h, self.vehicle, fx, t0=self.rec.t[0])
        idx_T = self.starts[None, :] + np.arange(L + 1)[:, None]
        idx_h = self.starts[None, :] + np.arange(L)[:, None]
        body = vm.Body(self.vehicle, self.rig, vm.Rows.of([fx] * nw))
        S, _ = vm.body_simulate(self.anchors, T[idx_T].transpose(0, 2, 1),
                                Th[idx_h].transpose(0, 2, 1), h, body)
        return S[:L].transpose(1, 2, 0).reshape(12, nw * L)

    def _lag_key(self, fx: vm.Effects) -> tuple:
        """Each output's sensor lag cutoffs [rad/s] in ``fx``: (stated, effect's), None where
        there is none."""
        return tuple((fx.sensors.get(o, {}).get("sensor_lag"), fx.sensors.get(o, {}).get("extra_lag"))
                     for o in self.names)

    def _basis(self, lags: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What each window's free initial state can do to the weighted outputs, for sensor lags
        ``lags`` (per output): ``(V, Q, Qt, m)``.

        ``V`` (nw, p, L): per output, the unit free response of its sensor's own state (a
        first-order lag's a^k, a^k = exp(-w h k), of the slower of two lags in series; without
        a lag the first sample, the limit of a^k as w grows, so every candidate has the same
        free states and a lag earns no free parameter).  A lag's state at a window start is as
        unknown as the body's: the lag's response to what came before the window, which the
        window's simulation cannot know.
        ``Q`` (nw, pL, r): an orthonormal basis of the body's free response through the
        sensors (base delays and holds, these lags), orthogonal to ``V``; ``Qt`` its transpose.
        ``m`` (nw, p): what the two absorb of each output's scored samples (the projection's trace
        after the burn-in).  Cached per ``lags``.
        """
        got = self._bases.get(lags)
        if got is not None:
            return got
        nw, p, L = self.nw, self.p, self.L
        J = self._Jfree.copy()  # (nw, p, nf, L)
        V = np.zeros((nw, p, L))
        for i, o in enumerate(self.names):
            spec = self._spec(o, self.base)
            spec.pop("sensor_lag", None)
            spec.pop("extra_lag", None)
            ws = [w for w in lags[i] if w is not None and np.isfinite(w)]
            spec.update({k: w for k, w in zip(("sensor_lag", "extra_lag"), lags[i])
                         if w is not None and np.isfinite(w)})
            if ws:
                V[:, i] = np.exp(-min(ws) * self.h * np.arange(L))[None, :]
            else:
                V[:, i, 0] = 1.0
            if spec:
                J[:, i] = self._sensor(J[:, i], spec, o)
            hold = {"rate_hz": spec["rate_hz"]} if "rate_hz" in spec else {}
            if hold:
                V[:, i] = self._sensor(V[:, i], hold, o)
        J /= self.sigma[None, :, None, None]
        n = np.linalg.norm(V, axis=2, keepdims=True)
        V = np.where(n > 0, V / np.where(n > 0, n, 1.0), 0.0)
        J -= V[:, :, None, :] * np.sum(V[:, :, None, :] * J, axis=3, keepdims=True)
        Jw = J.transpose(0, 1, 3, 2).reshape(nw, p * L, -1)
        U, s, _ = np.linalg.svd(Jw, full_matrices=False)  # (nw, pL, nf), (nw, nf)
        keep = s > s[:, :1] * 1e-8
        Q = np.ascontiguousarray(U * keep[:, None, :])
        # what the free states absorb of each output's scored samples: the projection's trace
        # there, per window (nw, p)
        b = self.burn
        m = np.sum(V[:, :, b:] ** 2, axis=2) + np.sum(
            Q.reshape(nw, p, L, -1)[:, :, b:] ** 2, axis=(2, 3))
        got = (V, Q, np.ascontiguousarray(Q.transpose(0, 2, 1)), m)
        if len(self._bases) >= 64:
            self._bases.pop(next(iter(self._bases)))
        self._bases[lags] = got
        return got

    # -- simulation ---------------------------------------------------------------------------
    def simulate(self, fxs: list[vm.Effects], anchors: list[np.ndarray] | None = None) -> np.ndarray:
        """Sensor outputs of each vehicle in every window from its anchors, (nw, c, p, L).

        Vehicles that differ only in their sensors (IMU mount, biases, sensor lags) share one
        body simulation; motor thrusts are computed once per distinct input side.
        """
        c = len(fxs)
        anchors = anchors if anchors is not None else [self.anchors] * c
        nw, L, h = self.nw, self.L, self.h
        dyn: dict = {}
        owner = []
        for fx, a in zip(fxs, anchors):
            k = _input_key(fx)
            dk = (k, fx.cg, fx.drag_lin, fx.drag_quad, fx.damping, fx.friction, id(a))
            if dk not in dyn:
                dyn[dk] = (len(dyn), fx, a, k)
            owner.append(dyn[dk][0])
        dyns = sorted(dyn.values(), key=lambda d: d[0])
        members: dict[int, list[int]] = {}
        for j, d in enumerate(owner):
            members.setdefault(d, []).append(j)
        out = np.empty((nw, c, self.p, L))
        per_chunk = max(1, CHUNK_ROWS // nw)
        for d0 in range(0, len(dyns), per_chunk):
            part = dyns[d0:d0 + per_chunk]
            thr = [self._thrusts(d[1], d[3]) for d in part]
            T = np.concatenate([t[0] for t in thr], axis=2)
            Th = np.concatenate([t[1] for t in thr], axis=2)
            rows = vm.Rows.of([d[1] for d in part])
            rows = vm.Rows(*(None if a is None else np.repeat(a, nw, axis=0)
                             for a in (rows.cg, rows.drag_lin, rows.drag_quad, rows.damping,
                                       rows.friction)))
            body = vm.Body(self.vehicle, self.rig, rows, horizontal=False)
            s0 = np.concatenate([d[2] for d in part], axis=1)
            S, D = vm.body_simulate(s0, T, Th, h, body)
            S, D, T = S[:L], D[:L], T[:L]
            cands = [j for d in part for j in members[d[0]]]
            pos = {d[0]: q for q, d in enumerate(part)}
            if len(cands) == len(part):
                Sg, Dg, Tg = S, D, T
            else:
                rows_idx = np.concatenate([pos[owner[j]] * nw + np.arange(nw) for j in cands])
                Sg, Dg, Tg = S[:, :, rows_idx], D[:, :, rows_idx], T[:, :, rows_idx]
            mounts = np.repeat(np.array([fxs[j].imu_rotation for j in cands], float), nw, axis=0)
            gb = np.repeat(np.array([fxs[j].gyro_bias for j in cands], float), nw, axis=0)
            ab = np.repeat(np.array([fxs[j].accel_bias for j in cands], float), nw, axis=0)
            cg = np.repeat(np.array([fxs[j].cg for j in cands], float), nw, axis=0)
            g = self.vehicle.gravity_m_s2
            eo = np.repeat(np.array([fxs[j].euler_offset(g) for j in cands], float), nw, axis=0)
            Y = vm.sensor_readings(Sg, Dg, Tg, self.vehicle, self.rig, mounts, gb, ab, cg,
                                   self.names, eo)  # {name: (L, cands x windows)}
            for i, name in enumerate(self.names):
                out[:, cands, i, :] = Y[name].reshape(L, len(cands), nw).transpose(2, 1, 0)
            for j in cands:
                if "psi" in self.names and fxs[j].yaw_settles:  # the window times only then
                    out[:, j, self.names.index("psi")] += fxs[j].euler_settling(self.window_times())
                self._sensors(out[:, j], fxs[j])
            del S, D, T, Th, Sg, Dg, Tg, Y
        return out

    def window_times(self) -> np.ndarray:
        """Each window's sample times from the record's start [s], (nw, L)."""
        return self.rec.t[self.starts[:, None] + np.arange(self.L)] - self.rec.t[0]

    def _thrusts(self, fx: vm.Effects, key) -> tuple[np.ndarray, np.ndarray]:
        """Motor thrusts of ``fx``'s input side in window layout, (L+1, 4, nw) and (L, 4, nw)
        (cached: most candidates share their input side with a few others)."""
        got = self._thrust_cache.get(key)
        if got is None:
            T, Th = vm.motor_thrusts(self.rec.U, self.h, self.vehicle, fx, t0=self.rec.t[0])
            idx_T = self.starts[None, :] + np.arange(self.L + 1)[:, None]  # (L+1, nw)
            idx_h = self.starts[None, :] + np.arange(self.L)[:, None]
            got = (np.ascontiguousarray(T[idx_T].transpose(0, 2, 1)),
                   np.ascontiguousarray(Th[idx_h].transpose(0, 2, 1)))
            if len(self._thrust_cache) >= 48:
                self._thrust_cache.pop(next(iter(self._thrust_cache)))
            self._thrust_cache[key] = got
        return got

    def _spec(self, o: str, fx: vm.Effects) -> dict:
        """Output ``o``'s sensor in ``fx`` for the replay: its delay, lag and the update rate
        the card states or the record shows (no quantisation: rounding the prediction would
        make every fit's cost a staircase; the rounding is measurement noise here)."""
        spec = dict(fx.sensors.get(o, {}))
        spec.pop("quantization", None)
        rate = self._sensor_rates.get(o)
        if rate is not None and "rate_hz" not in spec:
            spec["rate_hz"] = rate["rate_hz"]
        return spec

    def _sensor(self, Y: np.ndarray, spec: dict, o: str) -> np.ndarray:
        """Sensor ``spec`` of output ``o`` on ``Y`` (nw, ..., L), every window at once: delay and
        lag (:func:`bench.plants.vehicle_model.apply_sensor`, which needs only the step), then the
        hold between updates at the windows' absolute update instants."""
        inner = {k: v for k, v in spec.items() if k != "rate_hz"}
        if inner:
            Y = vm.apply_sensor(Y, self.rec.t[:self.L], inner, quantize=False)
        if "rate_hz" in spec:
            lo, hi, frac = self._hold_index(o, spec["rate_hz"])
            shape = (Y.shape[0],) + (1,) * (Y.ndim - 2) + (self.L,)
            lo, hi, frac = lo.reshape(shape), hi.reshape(shape), frac.reshape(shape)
            Y = (np.take_along_axis(Y, np.broadcast_to(lo, Y.shape), -1) * (1.0 - frac)
                 + np.take_along_axis(Y, np.broadcast_to(hi, Y.shape), -1) * frac)
        return Y

    def _hold_index(self, o: str, rate_hz: float):
        """Per window, the samples (and fraction between them) a held output shows: the last
        update instant ``phase + j / rate_hz`` at or before each sample, (nw, L) each (as
        :func:`bench.plants.vehicle_model.apply_sensor` holds)."""
        key = (o, rate_hz)
        got = self._holds.get(key)
        if got is None:
            rate = self._sensor_rates.get(o)
            phase = rate["phase"] if rate else 0.0
            tw = self.rec.t[self.starts[:, None] + np.arange(self.L)[None, :]]
            period = 1.0 / rate_hz
            j = np.floor((tw - phase) / period + 1e-9)
            tu = phase + j * period
            idx = np.clip((tu - tw[:, :1]) / (tw[:, 1:2] - tw[:, :1]), 0.0, self.L - 1.0)
            lo = np.floor(idx).astype(int)
            got = (lo, np.minimum(lo + 1, self.L - 1), idx - lo)
            self._holds[key] = got
        return got

    def _sensors(self, Y: np.ndarray, fx: vm.Effects) -> np.ndarray:
        """Each output's sensor (:meth:`_spec`) on ``Y`` (nw, p, L), in place."""
        for i, o in enumerate(self.names):
            spec = self._spec(o, fx)
            if spec:
                Y[:, i] = self._sensor(Y[:, i], spec, o)
        return Y

    # -- scoring ------------------------------------------------------------------------------
    def residuals(self, fxs: list[vm.Effects]) -> np.ndarray:
        """Weighted residual after each window's free initial state, (c, nw, p L): zero on each
        window's burn-in, each output scaled by sqrt(scored / (scored - absorbed))."""
        E = self.simulate(fxs)  # (nw, c, p, L): the prediction, turned into the residual in place
        b, L = self.burn, self.L
        np.subtract(self.Yw.transpose(1, 0, 2)[:, None], E, out=E)
        E *= (1.0 / self.sigma)[None, None, :, None]
        groups: dict[tuple, list[int]] = {}
        for j, fx in enumerate(fxs):
            groups.setdefault(self._lag_key(fx), []).append(j)
        for lags, idx in groups.items():
            V, Q, Qt, m = self._basis(lags)
            n = float(self.nw * (L - b))
            dof = np.sqrt(n / np.maximum(n - np.sum(m, axis=0), 1.0))  # (p,)
            part = E if len(groups) == 1 else E[:, idx]
            part -= np.sum(part * V[:, None], axis=3, keepdims=True) * V[:, None]
            flat = part.reshape(self.nw, len(idx), -1)
            flat -= (flat @ Q) @ Qt  # batched over windows (BLAS)
            part[..., :b] = 0.0
            part *= dof[None, None, :, None]
            if len(groups) > 1:
                E[:, idx] = part
        return E.reshape(self.nw, len(fxs), -1).transpose(1, 0, 2)

    def sse_outputs(self, R: np.ndarray, windows: np.ndarray | None = None) -> np.ndarray:
        """Unweighted SSE per output, (c, p), optionally over some windows only."""
        Rw = R.reshape(R.shape[0], self.nw, self.p, self.L)
        if windows is not None:
            Rw = Rw[:, windows]
        return np.sum(Rw * Rw, axis=(1, 3)) * self.sigma[None] ** 2

    def series(self, R: np.ndarray) -> np.ndarray:
        """Unweighted residual per output, (p, n_used), of one candidate's ``R`` (nw, p L) (zero
        on the burn-ins, with its degrees-of-freedom scale, see :meth:`residuals`)."""
        Rw = R.reshape(self.nw, self.p, self.L) * self.sigma[None, :, None]
        return Rw.transpose(1, 0, 2).reshape(self.p, self.n_used)

    @property
    def n_scored(self) -> int:
        """Scored samples per output (every window's after its burn-in)."""
        return self.nw * (self.L - self.burn)

    # -- free run -----------------------------------------------------------------------------
    def free_run(self, fx: vm.Effects, segment_s: float = 10.0) -> np.ndarray:
        """Prediction from one fitted body state per long segment, (p, n_used).

        Segments of ``segment_s`` (ours: 10 s) are simulated from their first window's anchor,
        re-fitted (Gauss-Newton, three passes) to the whole segment: what a user sees
        when the corrected vehicle flies the recorded commands.
        """
        m = max(1, min(int(round(segment_s / (self.L * self.h))), self.nw))
        big = replace_windows(self, m)
        seg_starts = [i * m for i in range(big.nw)]
        anchors = self.anchors[:, seg_starts].copy()
        pred = None
        steps = {2: 1e-3, 5: 1e-3, 6: 1e-4, 7: 1e-4, 8: 1e-4, 9: 1e-4, 10: 1e-4, 11: 1e-4}
        for it in range(4):
            sets = [anchors]
            for s in self.free:
                a = anchors.copy()
                a[s] += steps[s]
                sets.append(a)
            Yh = big.simulate([fx] * len(sets), sets).transpose(1, 2, 0, 3)  # (c, p, nw, L)
            pred = Yh[0]
            if it == 3:
                break
            E = ((big.Yw[None] - Yh[:1]) / self.sigma[None, :, None, None])[0]
            J = (Yh[1:] - Yh[:1]) / np.array([steps[s] for s in self.free])[:, None, None, None] \
                / self.sigma[None, :, None, None]
            for w in range(big.nw):
                Jm = J[:, :, w].reshape(len(self.free), -1).T
                dx = np.linalg.lstsq(Jm, E[:, w].reshape(-1), rcond=1e-8)[0]
                anchors[self.free, w] += np.clip(dx, -0.5, 0.5)
        full = pred.reshape(self.p, -1)
        out = np.full((self.p, self.n_used), np.nan)
        k = min(full.shape[1], self.n_used)
        out[:, :k] = full[:, :k]
        return out


def subset(r: VehicleReplay, windows: np.ndarray) -> VehicleReplay:
    """A shallow copy of ``r`` restricted to some of its windows (a held-out fold)."""
    sub = object.__new__(VehicleReplay)
    sub.__dict__.update(r.__dict__)
    w = np.flatnonzero(np.asarray(windows)) if np.asarray(windows).dtype == bool else \
        np.asarray(windows)
    sub.starts = r.starts[w]
    sub.nw = w.size
    sub.n_used = sub.nw * r.L
    sub.Yw = r.Yw[:, w]
    sub.anchors = r.anchors[:, w]
    sub._Jfree = r._Jfree[w]
    sub._bases = _WindowSlice(r._bases, w)
    sub._holds = _WindowSlice(r._holds, w)
    sub._thrust_cache = {}
    return sub


class _WindowSlice(dict):
    """A parent replay's per-window cache (tuples of arrays indexed by window first), sliced to
    some windows on first use: a fold or a segment needs a few of the parent's bases, and
    copying all of them (up to 64 of a few MB) cost more than the refits on the subset."""

    def __init__(self, parent: dict, windows: np.ndarray):
        super().__init__()
        self.parent, self.windows = parent, windows

    def get(self, key, default=None):
        if key in self:
            return self[key]
        got = self.parent.get(key)
        if got is None:
            return default
        got = self[key] = tuple(a[self.windows] for a in got)
        return got


def replace_windows(r: VehicleReplay, m: int) -> VehicleReplay:
    """A shallow copy of ``r`` whose windows are ``m`` of its own long (for free runs)."""
    big = object.__new__(VehicleReplay)
    big.__dict__.update(r.__dict__)
    big.L = r.L * m
    big.nw = max(1, r.nw // m)
    big.n_used = big.nw * big.L
    big.starts = r.k0 + np.arange(big.nw) * big.L
    big.used = slice(r.k0, r.k0 + big.n_used)
    big.Yw = big._windows(r.rec.Y)
    big._thrust_cache = {}
    big._holds = {}
    big._bases = {}
    del big._Jfree  # no residuals on these windows (free runs only)
    return big


def _input_key(fx: vm.Effects) -> tuple:
    """What the motor thrusts depend on."""
    return (fx.efficiency, fx.cutoff, fx.thrust_drift, fx.delay,
            tuple(sorted((a, tuple(sorted(e.items()))) for a, e in fx.axis.items())))
