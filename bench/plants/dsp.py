"""The few scipy.signal and scipy.stats functions a linear diagnosis calls, without importing them.

Usage::

    y = lfilter(b, a, u)                          # = scipy.signal.lfilter(b, a, u), from rest
    A, B, C, D = tf2ss(num, den); num, den = ss2tf(A, B, C, D)
    f, Pxy = csd(u, y, fs=200.0, nperseg=64)      # also welch, coherence (Welch's defaults)
    thr = chi2_ppf(0.999, 100)                    # = scipy.stats.chi2.ppf

Decisions
---------
``import scipy.signal`` imports scipy.stats, scipy.interpolate, scipy.spatial and scipy.optimize
and rebuilds the docstring of every function it exports: 0.5-0.6 s here, half of a whole
``bench diagnose`` of a 1 s record, for seven functions (README, Performance).  So:

* :func:`lfilter` runs ``lfilter.c``, scipy's own direct form II transposed loop compiled, with
  the same operations in the same order: the same bits (tests/perf/test_perf_dsp.py).  Without
  a C compiler it calls ``scipy.signal.lfilter`` itself.
* :func:`tf2ss` and :func:`ss2tf` are scipy's formulas, for the single-input models of
  :mod:`bench.plants.lti` (leading numerator terms below 1e-14 trimmed as scipy does, without
  its warning): the same bits.
* :func:`welch`, :func:`csd` and :func:`coherence` are Welch's estimate as scipy computes it with
  its defaults (periodic Hann window, 50 % overlap, each segment's mean removed, one-sided power
  density, mean over segments), for an even ``nperseg``: the operations of scipy's
  ``ShortTimeFFT`` in its order, the same bits.
* :func:`chi2_ppf` is the formula scipy.stats evaluates (``2 gammaincinv(df / 2, q)``).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
from scipy import fft, special

from bench.blocks.fmu_build import shared_library


def _kernel():
    """The compiled ``lfilter.c`` (None without a C compiler or a usable user cache folder:
    scipy.signal's lfilter is used)."""
    global _KERNEL
    if _KERNEL is False:
        try:
            lib = shared_library(Path(__file__).resolve().parent / "lfilter.c")
        except OSError:  # the cache folder cannot be made (a file in its place, read-only home)
            lib = None
        _KERNEL = None
        if lib is not None:
            fn = ctypes.CDLL(str(lib)).lfilter
            p, n = ctypes.c_void_p, ctypes.c_long
            fn.argtypes = [p, n, p, n, p, p, n]  # addresses: cheaper per call than pointers
            fn.restype = None
            _KERNEL = fn
    return _KERNEL


_KERNEL = False


def lfilter(b, a, x, *, compiled: bool = True) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x)`` of a 1-D signal from rest (no initial state).

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator coefficients (``a[0] != 0``).
    x : array_like (n,)
        The signal.
    compiled : bool
        False calls scipy.signal's lfilter (the reference the compiled loop is tested against).
    """
    b = np.ascontiguousarray(b, dtype=float)  # at least 1-D, and the kernel reads the memory
    a = np.ascontiguousarray(a, dtype=float)
    x = np.ascontiguousarray(x, dtype=float)
    if a.size == 1:  # scipy's FIR path: a convolution
        return np.convolve(b / a[0], x)[:x.size]
    kernel = _kernel() if compiled else None
    if kernel is None:
        from scipy.signal import lfilter as scipy_lfilter  # no C compiler: scipy's own

        return scipy_lfilter(b, a, x)
    if a[0] == 0.0:
        raise ValueError("lfilter: a[0] must not be 0")
    y = np.empty_like(x)
    kernel(b.ctypes.data, b.size, a.ctypes.data, a.size, x.ctypes.data, y.ctypes.data, x.size)
    return y


def _normalize(num, den):
    """scipy.signal.normalize for one numerator: divide by ``den[0]``, trim leading ~0 terms."""
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    num = np.atleast_2d(np.asarray(num, float))
    if den.size == 0:
        raise ValueError("Denominator must have at least on nonzero element.")
    num, den = num / den[0], den / den[0]
    lead = 0
    while lead < num.shape[1] - 1 and np.all(np.abs(num[:, lead]) <= 1e-14):
        lead += 1
    return num[:, lead:], den


def tf2ss(num, den):
    """``scipy.signal.tf2ss``: the controller canonical form of ``num / den`` (one numerator)."""
    num, den = _normalize(num, den)
    M, K = num.shape[1], den.size
    if M > K:
        raise ValueError("Improper transfer function. `num` is longer than `den`.")
    num = np.hstack((np.zeros((num.shape[0], K - M)), num))
    D = np.atleast_2d(num[:, 0])
    if K == 1:
        D = D.reshape(num.shape)
        return np.zeros((1, 1)), np.zeros((1, D.shape[1])), np.zeros((D.shape[0], 1)), D
    A = np.r_[-np.array([den[1:]]), np.eye(K - 2, K - 1)]
    B = np.eye(K - 1, 1)
    C = num[:, 1:] - np.outer(num[:, 0], den[1:])
    return A, B, C, D.reshape((C.shape[0], B.shape[1]))


def ss2tf(A, B, C, D):
    """``scipy.signal.ss2tf`` of a single-input model with 2-D ``A (n, n), B (n, 1), C (p, n),
    D (p, 1)``: ``num (p, n + 1)`` and ``den (n + 1,)``."""
    A, B, C, D = (np.asarray(m, float) for m in (A, B, C, D))
    if A.size == 0:
        return np.ravel(D), 1
    den = np.poly(A)
    num = np.empty((D.shape[0], A.shape[0] + 1))
    for k in range(D.shape[0]):
        num[k] = np.poly(A - np.dot(B, np.atleast_2d(C[k, :]))) + (D[k] - 1) * den
    return num, den


def _hann(n: int) -> np.ndarray:
    """The periodic Hann window, as scipy's ``general_cosine(n, [0.5, 0.5], sym=False)``."""
    return (0.5 + 0.5 * np.cos(np.linspace(-np.pi, np.pi, n + 1)))[:-1]


def _stft(x, fs: float, nperseg: int) -> np.ndarray:
    """One-sided spectra (frequency, segment) of the half-overlapping, mean-removed, Hann-windowed
    segments, the window scaled to a power density, as scipy's ``ShortTimeFFT`` computes them."""
    if nperseg % 2:
        raise ValueError(f"nperseg must be even, got {nperseg}")
    x = np.asarray(x, float)
    w = _hann(nperseg)
    w = w * (1 / np.sqrt(sum(w * w) / (1 / fs)))  # Python's sum, in order, as scipy's
    hop = nperseg // 2
    S = np.zeros((nperseg // 2 + 1, (x.size - hop) // hop), dtype=complex)
    for p in range(S.shape[1]):
        seg = x[p * hop:p * hop + nperseg]
        S[:, p] = fft.rfft((seg - np.mean(seg, -1, keepdims=True)) * w)
    return S


def _average(P: np.ndarray) -> np.ndarray:
    P[1:-1] *= 2  # one-sided: every bin but 0 and Nyquist twice
    return P.mean(axis=-1) if P.shape[-1] > 1 else P[:, 0]


def csd(x, y, *, fs: float, nperseg: int):
    """``scipy.signal.csd(x, y, fs=fs, nperseg=nperseg)`` (Welch's defaults): (f [Hz], Pxy)."""
    P = _stft(y, fs, nperseg) * _stft(x, fs, nperseg).conj()
    return fft.rfftfreq(nperseg, 1 / fs), _average(P)


def welch(x, *, fs: float, nperseg: int):
    """``scipy.signal.welch(x, fs=fs, nperseg=nperseg)``: (f [Hz], Pxx)."""
    S = _stft(x, fs, nperseg)
    return fft.rfftfreq(nperseg, 1 / fs), _average(S.real ** 2 + S.imag ** 2)


def coherence(x, y, *, fs: float, nperseg: int):
    """``scipy.signal.coherence(x, y, fs=fs, nperseg=nperseg)``: (f [Hz], |Pxy|^2 / (Pxx Pyy))."""
    f, Pxx = welch(x, fs=fs, nperseg=nperseg)
    _, Pyy = welch(y, fs=fs, nperseg=nperseg)
    _, Pxy = csd(x, y, fs=fs, nperseg=nperseg)
    return f, np.abs(Pxy) ** 2 / Pxx / Pyy


def chi2_ppf(q: float, df: float) -> float:
    """``scipy.stats.chi2.ppf(q, df)``: the ``q`` quantile of a chi-square with ``df`` degrees."""
    return float(2 * special.gammaincinv(df / 2, q))
