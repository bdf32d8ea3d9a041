"""Numerical linearisation of the quadrotor (Python plant or FMU) around hover, eq. (12)-(13).

Usage: ``print(format_table(linearize("fmu")))`` (``bench linearize``): per axis the gain and
poles, against eq. (28)-(31).

Both plants are treated as black boxes the same way, through their public interface only: the
initial-state parameters (``x0`` .. ``r0``, ``thrust0_i``) and one communication step.  With the
coordinates xi = (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r, T1..T4) -- all of them outputs --
central differences give the one-step map's Jacobians Phi = d xi(h) / d xi(0), Gamma = d xi(h) /
d u around the trim (level, at rest, each motor at m g / 4, f_tCMD = m g / (4 b_T)).  The
continuous model follows exactly from the matrix logarithm of the ZOH block matrix,

    [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h),

(up to the RK4 error of the plants' own integration, ~(omega_m h_sub)^5).  Each axis' transfer
function is the minimal realisation of (A, B[:, j], C[i, :]) -- computed by Krylov (Arnoldi)
bases of the controllable and observable subspaces, so no slycot is needed -- and is reported as
its gain K and poles, to compare with K / (s^2 (s + omega_m)) of eq. (28)-(31).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bench.blocks.fmu_build import ensure_fmu
from bench.errors import ConfigError, FMUError, nearest
from bench.fmi import instantiate, open_fmu
from bench.plants.linear import AXES, PAPER_GAINS

#: linearisation coordinates (all are plant outputs) and the parameters that set them initially
COORDS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
          "thrust_1", "thrust_2", "thrust_3", "thrust_4")
INIT_PARAMS = ("x0", "y0", "z0", "vx0", "vy0", "vz0", "phi0", "theta0", "psi0", "p0", "q0", "r0",
               "thrust0_1", "thrust0_2", "thrust0_3", "thrust0_4")
INPUTS = ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")
#: axis -> (input, output) of eq. (28)-(31)
AXIS_IO = {"roll": ("tau_x_cmd", "phi"), "pitch": ("tau_y_cmd", "theta"),
           "yaw": ("tau_z_cmd", "psi"), "altitude": ("f_t_cmd", "z")}


@dataclass
class AxisResult:
    """Transfer function of one axis: ``gain / prod(s - pole)`` (monic denominator)."""

    axis: str
    input: str
    output: str
    gain: float
    poles: list[complex]
    paper_gain: float
    model_gain: float  # from the parameters, VehicleParams.axis_gain (313.7 for altitude)

    @property
    def paper_error_pct(self) -> float:
        """``|gain - paper_gain| / |paper_gain|`` [%]."""
        return 100.0 * abs(self.gain - self.paper_gain) / abs(self.paper_gain)

    def to_dict(self) -> dict:
        """Plain JSON types (poles as ``{re, im}``), with :attr:`paper_error_pct`."""
        d = asdict(self)
        d["poles"] = [{"re": p.real, "im": p.imag} for p in self.poles]
        d["paper_error_pct"] = self.paper_error_pct
        return d


@dataclass
class Linearization:
    """Continuous linear model around hover and the per-axis transfer functions."""

    source: str
    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...] = COORDS
    inputs: tuple[str, ...] = INPUTS
    axes: list[AxisResult] = field(default_factory=list)

    def axis(self, name: str) -> AxisResult:
        """The result of axis ``name`` (``roll``, ``pitch``, ``yaw``, ``altitude``)."""
        return next(a for a in self.axes if a.axis == name)

    def to_dict(self) -> dict:
        """Plain JSON types (``bench linearize --json``)."""
        return {"source": self.source, "states": list(self.states), "inputs": list(self.inputs),
                "A": self.A.tolist(), "B": self.B.tolist(),
                "axes": [a.to_dict() for a in self.axes]}


# -- black-box steppers: (initial coordinates, inputs) -> coordinates after one step ----------
class PythonStepper:
    """One step of :class:`bench.plants.quadrotor.QuadrotorBlock` from a given state."""

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.source = "python"

    def __call__(self, xi: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        from bench.plants.quadrotor import QuadrotorBlock

        init = {k: float(v) for k, v in zip(INIT_PARAMS[:12], xi[:12])}
        b = QuadrotorBlock("lin", params=self.vehicle, thrust0=[float(v) for v in xi[12:]], **init)
        for name, value in zip(INPUTS, u):
            b.u[b.input_index(name)] = value
        b.initialize(0.0)
        b.step(0.0, h)
        return np.array([b.y[b.output_index(n)] for n in COORDS])


class FMUStepper:
    """One step of the quadrotor FMU (FMI 2 or 3, through :mod:`bench.fmi`) from a given state.

    The archive is extracted once (bounded, contained; removed by :meth:`close`) and one
    instance is reset before every step, so each call starts from the same parameters.
    """

    def __init__(self, path: str | Path, parameters: dict[str, float] | None = None):
        self.path = ensure_fmu(path)
        self.source = str(path)
        self.archive = open_fmu(self.path)
        try:
            self.vr = {v.name: v.valueReference for v in self.archive.md.modelVariables}
            missing = [n for n in (*COORDS, *INIT_PARAMS, *INPUTS, "motors_at_hover") if n not in self.vr]
            if missing:
                raise FMUError(f"{path}: not the bench quadrotor FMU (no variable(s) "
                               f"{', '.join(missing)})")
            self.parameters = dict(parameters or {})
            for name in self.parameters:
                if name not in self.vr:
                    raise ConfigError(f"{path}: unknown FMU parameter {name!r}{nearest(name, self.vr)}")
            self.fmu = instantiate(self.archive, "linearize")
        except BaseException:
            self.archive.close()
            raise
        self._fresh = True

    def _set(self, names, values) -> None:
        self.fmu.set_float64([self.vr[n] for n in names], list(values))

    def _get(self, names) -> np.ndarray:
        return np.array(self.fmu.get_float64([self.vr[n] for n in names]))

    def __call__(self, xi: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        fmu = self.fmu
        if not self._fresh:
            fmu.reset()
        self._fresh = False
        if self.parameters:
            self._set(list(self.parameters), list(self.parameters.values()))
        self._set(["motors_at_hover", *INIT_PARAMS], [0.0, *xi])
        fmu.enter_initialization_mode(start_time=0.0)
        self._set(INPUTS, u)
        fmu.exit_initialization_mode()
        outcome = fmu.do_step(0.0, h)
        if not outcome.completed:
            raise FMUError(f"{self.source}: FMU stopped while linearising: {outcome.reason}"
                           f"{fmu.last_log()}")
        return self._get(COORDS)

    def parameter(self, name: str) -> float:
        """The FMU's current value of the Float64 variable ``name`` (in its declared unit)."""
        return float(self._get([name])[0])

    def close(self) -> None:
        """Free the instance and remove the extracted archive."""
        with self.fmu:
            pass
        self.archive.close()


# -- the numerics ---------------------------------------------------------------------------
def jacobians(step, xi0: np.ndarray, u0: np.ndarray, h: float, *, rel: float = 1e-6):
    """Central-difference Jacobians of the one-step map: (Phi, Gamma)."""
    n, m = xi0.size, u0.size
    Phi = np.zeros((n, n))
    Gam = np.zeros((n, m))
    for j in range(n):
        d = rel * max(1.0, abs(xi0[j]))
        e = np.zeros(n)
        e[j] = d
        Phi[:, j] = (step(xi0 + e, u0, h) - step(xi0 - e, u0, h)) / (2 * d)
    for j in range(m):
        d = rel * max(1.0, abs(u0[j]))
        e = np.zeros(m)
        e[j] = d
        Gam[:, j] = (step(xi0, u0 + e, h) - step(xi0, u0 - e, h)) / (2 * d)
    return Phi, Gam


def continuous_from_zoh(Phi: np.ndarray, Gam: np.ndarray, h: float):
    """(A, B) with expm([[A, B], [0, 0]] h) = [[Phi, Gam], [0, I]] (principal logarithm)."""
    from scipy.linalg import logm

    n, m = Gam.shape
    M = np.eye(n + m)
    M[:n, :n] = Phi
    M[:n, n:] = Gam
    L = np.real(logm(M)) / h
    return L[:n, :n], L[:n, n:]


def _krylov_basis(A: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of span{b, A b, A^2 b, ...} (Arnoldi with re-orthogonalisation)."""
    scale = max(1.0, np.linalg.norm(A, 2))
    basis: list[np.ndarray] = []
    v = b / np.linalg.norm(b)
    for _ in range(A.shape[0]):
        for q in basis:
            v = v - (q @ v) * q
        for q in basis:  # second pass: classical Gram-Schmidt loses orthogonality otherwise
            v = v - (q @ v) * q
        nv = np.linalg.norm(v)
        if nv <= tol:
            break
        v = v / nv
        basis.append(v)
        v = A @ v / scale
    return np.array(basis).T


def siso_minimal(A: np.ndarray, b: np.ndarray, c: np.ndarray, *, tol: float = 1e-7):
    """Minimal realisation (Am, bm, cm) of the SISO system (A, b, c)."""
    Q = _krylov_basis(A, b, tol)          # controllable subspace
    A1, b1, c1 = Q.T @ A @ Q, Q.T @ b, c @ Q
    P = _krylov_basis(A1.T, c1, tol)      # its observable part
    return P.T @ A1 @ P, P.T @ b1, c1 @ P


def axis_result(axis: str, A, B, vehicle) -> AxisResult:
    """Gain and poles of one axis from the full linear model."""
    inp, out = AXIS_IO[axis]
    Am, bm, cm = siso_minimal(A, B[:, INPUTS.index(inp)], np.eye(len(COORDS))[COORDS.index(out)])
    poles = np.linalg.eigvals(Am)
    # strictly proper with relative degree = order (no finite zeros): the gain is the first
    # non-zero Markov parameter c A^(n-1) b, i.e. the numerator of gain / prod(s - p)
    k = Am.shape[0]
    gain = float(cm @ np.linalg.matrix_power(Am, k - 1) @ bm) if k else 0.0
    order = np.argsort([abs(p) for p in poles])
    return AxisResult(axis=axis, input=inp, output=out, gain=gain,
                      poles=[complex(_clean(p.real), _clean(p.imag)) for p in poles[order]],
                      paper_gain=PAPER_GAINS[axis], model_gain=vehicle.axis_gain(axis))


def _clean(v: float, eps: float = 1e-6) -> float:
    """Numerical zeros (|v| < eps) as 0.0, for readable poles."""
    return 0.0 if abs(v) < eps else float(v)


def linearize(target: str = "python", *, params=None, overrides: dict | None = None,
              h: float = 0.01) -> Linearization:
    """Linearise the Python plant (``target="python"``) or a quadrotor FMU (a ``.fmu`` path, or
    ``"fmu"`` for the shipped ``bench:quadrotor.fmu``) around hover.

    Parameters
    ----------
    params : path, optional
        Vehicle file (default the paper's vehicle); for an FMU its values are set as parameters.
    overrides : dict, optional
        Vehicle parameters replacing the file's.
    h : float
        Step of the one-step map [s] (the plants sub-step at 1 ms internally).
    """
    from bench.plants.quadrotor import resolve_vehicle

    vehicle = resolve_vehicle(params, overrides)
    hover_thrust = vehicle.mass_kg * vehicle.gravity_m_s2 / 4.0
    xi0 = np.zeros(len(COORDS))
    xi0[12:] = hover_thrust
    u0 = np.array([vehicle.hover_command, 0.0, 0.0, 0.0])
    closer = None
    if target == "python":
        step = PythonStepper(vehicle)
    else:
        path = "bench:quadrotor.fmu" if target == "fmu" else str(target)
        if not path.endswith(".fmu"):
            raise ConfigError(f"target: expected 'python', 'fmu' or a .fmu file, got {target!r}")
        params_for_fmu = {k: v for k, v in vehicle.model_dump().items() if k != "delay_s"}
        step = FMUStepper(path, params_for_fmu)
        closer = step.close
    try:
        Phi, Gam = jacobians(step, xi0, u0, h)
    finally:
        if closer:
            closer()
    A, B = continuous_from_zoh(Phi, Gam, h)
    lin = Linearization(source=step.source, A=A, B=B)
    lin.axes = [axis_result(a, A, B, vehicle) for a in AXES]
    return lin


def format_table(lin: Linearization) -> str:
    """Human table: per axis gain, the paper's value, error and poles."""
    rows = [f"linearised {lin.source} around hover (eq. 12-13); model K / prod(s - p)",
            f"{'axis':<9}{'input':<11}{'output':<7}{'gain':>10}{'params':>9}{'paper':>9}"
            f"{'err %':>7}  poles"]
    for a in lin.axes:
        poles = ", ".join(_fmt_pole(p) for p in a.poles)
        rows.append(f"{a.axis:<9}{a.input:<11}{a.output:<7}{a.gain:>10.1f}{a.model_gain:>9.1f}"
                    f"{a.paper_gain:>9.1f}{a.paper_error_pct:>7.2f}  {poles}")
    rows.append("gain: numerical linearisation; params: eq. (28)-(31) from the parameters; paper: as "
                "printed (altitude 313.5, 313.7 from the paper's parameters); err % vs paper")
    return "\n".join(rows)


def _fmt_pole(p: complex) -> str:
    if p.imag == 0:
        return f"{p.real:.4g}"
    return f"{p.real:.4g}{p.imag:+.4g}j"



