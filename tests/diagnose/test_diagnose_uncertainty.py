"""95 % profile intervals of the found parameters (bench.diagnose.uncertainty)."""

import numpy as np
import pytest

from bench.diagnose.core import diagnose
from bench.diagnose.fit import coordinates, fit_one, fit_set
from bench.diagnose.replay import Replay, prepare_record
from bench.diagnose.uncertainty import CHI2_95_1DOF, profile_interval
from benchmarks.truthsim import TruthSpec


def test_gain_interval_matches_the_quadratic_cost(roll_card, record):
    # the output is linear in a gain factor, so SSE(g) is exactly a parabola and the interval
    # has a closed form: g* +- sqrt(3.84 s2 / a), a = the parabola's curvature
    sig = record(TruthSpec("u1", "test", 4601, {"gain_error": 1.2}, duration_s=10.0))
    r = Replay(roll_card.linear_model(), prepare_record(sig, "u", ["roll"]))
    f = fit_one(r, "gain_error", coordinates(r))
    g = f.params["gain_error"]
    d = 1e-3
    a = (r.sse({"gain_error": g + d}) + r.sse({"gain_error": g - d}) - 2 * f.sse) / (2 * d * d)
    half = np.sqrt(CHI2_95_1DOF * f.sse / r.n_samples / a)
    lo, hi = profile_interval(r, f.params, f.sse, "gain_error", coordinates(r))
    assert lo == pytest.approx(g - half, rel=1e-4)
    assert hi == pytest.approx(g + half, rel=1e-4)
    assert lo < 1.2 < hi


def test_interval_widens_when_the_record_lacks_excitation(roll_card, record):
    rich = diagnose(roll_card, record(TruthSpec("u2", "test", 4201, {"input_delay": 0.06},
                                                duration_s=30.0))).to_json()
    low = diagnose(roll_card, record(TruthSpec("u3", "test", 4207, {"input_delay": 0.06}, noise="paper",
                                               reference="slow", feedback_noise="low",
                                               duration_s=40.0))).to_json()
    (r_lo, r_hi), = [e["evidence"]["ci95"] for e in rich["effects"]]
    (l_lo, l_hi), = [e["evidence"]["ci95"] for e in low["effects"] if e["name"] == "input_delay"]
    assert r_lo <= 0.06 <= r_hi and r_hi - r_lo < 0.002
    assert l_lo <= 0.06 <= l_hi
    assert (l_hi - l_lo) > 5 * (r_hi - r_lo)
    assert "95 % interval" in rich["effects"][0]["evidence"]["summary"]


def test_a_joint_interval_is_a_profile_not_a_slice(roll_card, record):
    # delay and lag trade off: holding the lag fixed would give a far narrower delay interval
    sig = record(TruthSpec("u4", "test", 4602, {"input_delay": 0.04, "actuator_lag": 20.0},
                           noise="paper", duration_s=20.0))
    r = Replay(roll_card.linear_model(), prepare_record(sig, "u", ["roll"]))
    c = coordinates(r)
    f = fit_set(r, ("input_delay", "actuator_lag"), c, start={"input_delay": 0.04, "actuator_lag": 20.0})
    joint = profile_interval(r, f.params, f.sse, "input_delay", c)
    s2 = f.sse / r.n_samples
    level = f.sse + CHI2_95_1DOF * s2
    grid = np.linspace(joint[0], joint[1], 41)
    slice_in = [d for d in grid if r.sse({**f.params, "input_delay": d}) <= level]
    assert joint[0] < f.params["input_delay"] < joint[1]
    assert (max(slice_in) - min(slice_in)) < 0.7 * (joint[1] - joint[0])
    # (the truth's 1 ms lag staircase biases the delay by about -0.5 ms, beyond the noise-only
    # interval at this SNR: intervals cover noise, not model imperfection)
    assert abs(f.params["input_delay"] - 0.04) < 0.001
