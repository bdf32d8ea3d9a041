"""Design models and synthesis: LQR servo gains, Kalman gains, margins, Padé delay.

Every model here is built from :class:`bench.vehicle.VehicleParams` through
``VehicleParams.axis_gain`` (eq. 28-31), so identification results flow straight into design.

Design models (Hong et al. 2023):

* ``motor`` -- angle, rate, motor-driven acceleration: K / (s^2 (s + omega_m)) (eq. 28-31), the
  Kalman model of eq. (22)-(25): A = [[0,1,0],[0,0,1],[0,0,-omega_m]], B = G = [0,0,K].
* ``rigid`` -- angle, rate only, the motor taken as instantaneous: (K/omega_m) / s^2 (eq. 14-17).
* ``double_integrator`` -- the position outer loop, x/theta = -g/s^2, y/phi = g/s^2 (eq. 18-19);
  the design uses the gain ``g`` (the sign is applied by the position block).

LQ servo (Fig. 8): the integral of the tracking error ``xi' = r - y`` is appended to the state, and
``u = -K [x; xi]`` with K the LQR gain.  Weights are ordered as the paper prints them (state
weights first, the integral weight last).

Decisions
---------
The gains a run needs (:func:`lqr_gain`, :func:`kalman_gain`, :func:`discrete_kalman`) come from
scipy.linalg's Riccati solvers, called exactly as python-control's ``lqr``/``lqe`` call them when
slycot is absent (``solve_continuous_are``, then ``solve(R, B' X)`` and ``eig(A - B K)``); a test
holds them to python-control's results.  The solutions are kept in the gains cache
(:mod:`bench.control.gains_cache`), keyed by the matrices they solve, after the checks of the
problem (which run every time: they are what names a bad file).  Importing python-control costs
1.5-1.9 s here (it imports scipy.signal and matplotlib), ten times the simulation of a test case,
so it stays in the analysis
functions only (margins, Padé delay, transfer-function loops: ``bench design`` and the paper's
tables).  scipy.linalg is imported by the solvers themselves, which only a cache miss calls: a
run whose gains are cached (every run after a case's first) does not import it (0.06-0.1 s of
start-up here, with the ``scipy._lib`` machinery it pulls in).

Altitude sign (ours, documented in README): the paper's z points down with gain -313.5; we design
and estimate in *height* = -z (positive up) with gain +313.5.  The Kalman and LQ poles are the
same either way (the noise variances and quadratic weights do not see the sign).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bench.control.gains_cache import cached
from bench.errors import ConfigError
from bench.yamlio import describe

#: design model names and their state order
DESIGN_MODELS = {
    "motor": ("angle", "rate", "accel"),
    "rigid": ("angle", "rate"),
    "double_integrator": ("position", "velocity"),
}


def plant_gain(vehicle, axis: str) -> float:
    """Numerator K of K / (s^2 (s + omega_m)) for ``axis`` in the bench's sign convention.

    roll/pitch/yaw as eq. (28)-(30); altitude in *height* (up), so +4 b_T omega_m / m (eq. 31 with
    the sign flipped, see the module docstring).
    """
    k = vehicle.axis_gain(axis)
    return -k if axis == "altitude" else k


def axis_model(vehicle, axis: str, design_model: str = "motor"):
    """State-space (A, B, C) of one axis for design.

    Parameters
    ----------
    vehicle : VehicleParams
    axis : {"roll", "pitch", "yaw", "altitude", "position"}
    design_model : {"motor", "rigid", "double_integrator"}

    Returns
    -------
    A : ndarray (n, n)
    B : ndarray (n, 1)
        Input: the normalised command [1] (position: the tilt angle command [rad]).
    C : ndarray (1, n)
        The tracked output (angle [rad], height [m], position [m]).
    """
    if design_model == "double_integrator":
        g = vehicle.gravity_m_s2
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [g]]), np.array([[1.0, 0.0]])
    if axis == "position":
        raise ConfigError(f"axis position: expected design_model double_integrator, got {design_model!r}")
    k = plant_gain(vehicle, axis)
    w = vehicle.motor_cutoff_rad_s
    if design_model == "motor":
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -w]])
        return A, np.array([[0.0], [0.0], [k]]), np.array([[1.0, 0.0, 0.0]])
    if design_model == "rigid":
        return (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [k / w]]),
                np.array([[1.0, 0.0]]))
    raise ConfigError(f"design_model: expected one of {', '.join(DESIGN_MODELS)}, got {design_model!r}")


def servo_model(A, B, C, integrator: bool = True):
    """Augment (A, B) with the integral of the tracking error, xi' = r - C x (Fig. 8)."""
    if not integrator:
        return np.asarray(A, float), np.asarray(B, float)
    n = A.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, :n] = -C[0]
    Ba = np.vstack([B, [[0.0]]])
    return Aa, Ba


def _check_rank(M, n, what: str, where: str):
    if np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max())) < n:
        raise ConfigError(f"{where}{what}")


def controllability(A, B) -> np.ndarray:
    """Controllability matrix [B, AB, ..., A^(n-1) B] (python-control's ``ctrb``)."""
    cols = [np.asarray(B, float)]
    for _ in range(A.shape[0] - 1):
        cols.append(A @ cols[-1])
    return np.hstack(cols)


def observability(A, C) -> np.ndarray:
    """Observability matrix [C; CA; ...; C A^(n-1)] (python-control's ``obsv``)."""
    return controllability(np.asarray(A, float).T, np.asarray(C, float).T).T


def lqr_gain(A, B, Q, R, *, where: str = ""):
    """LQR gain ``u = -K x`` (as ``control.lqr``), after checking the problem is well posed.

    Parameters
    ----------
    A, B : ndarray
        Augmented design model.
    Q : sequence of float or ndarray
        State weights (a diagonal given as a list, or a full matrix).
    R : float or ndarray
        Input weight; must be positive definite.
    where : str
        Prefix for error messages (``file:line: ``).

    Returns
    -------
    K : ndarray (1, n)
    poles : ndarray (n,)
        eig(A - B K).

    Raises
    ------
    ConfigError
        Q of the wrong size or not positive semidefinite, R not positive definite, (A, B) not
        controllable.
    """
    n = A.shape[0]
    Qm = np.diag(np.asarray(Q, float)) if np.ndim(Q) == 1 else np.atleast_2d(np.asarray(Q, float))
    Rm = np.atleast_2d(np.asarray(R, float))
    if Qm.shape != (n, n):
        raise ConfigError(f"{where}Q: expected {n} weights for this design model "
                          f"(states + integrator), got {Qm.shape[0]}")
    if np.linalg.eigvalsh((Qm + Qm.T) / 2).min() < -1e-12:
        raise ConfigError(f"{where}Q: expected positive semidefinite weights, got {describe(Q)}")
    if Rm.shape != (B.shape[1], B.shape[1]) or np.linalg.eigvalsh((Rm + Rm.T) / 2).min() <= 0:
        raise ConfigError(f"{where}R: expected a positive definite input weight, got {describe(R)}")
    _check_rank(controllability(A, B), n, "design model is not controllable (check the plant "
                "gain and the integrator): LQR has no stabilising solution", where)
    return cached("lqr", (A, B, Qm, Rm), lambda: _riccati("LQR", where, _care_gain, A, B, Qm, Rm))


def _riccati(what: str, where: str, solve, *args):
    """``solve(*args)``; a Riccati equation without a usable solution (weights so small or large
    that a matrix is numerically singular, no stabilising solution) is one ConfigError."""
    try:
        out = solve(*args)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"{where}{what} design has no usable solution with these weights: "
                          f"{' '.join(str(exc).split())[:160]}") from None
    if not all(np.all(np.isfinite(np.asarray(x))) for x in (out if isinstance(out, tuple) else (out,))):
        raise ConfigError(f"{where}{what} design has no usable solution with these weights "
                          f"(non-finite gains)")
    return out


def _care_gain(A, B, Q, R):
    """K = R^-1 B' X with X the stabilising solution of the CARE, and eig(A - B K).

    The same three calls as python-control's ``care`` without slycot, so the results are the same.
    """
    from scipy.linalg import solve_continuous_are  # only on a gains-cache miss (module docstring)

    A, B = np.asarray(A, float), np.asarray(B, float)
    X = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ X)
    poles, _ = np.linalg.eig(A - B @ K)
    return K, poles


def kalman_gain(A, G, C, Qw, Rv, *, where: str = ""):
    """Continuous steady-state Kalman gain (eq. 22-25), as python-control's ``lqe``.

    The dual LQR problem: L' is the LQR gain of (A', C') with the weights G Qw G' and Rv.

    Returns
    -------
    L : ndarray (n, p)
    poles : ndarray (n,)
        eig(A - L C), the Kalman poles of Tables 3-4.
    """
    A, G, C = (np.atleast_2d(np.asarray(m, float)) for m in (A, G, C))
    Qm = np.atleast_2d(np.asarray(Qw, float))
    Rm = np.diag(np.asarray(Rv, float)) if np.ndim(Rv) == 1 else np.atleast_2d(np.asarray(Rv, float))
    if np.linalg.eigvalsh((Rm + Rm.T) / 2).min() <= 0:
        raise ConfigError(f"{where}estimator R: expected positive measurement variances, got "
                          f"{describe(Rv)}")
    if np.linalg.eigvalsh((Qm + Qm.T) / 2).min() < 0:
        raise ConfigError(f"{where}estimator Q: expected a non-negative process variance, got "
                          f"{describe(Qw)}")
    _check_rank(observability(A, C), A.shape[0], "estimator model is not observable from the "
                "measured outputs", where)
    LT, poles = cached("lqe", (A, G, C, Qm, Rm),
                       lambda: _riccati("Kalman", where, _care_gain, A.T, C.T, G @ Qm @ G.T, Rm))
    return LT.T, poles


def discrete_kalman(A, B, G, C, Qw, Rv, h: float):
    """Discrete steady-state Kalman filter on the ZOH (c2d) model at step ``h`` [s].

    The noise intensities are those of the continuous design: Qd = integral of
    e^{A tau} G Qw G' e^{A' tau} over one step (Van Loan), Rd = Rv / h.  With this choice the
    discrete filter's poles map (z = e^{s h}) onto the continuous Kalman poles of Tables 3-4 at
    any estimator rate, so the filter bandwidth the paper designed does not depend on the rate.

    Returns
    -------
    Ad, Bd : ndarray
        Discrete model.
    M : ndarray (n, p)
        Measurement-update gain (x+ = x- + M (y - C x-)).
    """
    Rd = (np.diag(np.asarray(Rv, float)) if np.ndim(Rv) == 1 else np.atleast_2d(Rv)) / h
    return cached("discrete_kalman", (A, B, G, C, np.atleast_2d(Qw), Rd, h),
                  lambda: _discrete_kalman(A, B, G, C, np.atleast_2d(Qw), Rd, h))


def _discrete_kalman(A, B, G, C, Qw, Rd, h: float):
    from scipy.linalg import expm, solve_discrete_are  # only on a gains-cache miss

    n = A.shape[0]
    Qc = G @ Qw @ G.T
    # Van Loan: expm of [[-A, Qc], [0, A']] h gives Phi and Qd together
    V = np.zeros((2 * n, 2 * n))
    V[:n, :n], V[:n, n:], V[n:, n:] = -A, Qc, A.T
    E = expm(V * h)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    Qd = (Qd + Qd.T) / 2
    M_ = np.zeros((n + 1, n + 1))
    M_[:n, :n], M_[:n, n:] = A, B
    Bd = expm(M_ * h)[:n, n:]
    P = _riccati("discrete Kalman", "", solve_discrete_are, Ad.T, C.T, Qd, Rd)  # a-priori cov.
    M = P @ C.T @ _riccati("discrete Kalman", "", np.linalg.inv, C @ P @ C.T + Rd)
    return Ad, Bd, M


def pade_ss(delay_s: float, order: int = 2):
    """State-space (A, B, C, D) of the ``order`` Padé approximation of a delay (Sec. 3.3.4)."""
    import control

    if delay_s <= 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    num, den = control.pade(delay_s, order)
    s = control.ss(control.tf(num, den))
    return (np.asarray(s.A), np.asarray(s.B), np.asarray(s.C), np.asarray(s.D))


@dataclass
class Loop:
    """A SISO loop broken at the controller output (states: everything in the loop).

    ``v`` is the command entering the actuator path, ``w`` what the controller produces from the
    loop's signals (reference zero); the loop closes with ``v = w``.  ``L(s) = -w/v``.
    """

    A: np.ndarray
    B: np.ndarray   # input v
    Cw: np.ndarray  # output w
    Dw: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))

    def closed_loop_poles(self) -> np.ndarray:
        # v = w = Cw x + Dw v  ->  v = (1 - Dw)^-1 Cw x
        gain = np.linalg.solve(np.eye(1) - self.Dw, self.Cw)
        return np.linalg.eigvals(self.A + self.B @ gain)

    def margins(self) -> dict:
        """Margins of L(s) = -w/v over every crossover (python-control, ``returnall``).

        Loops with three integrators (LQ servo, PID with I) are conditionally stable: besides
        the usual gain margin (how much the gain may *rise*, ``gain_margin_db`` > 0) they have a
        lower one (how much it may *fall*, ``gain_margin_low_db`` < 0).  The phase margin is the
        smallest over all gain crossovers.  ``None`` = no such crossover (infinite margin).
        """
        import control

        L = control.ss(self.A, self.B, -self.Cw, -self.Dw)
        with np.errstate(all="ignore"):
            gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=True)
        gm, pm = np.atleast_1d(gm).astype(float), np.atleast_1d(pm).astype(float)
        wpc, wgc = np.atleast_1d(wpc).astype(float), np.atleast_1d(wgc).astype(float)
        ok = np.isfinite(gm) & (gm > 1e-6) & (gm < 1e6)  # beyond +-120 dB: numerical crossings
        up = [(g, w) for g, w in zip(gm[ok], wpc[ok]) if g > 1]
        low = [(g, w) for g, w in zip(gm[ok], wpc[ok]) if g < 1]
        out = {"gain_margin_db": None, "phase_crossover_rad_s": None, "gain_margin_low_db": None,
               "phase_margin_deg": None, "gain_crossover_rad_s": None}
        if up:
            g, w = min(up)
            out["gain_margin_db"], out["phase_crossover_rad_s"] = float(20 * np.log10(g)), float(w)
        if low:
            g, _ = max(low)
            out["gain_margin_low_db"] = float(20 * np.log10(g))
        fin = np.isfinite(pm)
        if fin.any():
            i = int(np.argmin(np.where(fin, pm, np.inf)))
            out["phase_margin_deg"], out["gain_crossover_rad_s"] = float(pm[i]), float(wgc[i])
        return out


def lq_loop(A, B, C_meas, K, *, integrator: bool, estimator=None, delay_s: float = 0.0,
            estimator_delayed: bool = True) -> Loop:
    """Loop of an LQ servo around plant (A, B), optionally through a Kalman estimator and a delay.

    Parameters
    ----------
    A, B : ndarray
        Plant (design) model; its first state is the tracked output.
    C_meas : ndarray (p, n)
        Measured outputs (ignored without an estimator: full state feedback).
    K : ndarray (1, n [+1])
        LQ gain on [x; xi].
    estimator : (A_e, B_e, C_e, L) or None
        Continuous Kalman estimator (its model may equal the plant's).
    delay_s : float
        Transport delay between the controller and the plant (2nd-order Padé).
    estimator_delayed : bool
        Whether the estimator is fed the delayed command (what the plant receives, our choice) or
        the controller's output.
    """
    n = A.shape[0]
    Ap, Bp, Cp, Dp = pade_ss(delay_s)
    nd = Ap.shape[0]
    Kx, Ki = K[:, :n], K[:, n:] if integrator else np.zeros((1, 0))
    ni = 1 if integrator else 0
    ne = 0 if estimator is None else estimator[0].shape[0]
    N = nd + n + ne + ni
    Am = np.zeros((N, N))
    Bv = np.zeros((N, 1))
    idx_d, idx_x = slice(0, nd), slice(nd, nd + n)
    idx_e, idx_i = slice(nd + n, nd + n + ne), slice(nd + n + ne, N)
    # delay: xd' = Ap xd + Bp v ; u_plant = Cp xd + Dp v
    Am[idx_d, idx_d] = Ap
    Bv[idx_d] = Bp
    Am[idx_x, idx_x] = A
    Am[idx_x, idx_d] = B @ Cp
    Bv[idx_x] = B @ Dp
    Cw = np.zeros((1, N))
    Dw = np.zeros((1, 1))
    if estimator is None:
        Cw[:, idx_x] = -Kx
    else:
        Ae, Be, Ce, Le = estimator
        Am[idx_e, idx_e] = Ae - Le @ Ce
        Am[idx_e, idx_x] = Le @ C_meas
        if estimator_delayed:
            Am[idx_e, idx_d] = Be @ Cp
            Bv[idx_e] = Be @ Dp
        else:
            # the estimator sees w = controller output, itself -Kx xhat - Ki xi
            Am[idx_e, idx_e] += -Be @ Kx
            if ni:
                Am[idx_e, idx_i] += -Be @ Ki
        Cw[:, idx_e] = -Kx
    if ni:
        Am[idx_i, idx_x] = -np.eye(1, n)  # xi' = 0 - angle
        Cw[:, idx_i] = -Ki
    return Loop(Am, Bv, Cw, Dw)


def tf_loop(controller_tf, plant_tf, delay_s: float = 0.0) -> Loop:
    """Loop of a feedback controller C(s) (from the output, with the minus sign) around G(s)."""
    import control

    G = plant_tf
    if delay_s > 0:
        num, den = control.pade(delay_s, 2)
        G = control.tf(num, den) * G
    L = control.ss(control.minreal(controller_tf * G, verbose=False))
    return Loop(np.asarray(L.A), np.asarray(L.B), -np.asarray(L.C), -np.asarray(L.D))
