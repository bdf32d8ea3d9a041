"""Step-response metrics: one definition, versioned (docs/design.md "Step-response metrics").

Usage: ``m = step_metrics(t, phi, t0=1.0, r0=0.0, r1=0.1745, u=tau_x, u_limit=0.5)``, then
``m.settling_time_s`` [s], ``m.overshoot_pct`` [%] (times in s, the response in its own unit).

MATLAB ``stepinfo`` semantics, written out because python-control's ``step_info`` differs when the
initial value is not zero:

* ``yinit`` = mean of y over [t0 - 0.2 s, t0); ``yfinal`` = r1 (tracking); Δ = yfinal - yinit;
  z = (y - yinit) / Δ
* rise time = t(z >= 0.9) - t(z >= 0.1), first crossings
* settling time = time after t0 from which |y - yfinal| <= max(0.02 |Δ|, abs_tol) holds for the rest
  of the window (first sample inside after the last violation); ``settled`` is False when the band is
  still violated at the window end, or when the response has been inside it for less than the dwell
  ``dwell_s`` before the window ends (ours, 0.5 s by default, at most half the window: a response
  that only passes through the band at the last samples, e.g. a diverging oscillation, has not
  settled).  A non-finite sample is outside the band.
* overshoot % = 100 max(0, max z - 1); undershoot % = 100 max(0, -min z)
* control effort = max |u - u_ref| over the window (u_ref: hover for altitude, 0 otherwise);
  effort smoothness = total variation Σ|Δu|
* saturation: fraction of samples at the limit, longest run [s], saturated during the step (bool)

Every :class:`StepMetrics` carries :data:`DEFINITION_VERSION`, its thresholds and its window, so that
nightly numbers stay comparable when the definition changes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: bump when any definition above changes (results carry it)
DEFINITION_VERSION = "2"  # 2: settling needs the dwell; non-finite samples are outside the band
#: length of the pre-step window used for ``yinit`` [s]
PRE_WINDOW_S = 0.2
#: time the response must stay inside the settling band before the window ends [s] (ours: half
#: the paper's slowest attitude settling bound, Table 5's 1 s, so a response that only crosses the
#: band at the end is never counted as settled)
DWELL_S = 0.5


@dataclass
class StepMetrics:
    """Metrics of one step event (see module docstring for the definitions).

    Times in s, percentages in %, effort in the command's unit (normalised, 1).
    """

    t0: float
    t_end: float
    r0: float
    r1: float
    yinit: float
    yfinal: float
    rise_time_s: float
    settling_time_s: float
    settled: bool
    overshoot_pct: float
    undershoot_pct: float
    control_effort: float = math.nan
    effort_variation: float = math.nan
    saturation_fraction: float = math.nan
    saturation_longest_s: float = math.nan
    saturated: bool = False
    band: float = 0.02
    abs_tol: float = 0.0
    dwell_s: float = DWELL_S
    version: str = DEFINITION_VERSION

    def as_dict(self) -> dict:
        """Plain JSON types; a non-finite value (an unmeasurable time) is ``None``."""
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _first_time(t: np.ndarray, mask: np.ndarray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else math.nan


def step_metrics(t, y, *, t0: float, r0: float, r1: float, t_end: float | None = None,
                 u=None, u_ref: float = 0.0, u_limit: float | None = None,
                 band: float = 0.02, abs_tol: float = 0.0, dwell_s: float = DWELL_S) -> StepMetrics:
    """Metrics of the step at ``t0`` from ``r0`` to ``r1`` in the response ``y``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing.
    y : array_like, shape (n,)
        Response (same unit as r0, r1).
    t0, r0, r1 : float
        Step time [s], value before and after.
    t_end : float, optional
        End of the window [s] (default: last sample).
    u : array_like, shape (n,), optional
        Control command for effort and saturation metrics.
    u_ref : float
        Reference level of ``u`` [unit of u] (hover command for altitude, 0 for attitude).
    u_limit : float, optional
        Command limit |u - u_ref| <= u_limit [unit of u] for the saturation metrics.
    band : float
        Relative settling band (0.02 = 2 %).
    abs_tol : float
        Absolute floor of the settling band (same unit as y).
    dwell_s : float
        Least time [s] inside the band before the window ends for ``settled`` (at most half the
        window).

    Raises
    ------
    ValueError
        Shapes differ, the window is empty, or r1 == yinit (no step to measure).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    t_end = float(t[-1]) if t_end is None else float(t_end)
    pre = (t >= t0 - PRE_WINDOW_S) & (t < t0)
    # math.fsum, not np.mean/np.sum: numpy's SIMD pairwise sums depend on memory alignment, so the
    # same run would give metrics differing in the last bits between processes (regression workers)
    if t.size == 0 or t0 > t[-1]:
        raise ValueError(f"the record ends at {t[-1] if t.size else 0:g} s, before the step at {t0:g} s")
    yinit = math.fsum(y[pre]) / int(pre.sum()) if pre.any() else float(y[np.searchsorted(t, t0)])
    win = (t >= t0) & (t <= t_end + 1e-12)
    if not win.any():
        raise ValueError(f"no samples in the window [{t0}, {t_end}] s")
    tw, yw = t[win], y[win]
    yfinal = float(r1)
    delta = yfinal - yinit
    if delta == 0:
        raise ValueError(f"step from {yinit} to {yfinal}: nothing to measure")
    z = (yw - yinit) / delta
    rise = _first_time(tw, z >= 0.9) - _first_time(tw, z >= 0.1)
    tol = max(band * abs(delta), abs_tol)
    outside = np.flatnonzero(~(np.abs(yw - yfinal) <= tol))  # NaN compares False: outside
    if outside.size == 0:
        settling, settled = 0.0, True
    elif outside[-1] == yw.size - 1 or \
            tw[-1] - tw[outside[-1] + 1] < min(dwell_s, 0.5 * (tw[-1] - t0)) - 1e-9:
        settling, settled = math.nan, False
    else:
        settling, settled = float(tw[outside[-1] + 1] - t0), True
    m = StepMetrics(
        t0=float(t0), t_end=t_end, r0=float(r0), r1=float(r1), yinit=yinit, yfinal=yfinal,
        rise_time_s=float(rise), settling_time_s=settling, settled=settled,
        overshoot_pct=float(100 * max(0.0, z.max() - 1)),
        undershoot_pct=float(100 * max(0.0, -z.min())), band=band, abs_tol=abs_tol, dwell_s=dwell_s)
    if u is not None:
        uw = np.asarray(u, dtype=float)[win] - u_ref
        m.control_effort = float(np.max(np.abs(uw)))
        m.effort_variation = math.fsum(np.abs(np.diff(uw)))
        if u_limit is not None:
            at = np.abs(uw) >= u_limit * (1 - 1e-9)
            m.saturation_fraction = float(at.mean())
            m.saturated = bool(at.any())
            dt = float(np.median(np.diff(tw))) if tw.size > 1 else 0.0
            m.saturation_longest_s = _longest_run(at) * dt
    return m


def _longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in ``mask`` (samples)."""
    if not mask.any():
        return 0
    padded = np.concatenate([[0], mask.astype(np.int8), [0]])
    d = np.diff(padded)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int((ends - starts).max())
