"""Motor model (Table 2, eq. 26) and transport delay (Sec. 3.1.5) from synthetic records."""

import numpy as np
import pytest
from scipy.signal import lsim
from sysid_records import OTHER, PAPER, chirp, delayed_step, lag_record

from bench.errors import DataError
from bench.sysid.delay import estimate_delay
from bench.sysid.fit import fit_percent, lag_response
from bench.sysid.motor import compare, fit_motor

H = 1e-3  # the paper's load cell samples at 1 kHz (Sec. 3.1.3)


def test_lag_response_is_lsim_zoh():
    t = np.arange(3000) * H
    u = chirp(t, 0.5, 0.1, 10, 3.0)
    _, y, _ = lsim(([15.36], [1, 15.36]), u, t, interp=False)
    assert np.max(np.abs(lag_response(u, H, 15.36) - y)) < 1e-9
    _, y2, _ = lsim(([15.36], [1, 15.36, 0, 0]), u, t, interp=False)
    # polynomial (transfer-function) form: rounding grows with the integrators
    assert np.max(np.abs(lag_response(u, H, 15.36, integrators=2) - y2)) < 1e-7 * np.max(np.abs(y2))


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
def test_motor_chirp_fit_and_square_chirp_validation(v):
    rng = np.random.default_rng(11)
    t = np.arange(60001) * H  # Table 2: 60 s, 0-10 Hz
    u = chirp(t, 0.5, 0.1, 10, 60)
    y = lag_record(u, H, gain=v["b_t"], cutoff=v["w_m"], y0=v["b_t"] * 0.5, sigma=0.12, rng=rng)
    fit = fit_motor(t, u, y)
    assert fit.cutoff_rad_s == pytest.approx(v["w_m"], rel=0.03)
    assert fit.gain == pytest.approx(v["b_t"], rel=0.02)
    # load-cell noise of 0.12 N leaves a fit like the paper's (67.25 %)
    assert 55 < fit.fit_percent < 85
    assert fit.r2 == pytest.approx(1 - (1 - fit.fit_percent / 100) ** 2, rel=1e-9)

    uv = chirp(t, 0.49, 0.0725, 10, 60, square=True)  # Table 2 validation signal
    yv = lag_record(uv, H, gain=v["b_t"], cutoff=v["w_m"], y0=3.0, sigma=0.12, rng=rng)
    val = compare(fit, t, uv, yv)
    clean = lag_record(uv, H, gain=v["b_t"], cutoff=v["w_m"], y0=3.0, sigma=0.0, rng=rng)
    # as good as the truth itself scored against the same noisy record, within 1 point
    assert val.fit_percent == pytest.approx(fit_percent(yv, clean), abs=1.0)


def test_motor_validation_catches_a_wrong_model():
    rng = np.random.default_rng(12)
    t = np.arange(20001) * H
    u = chirp(t, 0.5, 0.1, 10, 20)
    good = fit_motor(t, u, lag_record(u, H, gain=9.134, cutoff=15.36, y0=4.5, sigma=0.05, rng=rng))
    other = lag_record(u, H, gain=9.134, cutoff=40.0, y0=4.5, sigma=0.05, rng=rng)
    assert compare(good, t, u, other).fit_percent < good.fit_percent - 10


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
def test_delay_from_a_step(v):
    rng = np.random.default_rng(5)
    t = np.arange(4000) * H
    u, y = delayed_step(t, t_step=1.0, u0=0.5, du=0.1, gain=v["b_t"], cutoff=v["w_m"],
                        delay=v["delay"], sigma=0.05, rng=rng)
    fit = estimate_delay(t, u, y)
    assert fit.delay_s == pytest.approx(v["delay"], abs=0.005)
    assert fit.cutoff_rad_s == pytest.approx(v["w_m"], rel=0.15)


def test_delay_off_the_sample_grid_at_100_hz():
    # the paper logged at 100 Hz: a 63 ms delay falls between samples
    rng = np.random.default_rng(6)
    t = np.arange(400) * 0.01
    u, y = delayed_step(t, t_step=1.0, u0=0.5, du=0.1, gain=9.134, cutoff=15.36, delay=0.063,
                        sigma=0.02, rng=rng)
    assert estimate_delay(t, u, y).delay_s == pytest.approx(0.063, abs=0.005)


@pytest.mark.parametrize("v", [PAPER, OTHER], ids=["paper", "other"])
def test_delay_from_a_chirp(v):
    rng = np.random.default_rng(8)
    t = np.arange(10000) * H
    u = chirp(t, 0.5, 0.05, 5, 10)
    y = lag_record(u, H, gain=v["b_t"], cutoff=v["w_m"], y0=v["b_t"] * 0.5, sigma=0.1, rng=rng,
                   delay_samples=round(v["delay"] / H))
    assert estimate_delay(t, u, y).delay_s == pytest.approx(v["delay"], abs=0.005)


def test_no_delay_is_zero():
    rng = np.random.default_rng(9)
    t = np.arange(3000) * H
    u, y = delayed_step(t, t_step=1.0, u0=0.5, du=0.1, gain=9.134, cutoff=15.36, delay=0.0,
                        sigma=0.02, rng=rng)
    assert estimate_delay(t, u, y).delay_s == pytest.approx(0.0, abs=0.003)


T = np.arange(100) * H


@pytest.mark.parametrize("call, match", [
    (lambda: fit_motor(T[:10], T[:10], T[:10]), "at least 20 points, got 10"),
    (lambda: fit_motor(T, np.full(100, 0.5), np.sin(T)), "input: expected a varying"),
    (lambda: fit_motor(T, np.sin(T), np.where(T > 0.05, np.nan, 1.0)), "output: expected finite"),
    (lambda: fit_motor(np.r_[T[:50], T[50:] + 0.5], np.sin(T), np.cos(T)), "uniform sampling"),
    (lambda: estimate_delay(T, np.full(100, 0.5), np.sin(T)), "input: expected a varying"),
    (lambda: estimate_delay(T, np.sin(T), np.cos(T), max_delay_s=1.0), "shorter than the record"),
    (lambda: estimate_delay(T[:5], T[:5], T[:5]), "at least 20 points"),
])
def test_bad_input(call, match):
    with pytest.raises(DataError, match=match):
        call()
