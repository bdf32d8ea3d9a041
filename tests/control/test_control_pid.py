"""Cascade PID: anti-windup under a held saturation, derivative filter, derivative on measurement."""

import math

import numpy as np
import pytest

from bench.control.pid import PID, CascadePID

H = 0.01
TABLE6 = {"inner": {"kp": 0.066, "ki": 0.23, "kd": 0.0023}, "outer": {"kp": 4, "ki": 0, "kd": 0}}


def drive(blk, inputs, n, t0=0.0):
    """Run a block for n samples with constant inputs; return the cmd history."""
    out = []
    for k in range(n):
        blk.u[:] = inputs
        blk.output(t0 + k * H)
        out.append(blk.y[0])
        blk.step(t0 + k * H, H)
    return np.array(out)


def test_no_windup_under_held_saturation():
    blk = CascadePID("pid", **TABLE6)
    blk.initialize(0.0)
    # 1 rad error held for 5 s: the plant is blocked (angle and rate stay 0)
    cmd = drive(blk, [1.0, 0.0, 0.0], 500)
    assert np.all(np.abs(cmd) <= 0.5 + 1e-12)
    assert cmd[-1] == pytest.approx(0.5)
    e = 4.0  # rate error = outer kp * 1 rad
    kp, ki = 0.066, 0.23
    # the integral stopped where the output reached the limit (plus at most one sample)
    assert blk.inner.i <= 0.5 - kp * e + ki * H * e + 1e-12
    unclamped = ki * e * 5.0  # what a plain integrator would hold after 5 s (4.6)
    assert unclamped > 4 * blk.inner.i
    # the error vanishes: the command leaves the limit at once (no wound-up integral to unwind)
    cmd2 = drive(blk, [1.0, 1.0, 0.0], 3, t0=5.0)
    assert abs(cmd2[0]) < 0.5 - 0.2


def test_integrates_again_when_the_error_pulls_out_of_saturation():
    pid = PID(0.0, 1.0, 0.0, h=H, tau=0.0, limit=0.5)  # pure I: v = i
    for _ in range(100):
        pid.output(2.0, 0.0)
        pid.update(2.0, 0.0)
    i_sat = pid.i
    assert 0.5 <= i_sat <= 0.5 + 2.0 * H  # frozen at the limit
    assert pid.output(-0.1, 0.0) == 0.5  # still at the limit...
    pid.update(-0.1, 0.0)  # ...but the error pulls it out: integrate
    assert pid.i == pytest.approx(i_sat - 0.1 * H)


def test_derivative_filter_first_order_response():
    tau = 1 / (2 * math.pi * 20.0)
    pid = PID(0.0, 0.0, 1.0, h=H, tau=tau)
    outs = []
    for k in range(20):
        m = 1.0 if k >= 5 else 0.0
        outs.append(pid.output(0.0, m))
        pid.update(0.0, m)
    outs = -np.array(outs)  # D acts on the measurement with a minus sign
    assert np.all(outs[:5] == 0.0)
    # backward-Euler filtered derivative of a unit step: 1/(tau+h), then x tau/(tau+h) per sample
    expect = [(1 / (tau + H)) * (tau / (tau + H)) ** j for j in range(15)]
    assert outs[5:] == pytest.approx(expect, rel=1e-12)
    # it is a real low-pass: the first sample is below the unfiltered difference 1/h
    assert outs[5] < 1 / H


def test_derivative_of_a_ramp_converges_to_its_slope():
    pid = PID(0.0, 0.0, 1.0, h=H, tau=0.05)
    for k in range(300):
        d = -pid.output(0.0, 2.0 * k * H)
        pid.update(0.0, 2.0 * k * H)
    assert d == pytest.approx(2.0, rel=1e-6)


def test_no_derivative_kick_on_reference_step():
    blk = CascadePID("pid", **TABLE6)
    blk.initialize(0.0)
    drive(blk, [0.0, 0.0, 0.0], 10)
    cmd = drive(blk, [0.1, 0.0, 0.0], 1, t0=0.1)
    # P only at the step sample: kp_i * (kp_o * 0.1); no kd * d(ref)/dt spike
    assert cmd[0] == pytest.approx(0.066 * 4 * 0.1, rel=1e-12)


def test_output_is_repeatable_at_the_same_time():
    blk = CascadePID("pid", **TABLE6)
    blk.initialize(0.0)
    drive(blk, [0.1, 0.02, 0.3], 5)
    blk.u[:] = [0.1, 0.03, 0.2]
    blk.output(0.05)
    first = blk.y.copy()
    blk.output(0.05)
    assert np.array_equal(first, blk.y)
