"""``bench design CONTROLLER.yaml``: gains, poles and margins of one controller file.

Usage: ``print(format_report(design_report(synthesize(load_controller(path)))))``.

* closed-loop poles: eig(A - B K) of the augmented design model (LQ), or the poles of the loop
  closed around the eq. (28)-(31) model (PID, lead-lag);
* Kalman poles: eig(A - L C) of the continuous design, and the discrete filter's poles mapped
  back to the s-plane (log z / h) at the estimator rate;
* gain and phase margins of the loop broken at the controller output, on the eq. (28)-(31) model
  *with* the motor (also for the ``rigid`` LQR, whose gains then see the motor they ignore);
* with ``delay_s`` > 0 the same with a 2nd-order Padé model of the delay (Sec. 3.3.4).  For an LQG
  the estimator is fed the delayed command (our implementation); ``predict_delay`` is a discrete
  implementation detail and is *not* in this continuous analysis (the report says so).
"""

from __future__ import annotations

import numpy as np

from bench.control.loader import Design


def _pl(poles) -> list[dict]:
    ps = sorted(np.asarray(poles, complex), key=lambda z: (round(z.real, 9), z.imag))
    return [{"re": float(z.real), "im": float(z.imag)} for z in ps]


def _loop(design: Design, delay_s: float):
    from bench.control import design as d

    cfg = design.cfg
    if cfg.type in ("pid", "leadlag"):
        return d.tf_loop(design.controller_tf, design.plant_tf, delay_s)
    if cfg.axis == "position":
        est = (design.est_A, design.est_B, design.est_C, design.est_L)
        return d.lq_loop(design.A, design.B, design.est_C, design.K, integrator=cfg.lq.integrator,
                         estimator=est, delay_s=delay_s)
    A, B, _ = d.axis_model(design.vehicle, cfg.axis, "motor")
    K = design.K
    if cfg.design_model == "rigid":  # gains on angle, rate (+ integral); none on the motor state
        K = np.concatenate([K[:, :2], np.zeros((1, 1)), K[:, 2:]], axis=1)
    est = None
    if cfg.type == "lqg":
        est = (design.est_A, design.est_B, design.est_C, design.est_L)
    C_meas = design.est_C if est is not None else None
    return d.lq_loop(A, B, C_meas, K, integrator=cfg.lq.integrator, estimator=est, delay_s=delay_s)


def design_report(design: Design, delay_s: float | None = None) -> dict:
    """The ``bench design --json`` object of a synthesised controller file."""
    cfg = design.cfg
    out = {"name": cfg.name, "axis": cfg.axis, "type": cfg.type, "design_model": cfg.design_model,
           "rate_hz": cfg.rate_hz, "source": cfg.source, "reference": cfg.reference}
    if design.K is not None:
        out["gains"] = {"K": [float(k) for k in np.ravel(design.K)],
                        "Q": list(cfg.lq.Q), "R": cfg.lq.R, "integrator": cfg.lq.integrator}
        out["closed_loop_poles"] = _pl(design.poles)
        if design.extra.get("predict_steps"):
            out["gains"]["predict_steps"] = design.extra["predict_steps"]
    else:
        if cfg.type == "pid":
            out["gains"] = {"inner": cfg.pid.inner.model_dump(), "outer": cfg.pid.outer.model_dump(),
                            "derivative_cutoff_hz": cfg.pid.derivative_cutoff_hz}
        else:
            out["gains"] = {"inner": cfg.compensator.inner.model_dump(),
                            "outer": cfg.compensator.outer.model_dump(),
                            "method": cfg.compensator.method}
        out["closed_loop_poles"] = _pl(_loop(design, 0.0).closed_loop_poles())
    if design.est_poles is not None:
        from bench.control.design import discrete_kalman

        h = 1.0 / (cfg.estimator.rate_hz if cfg.estimator else cfg.rate_hz)
        Ad, _, M = discrete_kalman(design.est_A, design.est_B, design.est_B, design.est_C,
                                   design.extra["est_Q"], design.extra["est_R"], h)
        n = Ad.shape[0]
        z = np.linalg.eigvals(Ad @ (np.eye(n) - M @ design.est_C)).astype(complex)
        out["kalman_poles"] = _pl(design.est_poles)
        out["kalman_poles_discrete"] = _pl(np.log(z) / h)
        out["kalman_gain"] = np.asarray(design.est_L).tolist()
    else:
        out["kalman_poles"] = None
    loop = _loop(design, 0.0)
    out["loop_poles"] = _pl(loop.closed_loop_poles())
    out["margins"] = loop.margins()
    out["delay"] = None
    if delay_s:
        dl = _loop(design, float(delay_s))
        poles = dl.closed_loop_poles()
        out["delay"] = {"delay_s": float(delay_s), "pade_order": 2, "closed_loop_poles": _pl(poles),
                        "stable": bool(np.all(poles.real < 0)), "margins": dl.margins()}
        if design.extra.get("predict_steps"):
            out["delay"]["note"] = ("predict_delay is not modelled here: poles and margins are of "
                                    "the design without delay prediction")
    return out


def _fmt(ps) -> str:
    parts = []
    for p in ps:
        if p["im"] < -1e-12:
            continue
        parts.append(f"{p['re']:.3g}" if abs(p["im"]) < 1e-12 else f"{p['re']:.3g} ± {p['im']:.3g}i")
    return ", ".join(parts)


def format_report(rep: dict) -> str:
    """Human-readable report (stderr)."""
    def m(mg):
        gm = "inf" if mg["gain_margin_db"] is None else f"{mg['gain_margin_db']:.1f} dB"
        if mg["gain_margin_low_db"] is not None:
            gm += f" (down to {mg['gain_margin_low_db']:.1f} dB)"
        pm = "inf" if mg["phase_margin_deg"] is None else f"{mg['phase_margin_deg']:.1f} deg"
        wc = mg["gain_crossover_rad_s"]
        return f"gain margin {gm}, phase margin {pm}" + (f" at {wc:.3g} rad/s" if wc else "")

    lines = [f"{rep['name']}: {rep['type']} on {rep['axis']} ({rep['design_model']} model, "
             f"{rep['rate_hz']:g} Hz, source {rep['source']})"]
    g = rep["gains"]
    if "K" in g:
        lines.append(f"  K = [{', '.join(f'{k:.5g}' for k in g['K'])}]  (Q = diag({g['Q']}), R = {g['R']})")
    else:
        lines.append(f"  gains: inner {g['inner']}, outer {g['outer']}")
    lines.append(f"  closed-loop poles: {_fmt(rep['closed_loop_poles'])}")
    if rep["kalman_poles"] is not None:
        lines.append(f"  Kalman poles: {_fmt(rep['kalman_poles'])} "
                     f"(discrete filter: {_fmt(rep['kalman_poles_discrete'])})")
    model = "design model" if rep["axis"] == "position" else "eq. (28)-(31) model"
    lines.append(f"  loop on the {model}: {m(rep['margins'])}")
    if rep["delay"]:
        dl = rep["delay"]
        lines.append(f"  with a {dl['delay_s'] * 1e3:g} ms delay (Padé 2): "
                     f"{'stable' if dl['stable'] else 'UNSTABLE'}, poles {_fmt(dl['closed_loop_poles'])}")
        lines.append(f"    {m(dl['margins'])}")
        if dl.get("note"):
            lines.append(f"    note: {dl['note']}")
    return "\n".join(lines)
