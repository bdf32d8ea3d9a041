"""Coulomb friction with sticking (Karnopp), as the card Block and the diagnosis replay use it.

Usage: ``f = friction_sim(accel, level=0.4, c=0.1, h=0.005)`` (the mean friction acceleration
[rad/s^2] of each sample of a record).

:func:`friction_sample` steps one record sample; :func:`friction_sim` runs a whole record
(``friction.c``, its compiled bit-identical twin, when a C compiler is available).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from bench.blocks.fmu_build import shared_library

#: friction sub-steps per record sample (ours): the stick/slip instant resolved to h / 10
FRICTION_SUB = 10


def friction_sample(p: float, a: float, level: float, c: float, h: float,
                    sub: int = FRICTION_SUB) -> tuple[float, float]:
    """One record sample of Coulomb friction with sticking (Karnopp), as an acceleration.

    ``p`` is the body's rate at the sample start [rad/s], ``a`` the mean acceleration the input
    applies over the sample [rad/s^2], ``level`` the friction level [rad/s^2], ``c`` viscous
    damping [1/s], ``h`` the sample period [s].  The rate ``p' = a - c p + f`` is stepped ``sub``
    times: stuck (``p == 0`` and ``|a| <= level``), friction holds the applied acceleration;
    slipping, ``-level sign(p)`` (the sign of ``a`` when breaking loose); a body that would
    reverse within a step stops and sticks.  Returns (mean friction over the sample, rate at
    its end).  ``friction.c`` is its compiled twin.
    """
    dt = h / sub
    acc = 0.0
    for _ in range(sub):
        if p == 0.0 and -level <= a <= level:
            f = -a
        else:
            f = -level if (p > 0.0 or (p == 0.0 and a > 0.0)) else level
            p_new = p + dt * (a - c * p + f)
            if (p_new < 0.0 < p or p < 0.0 < p_new) and -level <= a <= level:
                f = -p / dt - a + c * p
                p = 0.0
            else:
                p = p_new
        acc += f
    return acc / sub, p


def _friction_kernel():
    """The compiled ``friction.c`` (None without a C compiler: the Python loop is used)."""
    global _KERNEL
    if _KERNEL is False:
        here = Path(__file__).resolve().parent
        lib = shared_library(here / "friction.c")
        _KERNEL = None
        if lib is not None:
            fn = ctypes.CDLL(str(lib)).friction_sim
            dp = ctypes.POINTER(ctypes.c_double)
            fn.argtypes = [dp, dp, ctypes.c_long, ctypes.c_double, ctypes.c_double,
                           ctypes.c_double, ctypes.c_long, dp]
            fn.restype = None
            _KERNEL = (fn, dp)
    return _KERNEL


_KERNEL = False


def friction_sim(accel: np.ndarray, level: float, c: float, h: float, *,
                 compiled: bool = True) -> np.ndarray:
    """Friction along the rate ``p' = a - c p + f`` simulated from rest, one mean per sample.

    The rate is simulated globally: sticking re-synchronises it with the body at every stop,
    so it does not drift like an open-loop angle.  (Friction from the sign of a *fitted* rate
    cannot stick: the sign of a near-zero rate is noise, and friction averages away exactly
    where it holds the body still -- stick-slip records then came out as deadzone + damping.)
    ``compiled=False`` forces the Python loop (the reference the C kernel is tested against).
    """
    a = np.ascontiguousarray(accel, dtype=float)
    kernel = _friction_kernel() if compiled else None
    if kernel is not None:
        fn, dp = kernel
        out = np.empty_like(a)
        p = ctypes.c_double(0.0)
        fn(a.ctypes.data_as(dp), out.ctypes.data_as(dp), a.size, float(level), float(c),
           float(h), FRICTION_SUB, ctypes.byref(p))
        return out
    out = []
    p = 0.0
    for ak in a.tolist():
        f, p = friction_sample(p, ak, float(level), float(c), h)
        out.append(f)
    return np.array(out)
