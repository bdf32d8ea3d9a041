"""The compiled RK4 kernel of the vehicle truth: layout, on-demand build, and the ctypes binding.

    k = Kernel()                        # builds kernel.c once per source version (cached)
    P = k.params()                      # a zeroed parameter vector; fill by name: P[k.p("mass")] = ...
    x = k.state()                       # a zeroed state vector; k.x("phi") etc.
    step = k.advance(P, x, step, nsub, u_hist, k_now, wind, latch, out)

Decisions
---------
* The parameter and state indices are defined here once and prepended to ``kernel.c`` as
  ``#define`` lines before compiling, so Python and C cannot disagree about the layout.
* The shared library is built with the system C compiler (``cc``, ``-O2``) into a cache folder
  outside the checkout (``$XDG_CACHE_HOME`` or ``~/.cache``, then the temp folder), named by the
  hash of the generated source, so a changed kernel is rebuilt and a checkout stays clean.
* Fixed-step RK4 at h = 0.5 ms (ours): the fastest dynamics are the motors (15.36 rad/s) and the
  sensor/fusion lags (200 rad/s, h*w = 0.1); RK4's local error there is ~1e-7 of the state.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

_SOURCE = Path(__file__).with_name("kernel.c")

#: parameter vector layout (name, length)
PARAMS = (
    ("H", 1), ("TC", 1), ("MASS", 1), ("G", 1), ("IXX", 1), ("IYY", 1), ("IZZ", 1), ("ARM", 1),
    ("BT", 1), ("BD", 1), ("KT", 1), ("WM", 4), ("EFF", 4), ("DELAY", 4), ("U0", 4),
    ("DRIFT", 1), ("DRIFT_T0", 1), ("CGX", 1), ("CGY", 1), ("DLIN", 3), ("DQUAD", 3), ("VISC", 3),
    ("COUL", 3),
    ("IGAIN", 4), ("IBIAS", 4), ("IDEAD", 4), ("IBACK", 4), ("ILAG", 4), ("IRATE", 4),
    ("ISAT", 4),
    ("MOUNT_ON", 1), ("MOUNT", 9), ("GBIAS", 3), ("ABIAS", 3), ("FWC_RP", 1), ("FWC_Y", 1),
    ("FLAG", 1), ("LAG", 10), ("FREE", 6), ("FUS_N", 1), ("FUS_PH", 1),
    ("TILT_MOTOR", 1), ("TILT", 1), ("GE_R", 1), ("FLEX", 1), ("FLEX_MH", 1),
    ("MODE_AXIS", 1), ("MODE_WN", 1), ("MODE_ZETA", 1), ("MODE_GAIN", 1), ("JR", 1),
)

#: state vector layout: continuous (integrated) first, then discrete (held) states
CONT = (
    ("X", 1), ("Y", 1), ("Z", 1), ("U", 1), ("V", 1), ("W", 1), ("PHI", 1), ("THETA", 1),
    ("PSI", 1), ("P", 1), ("Q", 1), ("R", 1), ("T", 4), ("FERR", 3), ("FLAG", 3), ("LAG", 10),
    ("MODE", 2),
)
DISCRETE = (("BACK", 4), ("ALAG", 4), ("RATE", 4), ("STUCK", 3), ("MC", 4))

#: the ten sensor outputs the kernel returns, in order
OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height")


def _offsets(layout, start=0):
    out, i = {}, start
    for name, n in layout:
        out[name] = i
        i += n
    return out, i


P_INDEX, NP = _offsets(PARAMS)
X_INDEX, NX_CONT = _offsets(CONT)
_XD, NX_ALL = _offsets(DISCRETE, NX_CONT)
X_INDEX.update(_XD)


def _generated_source() -> str:
    lines = [f"#define P_{k} {v}" for k, v in P_INDEX.items()]
    lines += [f"#define X_{k} {v}" for k, v in X_INDEX.items()]
    lines += [f"#define NX_CONT {NX_CONT}", f"#define NX_ALL {NX_ALL}"]
    return "\n".join(lines) + "\n" + _SOURCE.read_text()


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    for cand in (Path(base) / "bench-vehicletruth", Path(tempfile.gettempdir()) / "bench-vehicletruth"):
        try:
            cand.mkdir(parents=True, exist_ok=True)
            if os.access(cand, os.W_OK):
                return cand
        except OSError:
            continue
    raise RuntimeError("vehicletruth: no writable cache folder for the compiled kernel")


def build() -> Path:
    """Compile the kernel (once per source version) and return the shared library's path."""
    src = _generated_source()
    digest = hashlib.sha256(src.encode()).hexdigest()[:16]
    folder = _cache_dir()
    lib = folder / f"vtkernel_{digest}.so"
    if lib.exists():
        return lib
    c_file = folder / f"vtkernel_{digest}.c"
    c_file.write_text(src)
    tmp = folder / f"vtkernel_{digest}.{os.getpid()}.so"
    cc = os.environ.get("CC", "cc")
    proc = subprocess.run([cc, "-O2", "-fPIC", "-shared", "-o", str(tmp), str(c_file), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"vehicletruth: compiling {c_file} failed:\n{proc.stderr}")
    os.replace(tmp, lib)   # atomic: a concurrent build never sees a half-written library
    return lib


_DP = ctypes.POINTER(ctypes.c_double)


class Kernel:
    """The loaded kernel; one per process is enough (``Kernel.shared()``)."""

    _shared: "Kernel | None" = None

    def __init__(self):
        self._lib = ctypes.CDLL(str(build()))
        f = self._lib.vt_advance
        f.restype = ctypes.c_long
        f.argtypes = [_DP, _DP, ctypes.c_long, ctypes.c_int, _DP, ctypes.c_int, _DP, _DP, _DP]
        self._f = f

    @classmethod
    def shared(cls) -> "Kernel":
        if cls._shared is None:
            cls._shared = cls()
        return cls._shared

    @staticmethod
    def params() -> np.ndarray:
        return np.zeros(NP)

    @staticmethod
    def state() -> np.ndarray:
        return np.zeros(NX_ALL)

    @staticmethod
    def ptr(a: np.ndarray):
        """A ctypes pointer to a C-contiguous float64 array (kept alive by the caller)."""
        assert a.dtype == np.float64 and a.flags.c_contiguous
        return a.ctypes.data_as(_DP)

    def advance_ptr(self, P, x, step: int, nsub: int, u_hist, k_now: int, wind, latch, out) -> int:
        """Advance ``nsub`` RK4 steps (pointers from :meth:`ptr`; ``wind`` may be None)."""
        return self._f(P, x, step, nsub, u_hist, k_now, wind, latch, out)
