"""Saturation (value and flag) and rate limiter (slope bound at the block's own period)."""

import numpy as np
import pytest
from blocks_support import run

from bench.blocks.nonlinear import RateLimiter, Saturation
from bench.blocks.sources import Sine, Step
from bench.errors import ConfigError


def test_saturation_clamps_and_flags():
    r = run([Sine("s", frequency_hz=1.0, amplitude=1.0), Saturation("lim", lower=-0.5, upper=0.3)],
            [("s.y", "lim.u")])
    u, y, sat = r["s.y"], r["lim.y"], r["lim.sat"]
    np.testing.assert_array_equal(y, np.clip(u, -0.5, 0.3))
    np.testing.assert_array_equal(sat, ((u > 0.3) | (u < -0.5)).astype(float))
    assert 0.2 < sat.mean() < 0.8


def test_saturation_limits_must_be_ordered():
    with pytest.raises(ConfigError, match="lower <= upper"):
        Saturation("s", lower=1.0, upper=-1.0)
    Saturation("s", lower=float("-inf"), upper=0.0)  # an open side is fine


def test_rate_limiter_ramps_at_the_rate_then_tracks():
    r = run([Step("s", time_s=0.1, final=1.0), RateLimiter("rl", rate_per_s=4.0, falling_per_s=8.0)],
            [("s.y", "rl.u")], stop=0.5)
    y, t = r["rl.y"], r.time
    k = np.arange(len(t))
    expect = np.clip((k - 99) * 4.0e-3, 0.0, 1.0)  # the first move happens in the tick of the step
    np.testing.assert_allclose(y, expect, atol=1e-12)
    assert np.max(np.abs(np.diff(y))) <= 4.0 * 1e-3 + 1e-15


def test_rate_limiter_uses_its_own_period_and_falling_rate():
    # at 100 Hz on a 1 kHz master each update may move 10 ms worth of slope
    blocks = [Step("s", time_s=0.0, initial=1.0, final=1.0), Step("d", time_s=0.1, initial=1.0, final=0.0),
              RateLimiter("rl", rate_per_s=1.0, falling_per_s=5.0)]
    r = run(blocks, [("d.y", "rl.u")], stop=0.5, rates={"rl": 100.0})
    y, t = r["rl.y"], r.time
    assert y[0] == 1.0                                  # starts at its input: no start transient
    steps = np.diff(y[t >= 0.1][::10])
    np.testing.assert_allclose(steps[:19], -0.05, atol=1e-12)  # 5 /s * 10 ms until it reaches 0
    assert y[-1] == pytest.approx(0.0)


def test_rate_limiter_initial_value():
    r = run([Step("s", time_s=0.0, final=1.0), RateLimiter("rl", rate_per_s=10.0, initial=0.0)],
            [("s.y", "rl.u")], stop=0.2)
    np.testing.assert_allclose(r["rl.y"][:5], [0.0, 0.01, 0.02, 0.03, 0.04], atol=1e-12)


def test_rate_limiter_rates_must_be_positive():
    with pytest.raises(ConfigError, match="> 0"):
        RateLimiter("r", rate_per_s=0.0)
