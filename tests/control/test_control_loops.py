"""Each controller file closes the loop on the linear plant; discrete vs continuous design;
the Table 5 check of the headline roll LQG with the 60 ms delay; delayed vs undelayed estimator."""

import glob
from pathlib import Path

import control
import numpy as np
import pytest
from control_loops import H, axis_loop, position_loop, step_metrics

from bench.control.design import axis_model
from bench.control.loader import controller_block, estimator_block, load_controller, synthesize
from bench.control.report import design_report
from bench.vehicle import VehicleParams

ROLL_LQG = "controllers/roll_lqg.yaml"
AXIS_FILES = sorted(f for f in glob.glob("controllers/*.yaml") if "position" not in f)
STEP = {"altitude": 1.0}  # m; attitude: 10 deg


def amplitude(axis):
    return STEP.get(axis, np.deg2rad(10))


def run(file, *, delay_s=0.0, stop=5.0, estimator_sees="delayed", **overrides):
    cfg = load_controller(file)
    ctrl = controller_block("ctrl", file, step_s=H, **overrides)
    kf = estimator_block("kf", file, step_s=H)
    m = axis_loop(ctrl, estimator=kf, axis=cfg.axis, delay_s=delay_s, amplitude=amplitude(cfg.axis),
                  estimator_sees=estimator_sees)
    res = m.run(stop)
    y = res["plant.height" if cfg.axis == "altitude" else "plant.angle"]
    u = res["ctrl.cmd"] - (VehicleParams().hover_command if cfg.axis == "altitude" else 0.0)
    return res.time, y, u, cfg


def continuous_step(file, t):
    """Closed-loop step response of the *continuous* design on the eq. (28)-(31) model."""
    cfg = load_controller(file)
    d = synthesize(cfg)
    veh = VehicleParams()
    r = amplitude(cfg.axis)
    if cfg.type in ("lqr", "lqg"):
        A, B, C = axis_model(veh, cfg.axis, "motor")
        K = d.K
        if cfg.design_model == "rigid":
            K = np.concatenate([K[:, :2], [[0.0]], K[:, 2:]], axis=1)
        Kx, Ki = K[:, :3], K[:, 3:]
        Acl = np.block([[A - B @ Kx, -B @ Ki], [-C, np.zeros((1, 1))]])
        Br = np.vstack([np.zeros((3, 1)), [[1.0]]])
        sys_y = control.ss(Acl, Br, np.hstack([C, [[0.0]]]), 0)
        sys_u = control.ss(Acl, Br, -K, 0)
    else:
        s = control.tf("s")
        G = d.plant_tf
        if cfg.type == "pid":
            i, o = cfg.pid.inner, cfg.pid.outer
            Cr = (i.kp + i.ki / s) * (o.kp + (o.ki / s if o.ki else 0))
        else:
            from bench.control.compensator import zpk_tf

            Cr = zpk_tf(cfg.compensator.inner.model_dump()) * zpk_tf(cfg.compensator.outer.model_dump())
        Cy = d.controller_tf
        sys_y = control.minreal(G * Cr / (1 + G * Cy), verbose=False)
        sys_u = control.minreal(Cr / (1 + G * Cy), verbose=False)
    y = control.forced_response(sys_y, t, r * np.ones_like(t)).outputs
    u = control.forced_response(sys_u, t, r * np.ones_like(t)).outputs
    return y, u, r


# tolerance of |discrete - continuous| as a fraction of the step: 100 Hz ZOH/Euler for the LQ
# servos; the lead-lag and PID inner loops (poles near -50 to -120 rad/s, Tustin at 100 Hz) less
TOL = {"lqr": 0.03, "lqg": 0.03, "pid": 0.08, "leadlag": 0.10}


@pytest.mark.parametrize("file", AXIS_FILES, ids=lambda f: Path(f).stem)
def test_discrete_matches_continuous_design_without_delay(file):
    overrides = {}
    cfg = load_controller(file)
    if cfg.type == "lqg" and cfg.lq.predict_delay:
        # no delay here: no prediction (the continuous design has none)
        overrides["lq"] = {**cfg.lq.model_dump(), "predict_delay": False}
        overrides["delay_s"] = 0.0
    t, y, u, cfg = run(file, stop=8.0 if cfg.axis == "yaw" else 5.0, **overrides)
    yc, uc, r = continuous_step(file, t)
    err = np.max(np.abs(y - yc)) / r
    assert err < TOL[cfg.type], f"{cfg.name}: max |discrete - continuous| = {err:.3%} of the step"
    # and it closes the loop: settles near the reference
    assert abs(y[-1] - r) < 0.05 * r


DELAYED_FILES = [f for f in AXIS_FILES if "altitude" not in f]  # no altitude delay (Sec. 3.1.5)


@pytest.mark.parametrize("file", DELAYED_FILES, ids=lambda f: Path(f).stem)
def test_pade_stability_verdict_agrees_with_the_delayed_simulation(file):
    cfg = load_controller(file)
    delay = getattr(VehicleParams().delay_s, cfg.axis)
    overrides = {}
    if cfg.type == "lqg":  # the Padé analysis is of the design without prediction
        overrides["lq"] = {**cfg.lq.model_dump(), "predict_delay": False}
    rep = design_report(synthesize(load_controller(file, **overrides)), delay)
    t, y, u, _ = run(file, delay_s=delay, stop=8.0, **overrides)
    r = amplitude(cfg.axis)
    tail = np.abs(y[t > 6.0] - r)
    sim_stable = bool(np.max(tail) < 0.05 * r and np.max(np.abs(u)) < 0.5)
    assert sim_stable is rep["delay"]["stable"], (cfg.name, rep["delay"]["stable"], np.max(tail))


def test_headline_roll_lqg_meets_table5_with_the_60ms_delay():
    t, y, u, _ = run(ROLL_LQG, delay_s=0.06, stop=4.0)
    ts, os_, peak = step_metrics(t, y, u, np.deg2rad(10))
    assert ts <= 1.0, ts
    assert os_ < 5.0, os_
    assert peak < 0.3, peak


def test_roll_lqg_without_prediction_passes_the_spec_band_but_not_a_strict_2pct_band():
    """What predict_delay buys (README, controllers): with the spec table's settling band
    (max(2 %, 0.9 deg), the verdicts' band) the Table 8 design alone settles in 0.72 s and passes
    Table 5; in a strict 2 % band it takes 1.10 s, and the predictor brings that to 0.78 s."""
    from bench.cases.metrics import step_metrics as verdict_metrics
    from bench.cases.specs import load_spec_table

    tol = load_spec_table().rows["roll"].settling_abs_tol
    cfg = load_controller(ROLL_LQG)
    r = np.deg2rad(10)
    out = {}
    for predict in (False, True):
        lq = {**cfg.lq.model_dump(), "predict_delay": predict}
        t, y, u, _ = run(ROLL_LQG, delay_s=0.06, stop=4.0, lq=lq)
        strict, os_, peak = step_metrics(t, y, u, r)
        band = verdict_metrics(t, y, t0=0.0, r0=0.0, r1=r, abs_tol=tol).settling_time_s
        out[predict] = (strict, band)
        assert os_ < 5.0 and peak < 0.3
    assert 0.68 < out[False][1] < 0.76 and 1.05 < out[False][0] < 1.15  # passes; strict: misses
    assert out[True][0] < 0.8 and out[True][1] < out[False][1]


@pytest.mark.parametrize("predict", [True, False])
def test_undelayed_estimator_input_breaks_the_loop(predict):
    """Fed the controller's (undelayed) command, the filter predicts every command 60 ms early.

    With delay prediction (roll_lqg as shipped) the loop then misses Table 5's 1 s settling
    (1.14 s instead of 0.78 s); without it, it overshoots by more than 80 % (and settles > 3 s).
    """
    cfg = load_controller(ROLL_LQG)
    lq = {**cfg.lq.model_dump(), "predict_delay": predict}
    r = np.deg2rad(10)
    t, y, u, _ = run(ROLL_LQG, delay_s=0.06, stop=4.0, lq=lq)
    good = step_metrics(t, y, u, r)
    t, y2, u2, _ = run(ROLL_LQG, delay_s=0.06, stop=4.0, lq=lq, estimator_sees="undelayed")
    bad = step_metrics(t, y2, u2, r)
    assert good[1] < 5.0
    if predict:
        assert good[0] <= 1.0 < bad[0]  # the Table 5 settling spec is lost
    else:
        assert good[0] < 1.5
        assert bad[1] > 20.0 and bad[0] > 2 * good[0]  # large overshoot, far slower


@pytest.mark.parametrize("file", ["controllers/altitude_lqg.yaml", "controllers/altitude_leadlag.yaml"])
def test_altitude_controllers_meet_table5_height_row(file):
    t, y, u, _ = run(file, stop=6.0)
    ts, os_, peak = step_metrics(t, y, u, 1.0)
    assert 1.0 <= ts <= 3.0 and os_ < 5.0 and peak < 0.3, (ts, os_, peak)


def test_altitude_output_is_absolute_thrust_command():
    ctrl = controller_block("ctrl", "controllers/altitude_lqg.yaml")
    ctrl.initialize(0.0)
    ctrl.u[:] = 0.0
    ctrl.output(0.0)
    assert ctrl.y[0] == pytest.approx(VehicleParams().hover_command)  # eq. (13) at rest
    ctrl.u[:] = [0.0, -100.0, 0.0, 0.0]  # far below the reference: limited to hover + 0.5
    ctrl.output(0.0)
    assert ctrl.y[0] == pytest.approx(VehicleParams().hover_command + 0.5)


# -- position (Table 10) ----------------------------------------------------------------------
def no_attitude_model(file):
    """Overrides that drive the position filter by the tilt command itself (ideal attitude)."""
    est = load_controller(file).estimator.model_dump()
    est["attitude_model"] = None
    return {"estimator": est}


def _ideal_position(file, ref_x, ref_y, stop):
    """Position controller with the attitude taken as ideal (tilt = command), eq. (18)-(19)."""
    from control_loops import Schedule, Translation

    from bench.cosim.master import Master
    from bench.cosim.system import System

    s = System(step_s=H)
    s.add(Schedule("ref_x", times=ref_x[0], values=ref_x[1]))
    s.add(Schedule("ref_y", times=ref_y[0], values=ref_y[1]))
    s.add(controller_block("pos", file, step_s=H, **no_attitude_model(file)))
    s.add(Translation("xy"))
    s.connect("ref_x.y", "pos.ref_x").connect("ref_y.y", "pos.ref_y")
    s.connect("xy.x", "pos.x").connect("xy.y", "pos.y")
    s.connect("pos.roll_ref", "xy.phi").connect("pos.pitch_ref", "xy.theta")
    return Master(s).run(stop)


@pytest.mark.parametrize("file", ["controllers/position_lqg.yaml",
                                  "controllers/position_lqg_integrator.yaml"])
def test_position_step_settles_in_4_to_6_s_within_the_tilt_limit(file):
    res = _ideal_position(file, ([0.0], [1.0]), ([0.0], [1.0]), 12.0)
    for axis, tilt in (("x", "pos.pitch_ref"), ("y", "pos.roll_ref")):
        ts, os_, peak = step_metrics(res.time, res[f"xy.{axis}"], res[tilt], 1.0)
        assert 3.5 <= ts <= 6.0 and os_ < 5.0, (axis, ts, os_)
        assert peak <= 0.17 + 1e-12
    # the discrete LQG matches the continuous state-feedback design (separation) within 3 %
    d = synthesize(load_controller(file))
    K = d.K
    if K.shape[1] == 2:
        Acl, Br = d.A - d.B @ K, d.B * K[0, 0]
        Cy = np.array([[1.0, 0.0]])
    else:
        Acl = d.Aa - d.Ba @ K
        Br, Cy = np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]])
    yc = control.forced_response(control.ss(Acl, Br, Cy, 0), res.time,
                                 np.ones_like(res.time)).outputs
    assert np.max(np.abs(res["xy.y"] - yc)) < 0.03
    # pitch forward is -x (eq. 18): a +x step starts with a negative pitch command
    first = np.flatnonzero(res["pos.pitch_ref"] != 0)[0]
    assert res["pos.pitch_ref"][first] < 0 < res["pos.roll_ref"][first]


def test_position_square_trajectory():
    # 1 m square: corners every 8 s (x then y then back), tilt always within 0.17 rad
    times = [0.0, 8.0, 16.0, 24.0]
    res = _ideal_position("controllers/position_lqg_integrator.yaml",
                          (times, [1.0, 1.0, 0.0, 0.0]), (times, [0.0, 1.0, 1.0, 0.0]), 32.0)
    t = res.time
    for k, (cx, cy) in enumerate([(1, 0), (1, 1), (0, 1), (0, 0)]):
        i = np.searchsorted(t, times[k] + 7.9)
        assert abs(res["xy.x"][i] - cx) < 0.03 and abs(res["xy.y"][i] - cy) < 0.03
    assert np.max(np.abs(res["pos.roll_ref"])) <= 0.17 + 1e-12
    assert np.max(np.abs(res["pos.pitch_ref"])) <= 0.17 + 1e-12


@pytest.mark.parametrize("file,ts_max,os_max", [
    ("controllers/position_lqg.yaml", 6.0, 5.0),
    pytest.param("controllers/position_lqg_integrator.yaml", 30.0, 10.0, marks=pytest.mark.slow),
])
def test_position_over_the_roll_pitch_lqg_loops(file, ts_max, os_max):
    """Over the real attitude loops (roll/pitch LQG, 60 ms delay, linear plant).

    Without integrator: settles a 1 m step in 5 s with < 1 % overshoot.  With the integrator the
    loop is lightly damped over the attitude lag (~8 % overshoot, a slow +-4 % swing that takes
    ~26 s to enter the 2 % band): the paper's 'not favorable'.
    """
    out = position_loop(file, ROLL_LQG, ref_x=([0.0], [1.0]), ref_y=([], [])).run(30.0)
    ts, os_, peak = step_metrics(out.time, out["xy.x"], out["pos.pitch_ref"], 1.0)
    assert ts <= ts_max and os_ < os_max, (ts, os_)
    assert peak <= 0.17 + 1e-12
    assert np.max(np.abs(out["xy.y"])) < 1e-9  # no cross-coupling in the linear model


def test_position_attitude_model_matters():
    """Driving the position filter by the raw tilt command (ideal attitude) over the real
    attitude loop costs most of the damping: > 10 % overshoot instead of < 1 %."""
    file = "controllers/position_lqg.yaml"
    out = position_loop(file, ROLL_LQG, ref_x=([0.0], [1.0]), ref_y=([], []),
                        outer_overrides=no_attitude_model(file)).run(20.0)
    ts, os_, _ = step_metrics(out.time, out["xy.x"], out["pos.pitch_ref"], 1.0)
    assert os_ > 10.0 and ts > 6.0
