"""Step metrics (docs/design.md definitions) on hand-computed responses and against python-control."""

import math

import control as ct
import numpy as np
import pytest

from bench.cases.metrics import DEFINITION_VERSION, step_metrics
from bench.cases.specs import Bound, SpecRow, check


def test_hand_computed_ramp_then_hold():
    # y ramps linearly 0 -> 1 over [1, 2] s, then holds: rise 10 % -> 90 % takes 0.8 s
    t = np.round(np.arange(0, 4.0001, 0.001), 9)
    y = np.clip(t - 1.0, 0.0, 1.0)
    m = step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0)
    assert m.rise_time_s == pytest.approx(0.8, abs=1.1e-3)
    # inside the 2 % band from y >= 0.98, i.e. t = 1.98 s
    assert m.settling_time_s == pytest.approx(0.98, abs=1.1e-3)
    assert m.settled and m.overshoot_pct == 0 and m.undershoot_pct == 0
    assert m.version == DEFINITION_VERSION


def test_overshoot_undershoot_and_nonzero_start():
    # starts at 2, dips to 1.5 (undershoot 25 % of the 2 -> 4 step), peaks at 4.3 (15 %)
    t = np.linspace(0, 5, 5001)
    y = np.full_like(t, 2.0)
    y[(t >= 1.0) & (t < 1.5)] = 1.5
    y[(t >= 1.5) & (t < 2.0)] = 4.3
    y[t >= 2.0] = 4.0
    m = step_metrics(t, y, t0=1.0, r0=2.0, r1=4.0)
    assert m.yinit == pytest.approx(2.0)
    assert m.overshoot_pct == pytest.approx(15.0)
    assert m.undershoot_pct == pytest.approx(25.0)
    assert m.settling_time_s == pytest.approx(1.0, abs=1e-3)


def test_not_settled_when_band_violated_at_window_end():
    t = np.linspace(0, 3, 3001)
    y = np.where(t >= 1, 1 + 0.1 * np.sin(20 * t), 0.0)
    m = step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0)
    assert not m.settled and math.isnan(m.settling_time_s)
    res = check(SpecRow(settling_time_s=Bound(max=1.0)), m.as_dict())
    assert res[0].verdict == "fail" and res[0].value is None



def test_diverging_oscillation_that_ends_inside_the_band_is_unsettled():
    # a growing oscillation whose last sample happens to be inside the band was once reported
    # "settled: true, settling_time_s: 5.0" (roll_lqr, pitch_lqr)
    t = np.round(np.arange(0, 6.0001, 0.01), 9)
    y = np.where(t < 1, 0.0, 1.0 + 0.1 * np.exp(t - 1) * np.sin(2 * np.pi * (t - 1)))
    y[-1] = 1.0  # the last sample crosses the band
    m = step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0)
    assert not m.settled and math.isnan(m.settling_time_s)
    assert m.as_dict()["settling_time_s"] is None and m.dwell_s == 0.5


@pytest.mark.parametrize("inside_s, settled", [(0.3, False), (0.49, False), (0.5, True), (1.0, True)])
def test_settling_needs_the_dwell_inside_the_band(inside_s, settled):
    t = np.round(np.arange(0, 4.0001, 0.001), 9)
    enter = 4.0 - inside_s
    y = np.where(t < 1, 0.0, np.where(t < enter, 1.5, 1.0))
    m = step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0)
    assert m.settled is settled
    if settled:
        assert m.settling_time_s == pytest.approx(enter - 1.0, abs=1.1e-3)


def test_dwell_is_at_most_half_a_short_window():
    t = np.round(np.arange(0, 1.6001, 0.001), 9)
    y = np.where(t < 1, 0.0, np.where(t < 1.2, 1.5, 1.0))  # inside for the last 0.4 s of 0.6 s
    assert step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0).settled


def test_non_finite_samples_are_outside_the_band():
    t = np.round(np.arange(0, 4.0001, 0.001), 9)
    y = np.where(t < 1, 0.0, 1.0)
    y[t > 3.0] = np.nan
    assert not step_metrics(t, y, t0=1.0, r0=0.0, r1=1.0).settled


def test_the_diverging_lqr_case_fails_as_unsettled(make_case, tmp_path):
    from bench.cases.runner import run_case

    case = make_case("roll_lqr", tmp_path / "roll_lqr.yaml", plant={"python": "quadrotor"})
    res = run_case(case, record=False, write_json=False)
    ev = res.events[0]
    assert ev["settled"] is False and ev["settling_time_s"] is None
    spec = next(s for s in res.specs if s["metric"] == "settling_time_s")
    assert spec["verdict"] == "fail" and spec["note"] == "never settled inside the band"


@pytest.mark.parametrize("sys", [ct.tf([4], [1, 1.2, 4]), ct.tf([2687], [1, 15.36, 80, 300]),
                                 ct.tf([1], [1, 1])])
def test_matches_python_control_on_zero_start(sys):
    T = np.linspace(0, 30, 30001)
    _, y = ct.step_response(sys, T)
    dc = float(ct.dcgain(sys))
    ref = ct.step_info(sys, T)
    m = step_metrics(T, y, t0=0.0, r0=0.0, r1=dc)
    assert m.rise_time_s == pytest.approx(ref["RiseTime"], abs=2e-3)
    assert m.settling_time_s == pytest.approx(ref["SettlingTime"], abs=2e-3)
    assert m.overshoot_pct == pytest.approx(ref["Overshoot"], abs=1e-6)


def test_effort_and_saturation():
    t = np.linspace(0, 2, 2001)
    y = np.where(t >= 0.5, 1.0, 0.0)
    u = np.zeros_like(t)
    u[(t >= 0.5) & (t < 0.7)] = 0.5   # 0.2 s at the limit
    u[(t >= 0.7) & (t < 0.8)] = -0.2
    m = step_metrics(t, y, t0=0.5, r0=0, r1=1, u=u + 0.48, u_ref=0.48, u_limit=0.5)
    assert m.control_effort == pytest.approx(0.5)
    # the window opens at t0 with u already at 0.5: variation counts 0.5 -> -0.2 -> 0
    assert m.effort_variation == pytest.approx(0.7 + 0.2)
    assert m.saturated and m.saturation_longest_s == pytest.approx(0.2, abs=2e-3)


def test_range_spec_below_lower_bound_is_a_note():
    row = SpecRow(settling_time_s=Bound(min=0.7, max=1.0), overshoot_pct=Bound(max=5))
    res = {r.metric: r for r in check(row, {"settling_time_s": 0.4, "overshoot_pct": 5.1})}
    assert res["settling_time_s"].verdict == "pass" and "lower bound" in res["settling_time_s"].note
    assert res["overshoot_pct"].verdict == "fail"
