"""Locate a mismatch in time and frequency, and check a residual (mismatch_methods.md).

* Time: the nominal residual's energy in short sub-windows against the noise floor (estimated
  from third differences of the measurement, independent of any model), with a chi-square
  threshold; flagged sub-windows are merged into spans and each is tagged with the input regime
  it sits in (|u| near its extreme -> saturation, u near zero -> deadzone/friction/backlash,
  large |du/dt| -> rate limit).
* Frequency: bands where the residual is coherent with the input (Welch coherence above its
  99 % null threshold), each with the ratio of empirical transfer functions record / model
  (gain in dB, phase in degrees): linear phase with flat gain -> delay, a roll-off with -45 deg
  at the corner -> lag, a flat gain offset -> gain error.
* Residual checks: whiteness (share of the first 25 autocorrelation lags outside +-2.58/sqrt(N))
  and residual-input cross-correlation on lags -25..25 (positive lags: missing dynamics or a
  wrong delay; negative: feedback) -- MATLAB ``resid``'s 99 % band.
"""

from __future__ import annotations

import numpy as np

# scipy.signal's and scipy.stats's functions, without their 0.5 s import (bench.plants.dsp)
from bench.plants.dsp import chi2_ppf, coherence, csd, welch

SUB_S = 0.5  # sub-window for the time locator [s] (ours)
ALPHA = 1e-3  # per-sub-window false-alarm rate of the chi-square test (ours)


def windows(t: np.ndarray, resid: np.ndarray, floor_sigma: float, u: np.ndarray, name: str,
            *, h: float) -> list[dict]:
    """Time spans where the residual exceeds the noise floor.

    Parameters
    ----------
    t : ndarray (n,)
        Time [s] of the residual samples.
    resid : ndarray (n,)
        Nominal residual y - ŷ.
    floor_sigma : float
        Measurement-noise standard deviation (the floor).
    u : ndarray (n,)
        Input at the same samples (for the regime tag).
    name : str
        Output signal name.
    """
    L = max(int(round(SUB_S / h)), 8)
    nw = resid.size // L
    if nw == 0:
        return []
    E = resid[:nw * L].reshape(nw, L)
    stat = np.sum(E * E, axis=1) / floor_sigma ** 2
    thr = chi2_ppf(1.0 - ALPHA, L)
    flag = stat > thr
    out = []
    i = 0
    umax = np.max(np.abs(u)) or 1.0
    du = np.abs(np.gradient(u, h))
    du_hi = np.percentile(du, 95)
    while i < nw:
        if not flag[i]:
            i += 1
            continue
        j = i
        while j + 1 < nw and flag[j + 1]:
            j += 1
        sl = slice(i * L, (j + 1) * L)
        us = u[sl]
        regime = []
        if np.max(np.abs(us)) > 0.9 * umax:
            regime.append("|u| near its extreme")
        if np.mean(np.abs(us) < 0.1 * umax) > 0.3:
            regime.append("u near zero")
        if np.max(du[sl]) >= du_hi:
            regime.append("fast du/dt")
        out.append({"t0": float(t[sl][0]), "t1": float(t[sl][-1] + h), "signal": name,
                    "excess": float(np.max(stat[i:j + 1]) / L), "regime": regime})
        i = j + 1
    return out


def bands(u: np.ndarray, resid: np.ndarray, yhat: np.ndarray, *, h: float) -> list[dict]:
    """Frequency bands where the residual is coherent with the input.

    ``yhat`` is the nominal prediction; the record's own transfer function is estimated from
    ``yhat + resid`` (the measurement with each window's free response removed in the same way).
    """
    n = u.size
    nper = int(min(256, max(32, 2 ** int(np.log2(max(n // 8, 32))))))
    if n < 2 * nper or np.ptp(u) == 0 or np.ptp(resid) == 0:
        return []  # nothing to be coherent with
    with np.errstate(divide="ignore", invalid="ignore"):
        return _bands(u, resid, yhat, h=h, nper=nper)


def _bands(u, resid, yhat, *, h: float, nper: int) -> list[dict]:
    n = u.size
    f, coh = coherence(u, resid, fs=1.0 / h, nperseg=nper)
    coh = np.nan_to_num(coh)
    k_seg = max(2 * n // nper - 1, 2)  # 50 % overlap
    thr = 1.0 - 0.01 ** (1.0 / (k_seg - 1))
    _, Puu = welch(u, fs=1.0 / h, nperseg=nper)
    _, Puy = csd(u, yhat + resid, fs=1.0 / h, nperseg=nper)
    _, Pum = csd(u, yhat, fs=1.0 / h, nperseg=nper)
    ratio = Puy / np.where(np.abs(Pum) > 0, Pum, np.nan)
    sig = (coh > thr) & (f > 0)
    out = []
    i = 0
    while i < f.size:
        if not sig[i]:
            i += 1
            continue
        j = i
        while j + 1 < f.size and sig[j + 1]:
            j += 1
        r = ratio[i:j + 1]
        r = r[np.isfinite(r)]
        g = float(20 * np.log10(np.abs(np.mean(r)))) if r.size else None
        ph = float(np.degrees(np.angle(np.mean(r)))) if r.size else None
        out.append({"f0_hz": float(f[i]), "f1_hz": float(f[j]), "coherence": float(np.max(coh[i:j + 1])),
                    "gain_db": g, "phase_deg": ph})
        i = j + 1
    return out


def residual_checks(resid: np.ndarray, u: np.ndarray, *, lags: int = 25) -> dict:
    """Whiteness and residual-input cross-correlation with the 99 % band (+-2.58/sqrt(N))."""
    e = resid - np.mean(resid)
    v = u - np.mean(u)
    n = e.size
    band = 2.58 / np.sqrt(n)
    se = np.sqrt(np.sum(e * e)) or 1.0
    sv = np.sqrt(np.sum(v * v)) or 1.0
    ac = np.array([np.sum(e[k:] * e[:n - k]) for k in range(1, lags + 1)]) / se ** 2
    cc = np.array([np.sum(e[k:] * v[:n - k]) if k >= 0 else np.sum(e[:n + k] * v[-k:])
                   for k in range(-lags, lags + 1)]) / (se * sv)
    pos = cc[lags + 1:]
    neg = cc[:lags]
    return {
        "band": float(band),
        "autocorr_outside": int(np.sum(np.abs(ac) > band)),
        "autocorr_max": float(np.max(np.abs(ac))),
        "white": bool(np.sum(np.abs(ac) > band) <= 1),
        "xcorr_outside_positive_lags": int(np.sum(np.abs(pos) > band)),
        "xcorr_outside_negative_lags": int(np.sum(np.abs(neg) > band)),
        "xcorr_max": float(np.max(np.abs(cc))),
        "lags": lags,
    }
