"""Signal sources: constant, step, ramp, sine, chirp, square-wave chirp, PRBS, table from CSV.

Usage: ``Step("ref", time_s=0.5, final=0.1745, unit="rad")`` (a 10 degree step at 0.5 s),
``Chirp("cmd", mean=0.5, amplitude=0.05, f1_hz=10.0, duration_s=60.0)``; in a system file
``{kind: step, params: {time_s: 0.5, final: 0.1745}}``.

Every source has no inputs and one output ``y`` whose unit is the ``unit`` parameter (``"*"``,
unchecked, by default).  The value at ``t`` is a pure function of ``t`` (computed in the output
pass with plain float math), so a source is exact on the tick grid, restartable and cheap.

Switching instants (step time, PRBS bit edges, chirp start/end) are compared with a tolerance of
:data:`TIME_TOL` = 1e-9 s so that a step at 0.3 s fires at the tick ``k*h`` that *is* 0.3 s even
when that product rounds a hair below 0.3.

Chirps follow the paper's Table 2 (motor identification: chirp of mean 0.48-0.54 M_cmd,
amplitude 0.05 or 0.1, 0-10 Hz over 60 s; validation: square-wave chirp of mean 0.49, amplitude
0.0725, 0-10 Hz, 60 s).  Linear sweep, sine phase (starts at the mean, no jump at t0)::

    phase(tau) = 2*pi*(f0_hz*tau + (f1_hz - f0_hz)*tau**2 / (2*duration_s)),  tau = t - start_s
    chirp        = mean + amplitude*sin(phase)          for 0 <= tau <= duration_s, else mean
    square_chirp = mean + amplitude*sign(sin(phase))    (sign(0) = +1)

The sweep is ``scipy.signal.chirp(tau, f0, duration, f1, method="linear", phi=-90)``, the same
convention as ``bench excite`` (:mod:`bench.sysid.excite`), so a simulated excitation and a
recorded one line up; :func:`chirp` and :func:`square_chirp` are the vectorised forms.
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path

import numpy as np

from bench.blocks.params import number as _num
from bench.blocks.params import whole
from bench.cosim.block import Block, Port
from bench.errors import ConfigError, DataError

#: tolerance on switching instants [s]
TIME_TOL = 1e-9
_TWO_PI = 2.0 * math.pi


# -- vectorised signal functions (also used by bench excite) ------------------------------------
def chirp_phase(t, *, f0_hz: float, f1_hz: float, duration_s: float, start_s: float = 0.0):
    """Phase [rad] of the linear sweep at ``t`` [s] (array or float)."""
    tau = np.asarray(t, dtype=float) - start_s
    return _TWO_PI * (f0_hz * tau + (f1_hz - f0_hz) * tau * tau / (2.0 * duration_s))


def chirp(t, *, mean: float = 0.0, amplitude: float = 1.0, f0_hz: float = 0.0,
          f1_hz: float = 10.0, duration_s: float = 60.0, start_s: float = 0.0) -> np.ndarray:
    """Linear sine chirp (paper Table 2); ``mean`` outside ``[start, start + duration]``."""
    t = np.asarray(t, dtype=float)
    tau = t - start_s
    on = (tau >= -TIME_TOL) & (tau <= duration_s + TIME_TOL)
    y = mean + amplitude * np.sin(chirp_phase(t, f0_hz=f0_hz, f1_hz=f1_hz, duration_s=duration_s,
                                              start_s=start_s))
    return np.where(on, y, mean)


def square_chirp(t, *, mean: float = 0.0, amplitude: float = 1.0, f0_hz: float = 0.0,
                 f1_hz: float = 10.0, duration_s: float = 60.0,
                 start_s: float = 0.0) -> np.ndarray:
    """Square-wave chirp (paper Table 2 validation signal): the sign of the sine chirp."""
    t = np.asarray(t, dtype=float)
    tau = t - start_s
    on = (tau >= -TIME_TOL) & (tau <= duration_s + TIME_TOL)
    s = np.sin(chirp_phase(t, f0_hz=f0_hz, f1_hz=f1_hz, duration_s=duration_s,
                           start_s=start_s))
    return np.where(on, mean + amplitude * np.where(s >= 0, 1.0, -1.0), mean)


# -- blocks --------------------------------------------------------------------------------------
class Source(Block):
    """Base of the sources: ``y = value(t)``; subclasses implement :meth:`value`."""

    inputs = ()
    stateless = True

    def __init__(self, name: str, *, unit: str = "*", period_ticks: int = 1):
        self.outputs = (Port("y", str(unit)),)
        super().__init__(name, period_ticks=period_ticks)

    def value(self, t: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def output(self, t: float) -> None:
        self.y[0] = self.value(t)

    def initialize(self, t0: float) -> None:
        self.y[0] = self.value(t0)

    def step(self, t: float, h: float) -> None:
        pass

    def get_state(self):
        return ()  # a pure function of time: nothing to save

    def set_state(self, state) -> None:
        pass


class Constant(Source):
    """``y = value``."""

    def __init__(self, name: str, *, value: float, unit: str = "*", period_ticks: int = 1):
        super().__init__(name, unit=unit, period_ticks=period_ticks)
        self.v = _num("value", value)

    def value(self, t: float) -> float:
        return self.v

    # y is set by initialize and never changes: nothing to refresh, so the master skips the call
    output = Block.output


class Step(Source):
    """``initial`` before ``time_s``, ``final`` from ``time_s`` on [s]."""

    def __init__(self, name: str, *, time_s: float = 0.0, initial: float = 0.0, final: float = 1.0,
                 unit: str = "*", period_ticks: int = 1):
        super().__init__(name, unit=unit, period_ticks=period_ticks)
        self.time_s = _num("time_s", time_s)
        self.initial, self.final = _num("initial", initial), _num("final", final)
        self._edge = self.time_s - TIME_TOL

    def value(self, t: float) -> float:
        return self.final if t >= self._edge else self.initial


class Ramp(Source):
    """``initial`` until ``start_s``, then rising at ``slope_per_s`` [unit/s]."""

    def __init__(self, name: str, *, slope_per_s: float, start_s: float = 0.0,
                 initial: float = 0.0, unit: str = "*", period_ticks: int = 1):
        super().__init__(name, unit=unit, period_ticks=period_ticks)
        self.slope = _num("slope_per_s", slope_per_s)
        self.start = _num("start_s", start_s)
        self.initial = _num("initial", initial)

    def value(self, t: float) -> float:
        d = t - self.start
        return self.initial + self.slope * d if d > 0.0 else self.initial


class Sine(Source):
    """``mean + amplitude * sin(2*pi*frequency_hz*t + phase_rad)``."""

    def __init__(self, name: str, *, frequency_hz: float, amplitude: float = 1.0,
                 phase_rad: float = 0.0, mean: float = 0.0, unit: str = "*", period_ticks: int = 1):
        super().__init__(name, unit=unit, period_ticks=period_ticks)
        self.w = _TWO_PI * _num("frequency_hz", frequency_hz, nonneg=True)
        self.amplitude = _num("amplitude", amplitude)
        self.phase = _num("phase_rad", phase_rad)
        self.mean = _num("mean", mean)

    def value(self, t: float) -> float:
        return self.mean + self.amplitude * math.sin(self.w * t + self.phase)


class Chirp(Source):
    """Linear sine chirp of the paper's Table 2 (formula in the module docstring).

    Parameters
    ----------
    mean, amplitude : float
        Centre and peak deviation [unit] (Table 2: 0.48-0.54 and 0.05/0.1 M_cmd).
    f0_hz, f1_hz : float
        Start and end frequency [Hz] (Table 2: 0 and 10).
    duration_s : float
        Sweep length [s] (Table 2: 60); ``mean`` before ``start_s`` and after the sweep.
    start_s : float
        Sweep start [s].
    """

    square = False

    def __init__(self, name: str, *, mean: float = 0.0, amplitude: float = 1.0,
                 f0_hz: float = 0.0, f1_hz: float = 10.0, duration_s: float = 60.0,
                 start_s: float = 0.0, unit: str = "*", period_ticks: int = 1):
        super().__init__(name, unit=unit, period_ticks=period_ticks)
        self.mean, self.amplitude = _num("mean", mean), _num("amplitude", amplitude)
        self.f0 = _num("f0_hz", f0_hz, nonneg=True)
        self.f1 = _num("f1_hz", f1_hz, nonneg=True)
        self.duration = _num("duration_s", duration_s, positive=True)
        self.start = _num("start_s", start_s)
        self._k = (self.f1 - self.f0) / (2.0 * self.duration)

    def value(self, t: float) -> float:
        tau = t - self.start
        if tau < -TIME_TOL or tau > self.duration + TIME_TOL:
            return self.mean
        s = math.sin(_TWO_PI * (self.f0 * tau + self._k * tau * tau))
        if self.square:
            return self.mean + (self.amplitude if s >= 0.0 else -self.amplitude)
        return self.mean + self.amplitude * s


class SquareChirp(Chirp):
    """Square-wave chirp of Table 2: ``mean ± amplitude`` switching with the sign of the chirp."""

    square = True


class PRBS(Source):
    """Pseudo-random binary sequence: ``mean ± amplitude``, one bit every ``bit_s`` seconds.

    A maximum-length sequence of ``2**order - 1`` bits from ``scipy.signal.max_len_seq`` (an
    LFSR), with the register's initial state drawn from ``seed``, repeated periodically.  Its
    spectrum is flat up to about ``0.44 / bit_s`` Hz — the classic identification input.

    Parameters
    ----------
    amplitude : float
        Half the peak-to-peak swing [unit].
    bit_s : float
        Duration of one bit [s]; a multiple of the block's period keeps edges on ticks.
    order : int
        LFSR length (sequence period ``2**order - 1`` bits), 2..32.
    seed : int
        Seed for the initial register state.
    mean : float
        Centre value [unit].
    start_s : float
        Before it the output is ``mean``.
    """

    def __init__(self, name: str, *, amplitude: float = 1.0, bit_s: float = 0.01, order: int = 10,
                 seed: int = 0, mean: float = 0.0, start_s: float = 0.0, unit: str = "*",
                 period_ticks: int = 1):
        from scipy.signal import max_len_seq

        super().__init__(name, unit=unit, period_ticks=period_ticks)
        order, seed = whole("order", order, low=2, high=32), whole("seed", seed, low=0)
        self.amplitude, self.mean = _num("amplitude", amplitude), _num("mean", mean)
        self.bit_s = _num("bit_s", bit_s, positive=True)
        self.start = _num("start_s", start_s)
        rng = np.random.default_rng(seed)
        state = rng.integers(0, 2, order)
        if not state.any():
            state[0] = 1  # the all-zero register is the LFSR's one dead state
        bits, _ = max_len_seq(order, state=state)
        self.bits = bits.astype(float)
        self._levels = [self.mean + self.amplitude * (2.0 * b - 1.0) for b in bits.tolist()]
        self._n = len(self._levels)

    def value(self, t: float) -> float:
        tau = t - self.start
        if tau < -TIME_TOL:
            return self.mean
        return self._levels[int(math.floor(tau / self.bit_s + TIME_TOL)) % self._n]


class Table(Source):
    """A signal read from a CSV file (``time`` column in s, ``t`` accepted), interpolated.

    Parameters
    ----------
    path : str
        CSV file (read with :func:`bench.signals.read_csv`).  In a system YAML a relative path
        is taken relative to the YAML file's folder when the file exists there.
    column : str, optional
        Column to play; may be omitted when the file has exactly one besides ``time``.
    interpolation : {"linear", "zoh"}
        Linear between rows, or hold each row's value until the next row (zero-order hold).
        Outside the table's time span the first/last value is held.
    """

    def __init__(self, name: str, *, path: str, column: str | None = None,
                 interpolation: str = "linear", unit: str = "*", period_ticks: int = 1):
        from bench.signals import read_csv

        super().__init__(name, unit=unit, period_ticks=period_ticks)
        if interpolation not in ("linear", "zoh"):
            raise ConfigError(f"interpolation: expected 'linear' or 'zoh', got {interpolation!r}")
        sig = read_csv(Path(path))
        if column is None:
            if len(sig.columns) != 1:
                raise DataError(f"{path}: name the column to play (column: ...); the file has "
                                f"{', '.join(sig.columns) or 'no data columns'}")
            column = next(iter(sig.columns))
        t, v = sig[column]
        if t.size == 0:
            raise DataError(f"{path}: column {column!r} has no rows")
        if not np.all(np.isfinite(v)):
            i = int(np.flatnonzero(~np.isfinite(v))[0])
            raise DataError(f"{path}:{i + 2}: column {column!r}: expected a finite number, "
                            f"got {v[i]!r}")
        self.path, self.column, self.interpolation = str(path), column, interpolation
        self._t, self._v = t.tolist(), v.tolist()
        self._zoh = interpolation == "zoh"

    def value(self, t: float) -> float:
        ts, vs = self._t, self._v
        if t <= ts[0]:
            return vs[0]
        if t >= ts[-1]:
            return vs[-1]
        # rows are strictly increasing (read_csv checks); tolerance keeps a row's own tick on it
        i = bisect.bisect_right(ts, t + TIME_TOL) - 1
        if self._zoh or abs(t - ts[i]) <= TIME_TOL:
            return vs[i]
        t0, t1 = ts[i], ts[i + 1]
        return vs[i] + (vs[i + 1] - vs[i]) * (t - t0) / (t1 - t0)
