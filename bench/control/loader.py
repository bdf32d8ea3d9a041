"""Controller files -> designs -> blocks.

Usage::

    cfg = load_controller("controllers/roll_lqg.yaml")
    design = synthesize(cfg)                                   # gains, poles, estimator
    block = controller_block("controller", "controllers/roll_lqg.yaml", step_s=1e-3)

Public API (used by test cases and ``bench design``):

* :func:`load_controller` ``(path) -> ControllerFile`` -- validated, every error with file:line;
* :func:`synthesize` ``(cfg) -> Design`` -- design model, gains, poles, estimator;
* :func:`controller_block` ``(name, file, **overrides) -> Block`` (registry kind ``controller``);
* :func:`estimator_block` ``(name, file) -> Block | None`` (the file's ``estimator:`` section;
  ``None`` when it has none, and for position, whose estimator is inside the block).

Overrides replace top-level keys of the file (``rate_hz``, ``delay_s``, ``limits`` ...) and are
validated like the file; ``step_s`` (the master step [s]) is not a file key: with it, a rate
that is not a whole number of master steps is reported at construction, naming the file and
the ``rate_hz`` line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.control.config import ControllerFile
from bench.cosim.system import period_ticks_for
from bench.errors import ConfigError

#: position estimator defaults (ours: the paper gives no position noise values)
POSITION_ESTIMATOR = {"Q": 1e-2, "R": [1e-2]}


@dataclass
class Design:
    """Result of :func:`synthesize` (continuous design; the blocks discretise it)."""

    cfg: ControllerFile
    vehicle: object
    delay_s: float
    A: np.ndarray | None = None          # design model (without integrator)
    B: np.ndarray | None = None
    C: np.ndarray | None = None
    Aa: np.ndarray | None = None         # augmented (servo) model
    Ba: np.ndarray | None = None
    K: np.ndarray | None = None          # LQ gain on [x; xi]
    poles: np.ndarray | None = None      # eig(Aa - Ba K)
    est_A: np.ndarray | None = None      # Kalman model and gain
    est_B: np.ndarray | None = None
    est_C: np.ndarray | None = None
    est_L: np.ndarray | None = None
    est_poles: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    # Transfer functions (python-control) are for analysis only (``bench design``, margins): built
    # on first use, so that a run, which needs none of them, never imports python-control.
    @property
    def controller_tf(self):
        """PID/compensator C(s) with u = -C(s) y for r = 0; ``None`` for LQ designs."""
        cfg = self.cfg
        if cfg.type == "pid":
            from bench.control.pid import pid_tf

            return pid_tf(cfg.pid.inner.model_dump(), cfg.pid.outer.model_dump(),
                          cfg.pid.derivative_cutoff_hz)
        if cfg.type == "leadlag":
            import control

            from bench.control.compensator import zpk_tf

            return zpk_tf(cfg.compensator.inner.model_dump()) * (
                zpk_tf(cfg.compensator.outer.model_dump()) + control.tf("s"))
        return None

    @property
    def plant_tf(self):
        """The axis plant K / (s^2 (s + omega_m)) (eq. 28-31); ``None`` for position."""
        if self.cfg.axis == "position":
            return None
        import control

        from bench.control.design import plant_gain

        k = plant_gain(self.vehicle, self.cfg.axis)
        return control.tf([k], [1, self.vehicle.motor_cutoff_rad_s, 0, 0])


def _where(path, cfg_data, *keys) -> str:
    """``file:line: `` of the deepest of ``keys`` found in the line-tracked document."""
    line, node = None, cfg_data
    for key in keys:
        if not isinstance(node, dict) or key not in node:
            break
        line = getattr(node, "lines", {}).get(key, line)
        node = node[key]
    return f"{path}:{line}: " if line else f"{path}: "


def read_controller(path, overrides: dict | None = None):
    """Validated :class:`ControllerFile` and the line-tracked document it came from.

    No design is run (see :func:`load_controller` for that).
    """
    from bench.yamlio import load_yaml, validate

    p = Path(path)
    data = load_yaml(p)
    merged = data
    if overrides:
        if not isinstance(data, dict):
            raise ConfigError(f"{p}: expected a mapping of keys, got {type(data).__name__}")
        merged = {**data, **overrides}
    cfg = validate(ControllerFile, merged, source=str(p), lines_from=data)
    cfg._path = str(p)
    return cfg, data


def load_controller(path, **overrides) -> ControllerFile:
    """Read and validate a controller file (errors: one line each, with file:line)."""
    cfg, data = read_controller(path, overrides)
    # a design that cannot be synthesised is a bad file too: check it now, with the line
    synthesize(cfg, where_data=data)
    return cfg


def synthesize(cfg: ControllerFile, *, where_data=None) -> Design:
    """Design the controller of ``cfg`` (LQR and Kalman gains; PID/lead-lag need no synthesis).

    Raises
    ------
    ConfigError
        Non-positive-definite R, wrong number of weights, uncontrollable or unobservable design
        model, delay not a whole number of controller periods (with ``predict_delay``).
    """
    from bench.control import design as d
    from bench.control.kalman import estimator_model
    from bench.vehicle import load_vehicle

    path = getattr(cfg, "_path", "<controller>")
    veh = load_vehicle(cfg.vehicle)
    delay = cfg.delay_s if cfg.delay_s is not None else (
        0.0 if cfg.axis == "position" else getattr(veh.delay_s, cfg.axis))
    out = Design(cfg=cfg, vehicle=veh, delay_s=float(delay))
    if cfg.type in ("lqr", "lqg"):
        w = _where(path, where_data, "lq")
        _check_weights(cfg.lq, path, where_data)
        if cfg.design_model == "custom":
            A, B = np.asarray(cfg.model.A, float), np.asarray(cfg.model.B, float)
            C = np.eye(1, A.shape[0])
        else:
            A, B, C = d.axis_model(veh, cfg.axis, cfg.design_model)
        Aa, Ba = d.servo_model(A, B, C, cfg.lq.integrator)
        K, poles = d.lqr_gain(Aa, Ba, cfg.lq.Q, cfg.lq.R, where=w)
        out.A, out.B, out.C, out.Aa, out.Ba, out.K, out.poles = A, B, C, Aa, Ba, K, poles
        if cfg.lq.predict_delay:
            n = out.delay_s * cfg.rate_hz
            if abs(n - round(n)) > 1e-9 or round(n) < 1:
                raise ConfigError(f"{w}predict_delay: the delay {out.delay_s:g} s is not a whole "
                                  f"(>= 1) number of controller periods (1/{cfg.rate_hz:g} s)")
            out.extra["predict_steps"] = int(round(n))
    if cfg.estimator is not None or cfg.axis == "position":
        est = cfg.estimator
        w = _where(path, where_data, "estimator", "measure") if est and est.measure else \
            _where(path, where_data, "estimator")
        if cfg.axis == "position":
            Ae, Be, Ce = out.A, out.B, out.C
            Q = est.Q if est else POSITION_ESTIMATOR["Q"]
            R = est.R if est else POSITION_ESTIMATOR["R"]
        else:
            Ae, Be, Ce = estimator_model(veh, cfg.axis, est.measure)
            if cfg.design_model == "custom":
                if out.A.shape[0] != 3:
                    raise ConfigError(f"{w}estimator: a custom design model needs 3 states "
                                      f"(angle, rate, accel) for the Kalman model")
                Ae, Be = out.A, out.B
            Q, R = est.Q, est.R
            if len(R) != Ce.shape[0]:
                raise ConfigError(f"{w}estimator R: expected {Ce.shape[0]} variances (one per "
                                  f"measured state), got {len(R)}")
        L, ep = d.kalman_gain(Ae, Be, Ce, Q, R, where=w)
        if cfg.axis == "position" and est is not None and est.attitude_model:
            out.extra["tilt_model"] = _tilt_model(path, where_data, est.attitude_model,
                                                  1.0 / cfg.rate_hz)
        out.est_A, out.est_B, out.est_C, out.est_L, out.est_poles = Ae, Be, Ce, L, ep
        out.extra["est_Q"], out.extra["est_R"] = Q, R
    return out


def _tilt_model(path, data, ref: str, h: float):
    """Discrete (Ad, Bd, C, delay steps) of an attitude controller file's closed loop.

    The continuous servo design (ref -> angle, eig(A - B K)) is discretised by ZOH at the position
    rate ``h``; the axis delay is added as whole steps (a predicting LQG behaves like its
    delay-free design, delayed).
    """
    from scipy.linalg import expm

    w = _where(path, data, "estimator", "attitude_model")
    file = Path(path).parent / ref
    if not file.exists():
        raise ConfigError(f"{w}estimator.attitude_model: file not found: {file}")
    inner, inner_data = read_controller(file)
    if inner.type not in ("lqr", "lqg") or inner.axis not in ("roll", "pitch"):
        raise ConfigError(f"{w}estimator.attitude_model: expected a roll/pitch lqr or lqg file, "
                          f"got {inner.type} on {inner.axis}")
    dsg = synthesize(inner, where_data=inner_data)
    Acl = dsg.Aa - dsg.Ba @ dsg.K
    n = Acl.shape[0]
    Br = np.zeros((n, 1))
    Br[-1, 0] = 1.0  # the reference enters through the integrator, xi' = r - y
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = Acl, Br
    E = expm(M * h)
    steps = dsg.delay_s / h
    if abs(steps - round(steps)) > 1e-9:
        raise ConfigError(f"{w}estimator.attitude_model: the {inner.axis} delay {dsg.delay_s:g} s "
                          f"is not a whole number of position periods ({h:g} s)")
    return E[:n, :n], E[:n, n], np.eye(1, n)[0], int(round(steps))


def _check_weights(lq, path, data) -> None:
    """R positive definite and Q positive semidefinite, with the line of the offending key."""
    R = np.atleast_2d(np.asarray(lq.R, float))
    if R.shape[0] != R.shape[1] or not np.allclose(R, R.T) or np.linalg.eigvalsh(R).min() <= 0:
        raise ConfigError(f"{_where(path, data, 'lq', 'R')}lq.R: expected a positive definite "
                          f"input weight (a positive number or a symmetric positive definite "
                          f"matrix), got {lq.R}")
    if min(lq.Q) < 0:
        raise ConfigError(f"{_where(path, data, 'lq', 'Q')}lq.Q: expected non-negative weights "
                          f"(positive semidefinite diagonal), got {lq.Q}")


def _build(name: str, cfg: ControllerFile, design: Design, step_s: float | None):
    from bench.control import design as d

    limit = cfg.limits.cmd
    hover = design.vehicle.hover_command if cfg.axis == "altitude" else 0.0
    common = {"rate_hz": cfg.rate_hz, "step_s": step_s}
    if cfg.type == "pid":
        from bench.control.pid import CascadePID

        kw = {"rate_limit": cfg.pid.rate_limit} if cfg.pid.rate_limit else {}
        if cfg.axis == "altitude":
            raise ConfigError("type pid: the paper's PID is for attitude axes only")
        return CascadePID(name, inner=cfg.pid.inner.model_dump(), outer=cfg.pid.outer.model_dump(),
                          limit=limit, derivative_cutoff_hz=cfg.pid.derivative_cutoff_hz,
                          **kw, **common)
    if cfg.type == "leadlag":
        from bench.control.compensator import CascadeCompensator

        kw = {"rate_limit": cfg.compensator.rate_limit} if cfg.compensator.rate_limit else {}
        return CascadeCompensator(name, inner=cfg.compensator.inner.model_dump(),
                                  outer=cfg.compensator.outer.model_dump(), axis=cfg.axis,
                                  limit=limit, offset=hover, method=cfg.compensator.method,
                                  **kw, **common)
    if cfg.axis == "position":
        from bench.control.lq import PositionLQG

        Q, R = design.extra["est_Q"], design.extra["est_R"]
        h = 1.0 / cfg.rate_hz
        Ad, Bd, M = d.discrete_kalman(design.A, design.B, design.B, design.C, Q, R, h)
        return PositionLQG(name, gains=design.K.ravel(), kalman_gain=M.ravel(), Ad=Ad,
                           Bd=Bd.ravel(), limit=cfg.limits.angle_rad,
                           tilt_model=design.extra.get("tilt_model"), **common)
    from bench.control.lq import LQServo

    n_pred = design.extra.get("predict_steps", 0)
    return LQServo(name, gains=design.K.ravel(), axis=cfg.axis, limit=limit, offset=hover,
                   predict_steps=n_pred, model_A=design.A if n_pred else None,
                   model_B=design.B if n_pred else None, **common)


def _check_rate(path, data, rate_hz: float, step_s: float | None, key="rate_hz"):
    if step_s is not None and period_ticks_for(rate_hz, step_s) is None:
        raise ConfigError(f"{_where(path, data, key)}rate_hz: {rate_hz:g} Hz is not a whole number "
                          f"of {step_s:g} s master steps (period {1 / rate_hz:g} s)")


def controller_block(name: str, file, step_s: float | None = None, **overrides):
    """Build the controller block of a controller file.

    Parameters
    ----------
    name : str
        Block name.
    file : str or Path
        Controller YAML.
    step_s : float, optional
        Master step [s]: checks the rate is a whole number of steps and sets ``period_ticks``.
    **overrides
        Top-level keys of the file to replace (validated like the file).
    """
    cfg, data = read_controller(file, overrides)
    _check_rate(file, data, cfg.rate_hz, step_s)
    design = synthesize(cfg, where_data=data)
    block = _build(name, cfg, design, step_s)
    block.design = design
    return block


def estimator_block(name: str, file, step_s: float | None = None):
    """The Kalman estimator block of a controller file's ``estimator:`` section, or ``None``."""
    from bench.control.kalman import KalmanEstimator

    cfg, data = read_controller(file)
    if cfg.estimator is None or cfg.axis == "position":
        return None
    est_data = data.get("estimator") if isinstance(data, dict) else None
    _check_rate(file, est_data, cfg.estimator.rate_hz, step_s)
    design = synthesize(cfg, where_data=data)
    model = (design.est_A, design.est_B) if cfg.design_model == "custom" else None
    return KalmanEstimator(name, axis=cfg.axis, Q=cfg.estimator.Q, R=cfg.estimator.R,
                           measure=cfg.estimator.measure, model=model, vehicle=cfg.vehicle,
                           rate_hz=cfg.estimator.rate_hz, step_s=step_s)
