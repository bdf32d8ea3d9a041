"""Pendulum (eq. 20), bifilar (eq. 21) and zero-crossing period against synthetic records."""

import numpy as np
import pytest
from sysid_records import OTHER, PAPER, bifilar_periods, pendulum_periods, swing_trace

from bench.errors import DataError
from bench.sysid.pendulum import fit_bifilar, fit_pendulum
from bench.sysid.period import swing_period

#: the paper's lengths: Δd from 25 mm to 200 mm in 25 mm steps (Sec. 3.1.2)
LENGTHS = np.arange(1, 9) * 0.025
#: bifilar wire lengths (ours) and spacing D (not given by the paper; ours)
BIFILAR_LENGTHS = np.linspace(0.3, 1.0, 8)
SPACING = 0.3


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pendulum_recovers_inertia_and_d0(v, seed):
    rng = np.random.default_rng(seed)
    periods = pendulum_periods(v, LENGTHS, 0.002, rng)  # 2 ms period scatter
    fit = fit_pendulum(LENGTHS, periods, mass_kg=v["mass"])
    # tolerances: 3 % on I, 3 mm on d0 (20 seeds gave at most 1 % and 1.4 mm)
    assert fit.inertia_kg_m2 == pytest.approx(v["ixx"], rel=0.03)
    assert fit.offset_m == pytest.approx(v["d0"], abs=3e-3)
    assert fit.r2 > 0.99


def test_pendulum_exact_data_is_exact():
    periods = pendulum_periods(PAPER, LENGTHS, 0.0, np.random.default_rng(0))
    fit = fit_pendulum(LENGTHS, periods, mass_kg=PAPER["mass"])
    assert fit.inertia_kg_m2 == pytest.approx(23.5e-3, rel=1e-6)
    assert fit.offset_m == pytest.approx(0.0419, rel=1e-6)
    assert fit.r2 == pytest.approx(1.0, abs=1e-9)


def test_pendulum_uses_the_mass():
    # the same periods with twice the mass mean twice the inertia (I/m is what the periods fix)
    periods = pendulum_periods(PAPER, LENGTHS, 0.0, np.random.default_rng(0))
    a = fit_pendulum(LENGTHS, periods, mass_kg=PAPER["mass"])
    b = fit_pendulum(LENGTHS, periods, mass_kg=2 * PAPER["mass"])
    assert b.inertia_kg_m2 == pytest.approx(2 * a.inertia_kg_m2, rel=1e-6)


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bifilar_recovers_izz_and_h0(v, seed):
    rng = np.random.default_rng(seed)
    periods = bifilar_periods(v, BIFILAR_LENGTHS, SPACING, 0.003, rng)
    fit = fit_bifilar(BIFILAR_LENGTHS, periods, mass_kg=v["mass"], spacing_m=SPACING)
    assert fit.inertia_kg_m2 == pytest.approx(v["izz"], rel=0.03)
    assert fit.offset_m == pytest.approx(v["h0"], abs=0.012)
    assert fit.r2 > 0.99


def test_bifilar_spacing_matters():
    periods = bifilar_periods(PAPER, BIFILAR_LENGTHS, SPACING, 0.0, np.random.default_rng(0))
    fit = fit_bifilar(BIFILAR_LENGTHS, periods, mass_kg=PAPER["mass"], spacing_m=2 * SPACING)
    assert fit.inertia_kg_m2 == pytest.approx(4 * 36.2e-3, rel=1e-6)  # I ∝ D²


@pytest.mark.parametrize("period", [0.8, 1.37])
def test_period_from_zero_crossings(period):
    t, x = swing_trace(period, rng=np.random.default_rng(3))
    fit = swing_period(t, x)
    assert fit.period_s == pytest.approx(period, abs=1e-3)
    assert len(fit.crossings_s) >= 20


def test_period_ignores_noise_near_zero():
    # heavy noise with a slow swing: without hysteresis every noisy pass would add crossings
    t, x = swing_trace(2.0, fs=200, noise=0.01, amplitude=0.1, rng=np.random.default_rng(4))
    fit = swing_period(t, x)
    assert fit.period_s == pytest.approx(2.0, abs=0.01)
    assert 8 <= len(fit.crossings_s) <= 20  # 20 s of a 2 s swing: no spurious crossings


@pytest.mark.parametrize("call, match", [
    (lambda: fit_pendulum([0.025, 0.05], [0.7, 0.72], mass_kg=1.8), "at least 3 points, got 2"),
    (lambda: fit_pendulum([0.05] * 4, [0.7] * 4, mass_kg=1.8), "length: expected a varying"),
    (lambda: fit_pendulum([0.025, 0.05, np.nan], [0.7, 0.72, 0.74], mass_kg=1.8), "finite"),
    (lambda: fit_pendulum([0.025, 0.05, 0.075, 0.1], [0.7, 0.72, 0.74], mass_kg=1.8), "equal length"),
    (lambda: fit_pendulum([0.025, 0.05, 0.075], [0.7, -0.72, 0.7], mass_kg=1.8), "positive"),
    (lambda: fit_bifilar([0.3, 0.4, 0.5], [1.0, 1.1, 1.2], mass_kg=1.8, spacing_m=0), "spacing"),
    (lambda: fit_bifilar([0.3, 0.4, 0.5], [1.3, 1.2, 1.1], mass_kg=1.8, spacing_m=0.3), "grow"),
    (lambda: swing_period(np.arange(100) * 0.01, np.full(100, 0.1)), "constant"),
    (lambda: swing_period(np.arange(50) * 0.01, np.sin(np.arange(50) * 0.01)), "3 zero crossings"),
])
def test_bad_input_is_one_clear_error(call, match):
    with pytest.raises(DataError, match=match) as info:
        call()
    assert "\n" not in str(info.value)
