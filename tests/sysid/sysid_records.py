"""Synthetic test-stand records for the sysid tests.

Written from the physics, independently of ``bench.sysid`` (no shared model function, so a bug in
a fit cannot hide behind the same bug in the generator):

* pendulum periods from the compound-pendulum law with the parallel-axis theorem,
  T = 2π √((I + mL²)/(mgL)), not the printed form of eq. (20);
* bifilar periods from T = 2π √(I L / (m g R²)), R = D/2;
* motor records by the exact recursion of a first-order lag under a held input, written out here
  (not scipy's discretisation), or in closed form for a delayed step, or by ``solve_ivp``.

Noise levels are "realistic" guesses (ours): a few ms of period scatter (BNO055 at 100 Hz with
interpolated crossings), a load cell with 0.15-0.3 N of noise at 1 kHz (fit ≈ 60-70 %, as the paper's
67 %), 1-2 % speed scatter from an optocoupler.
"""

from __future__ import annotations

import numpy as np

G = 9.81

#: the paper's values and a second, different vehicle (ours) so nothing leans on the paper's numbers
PAPER = dict(mass=1.789, ixx=23.5e-3, d0=0.0419, izz=36.2e-3, h0=0.0563, b_omega=756.6,
             k_t=14.769e-6, k_d=2.1758e-7, b_t=9.134, w_m=15.36, delay=0.060)
OTHER = dict(mass=2.45, ixx=41.0e-3, d0=0.0655, izz=70.5e-3, h0=0.031, b_omega=612.0,
             k_t=21.3e-6, k_d=3.05e-7, b_t=7.21, w_m=24.5, delay=0.035)


def pendulum_periods(v, lengths, sigma_s, rng):
    L = np.asarray(lengths) + v["d0"]
    T = 2 * np.pi * np.sqrt((v["ixx"] + v["mass"] * L ** 2) / (v["mass"] * G * L))
    return T + rng.normal(0.0, sigma_s, T.shape)


def bifilar_periods(v, lengths, spacing, sigma_s, rng):
    L = np.asarray(lengths) + v["h0"]
    T = 2 * np.pi * np.sqrt(v["izz"] * L / (v["mass"] * G * (spacing / 2) ** 2))
    return T + rng.normal(0.0, sigma_s, T.shape)


def swing_trace(period, *, fs=100.0, duration=20.0, amplitude=0.15, decay_s=15.0, offset=0.02,
                noise=0.002, rng):
    """A damped swing as the IMU sees it: mounting offset, sensor noise [rad]."""
    t = np.arange(int(duration * fs)) / fs
    x = offset + amplitude * np.exp(-t / decay_s) * np.cos(2 * np.pi * t / period + 0.3)
    return t, x + rng.normal(0.0, noise, t.shape)


def stand_points(v, commands, *, load="thrust", speed_sigma=0.01, load_sigma=0.03, rng):
    """Steady points: ω = b_ω M* (1 % scatter), thrust = K_T ω² (+ load-cell noise)."""
    m_star = np.asarray(commands, dtype=float)
    w = v["b_omega"] * m_star
    k = v["k_t"] if load == "thrust" else v["k_d"]
    f = k * w ** 2
    w_meas = w * (1 + rng.normal(0.0, speed_sigma, w.shape))
    return w_meas, f + rng.normal(0.0, load_sigma * np.max(f), f.shape)


def chirp(t, mean, amp, f1, duration, square=False):
    """Linear sweep 0 → f1 Hz written out (phase 2π · f1 t² / (2 T))."""
    s = np.sin(2 * np.pi * 0.5 * f1 / duration * t ** 2)
    return mean + amp * (np.sign(s) if square else s)


def lag_record(u, h, *, gain, cutoff, y0, sigma, rng, delay_samples=0):
    """Thrust of a first-order lag under the held command u[k] (exact recursion)."""
    a = np.exp(-cutoff * h)
    x = np.empty(len(u))
    x[0] = y0
    ud = np.concatenate([np.full(delay_samples, u[0]), u])[: len(u)]
    for k in range(len(u) - 1):
        x[k + 1] = a * x[k] + (1 - a) * gain * ud[k]
    return x + rng.normal(0.0, sigma, x.shape)


def delayed_step(t, *, t_step, u0, du, gain, cutoff, delay, sigma, rng):
    """Closed form: a step of du at t_step reaches the lag after ``delay`` (any real delay)."""
    u = np.where(t >= t_step, u0 + du, u0)
    s = np.clip(t - t_step - delay, 0.0, None)
    y = gain * u0 + gain * du * (1 - np.exp(-cutoff * s))
    return u, y + rng.normal(0.0, sigma, t.shape)


def write_csv(path, **cols) -> str:
    """Write the columns ``cols`` (name -> samples) as a CSV with one header row; its path."""
    names = list(cols)
    np.savetxt(path, np.column_stack([cols[n] for n in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.10g")
    return str(path)
