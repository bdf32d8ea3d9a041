"""Swing period from an IMU angle trace by zero crossings (Sec. 3.1.2).

Usage: ``swing_period(t, roll).period_s`` [s] (``bench identify period``).  The paper: "the IMU
BNO055 is used to measure the period of a pendulum swinging through the zero-crossing time".

The trace is centred on its mean (the IMU is rarely mounted level). A crossing is counted only
when the angle has left a hysteresis band on the other side, so sensor noise near zero does not add
crossings: the band is the larger of 10 % of the swing amplitude and 4 noise sigmas (ours; sigma
from the median absolute first difference, which a slow swing barely moves); its time is
interpolated linearly between the samples around the sign change (the mean of all sign changes
inside the band, when noise gives several). The period is twice the slope of a straight-line fit
of crossing time against crossing number, which uses every crossing instead of the first and last only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.errors import DataError
from bench.sysid.fit import as_series, require_varying, same_length

#: hysteresis half-band as a fraction of the swing amplitude (ours)
BAND_FRACTION = 0.1
#: hysteresis half-band in noise standard deviations (ours)
NOISE_SIGMAS = 4.0


@dataclass(frozen=True)
class PeriodFit:
    """Swing period.

    Attributes
    ----------
    period_s : float
        T [s].
    crossings_s : ndarray
        Zero-crossing times used [s].
    offset : float
        Mean removed from the angle (same unit as the trace).
    """

    period_s: float
    crossings_s: np.ndarray
    offset: float


def swing_period(t, angle, *, source: str = "") -> PeriodFit:
    """Period of a swinging angle trace from its zero crossings.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s], increasing.
    angle : array_like, shape (n,)
        Swing angle (any unit; rad from the bench's IMU).

    Raises
    ------
    DataError
        Fewer than 3 crossings (less than one full swing), a constant trace, NaN.
    """
    t = as_series(t, "time", min_points=5, source=source)
    x = as_series(angle, "angle", min_points=5, source=source)
    same_length(("time", t), ("angle", x), source=source)
    require_varying(x, "angle", source=source)
    offset = float(np.mean(x))
    x = x - offset
    amplitude = float(np.percentile(np.abs(x), 99))
    sigma = float(np.median(np.abs(np.diff(x)))) / 0.6745 / np.sqrt(2.0)
    band = max(BAND_FRACTION * amplitude, NOISE_SIGMAS * sigma)
    state = 0              # side of the band last seen: +1 above, -1 below, 0 not yet
    left = 0               # last sample that was outside the band
    crossings = []
    for i in np.flatnonzero(np.abs(x) > band):
        side = 1 if x[i] > 0 else -1
        if state and side != state:
            seg = slice(left, i + 1)
            xs, ts = x[seg], t[seg]
            k = np.flatnonzero(np.signbit(xs[:-1]) != np.signbit(xs[1:]))
            tc = ts[k] - xs[k] * (ts[k + 1] - ts[k]) / (xs[k + 1] - xs[k])
            crossings.append(float(np.mean(tc)))
        state, left = side, i
    if len(crossings) < 3:
        raise DataError(f"{source + ': ' if source else ''}angle: expected at least 3 zero "
                        f"crossings (one full swing), got {len(crossings)}")
    c = np.asarray(crossings)
    half = np.polyfit(np.arange(len(c)), c, 1)[0]
    return PeriodFit(2.0 * float(half), c, offset)
