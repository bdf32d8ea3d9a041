"""Closed-loop roll axis with hidden effects: the paper's model plus the physics a card may omit.

Plant (paper eq. 22 / 28): ``phi' = p``, ``p' = a - c p - F sign(p)``, ``a' = -w_m a + b u_act``
with ``b = 2 r b_T w_m / Ixx = 2687`` and ``w_m = 15.36 rad/s``; ``c`` (viscous damping) and
``F`` (Coulomb friction) are hidden effects, zero when absent, and ``pole_error`` scales
``w_m`` (and ``b`` with it: the motor keeps unit DC gain) -- a wrong nominal parameter.
The command ``u`` from the controller passes, every 1 ms, through: bias, gain, quantisation,
transport delay (whole milliseconds), deadzone, backlash, saturation, rate limit, first-order
actuator lag.  The measured roll angle may lag (sensor lag) and both measurements carry white
noise.

Controller (paper Table 6, cascaded PID for roll at 200 Hz, ours): outer P on the
angle (ours: 2, see KP_O), inner PID (0.066, 0.23, 0.0023) on the rate with the derivative on the
measured rate through a 40 rad/s first-order filter (ours), output capped at +-0.5 (Sec. 3.3.1) with
conditional integration.  Recorded: ``time``, ``u`` (the capped command), ``roll`` and ``rate``
(measured) at 200 Hz.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import linalg

#: paper values (eq. 28, Table 3); the light/low levels are ours
W_M = 15.36
#: outer-loop gain: the paper's Table 6 gives 4, but with the 60 ms delay our 200 Hz loop then
#: limit-cycles into the +-0.5 cap; 2 keeps it stable yet lightly damped (ours)
KP_O = 2.0
WF = 40.0  # derivative filter [rad/s] (ours)
B_ROLL = 2687.0
NOISE = {
    "paper": (np.sqrt(2.5e-4), np.sqrt(5e-2)),  # Table 3 R: angle, rate variances
    "light": (0.002, 0.01),
    "low": (0.0005, 0.002),
}
EFFECT_NAMES = ("input_delay", "actuator_lag", "saturation", "rate_limit", "deadzone", "input_bias",
                "gain_error", "viscous_damping", "sensor_lag", "coulomb_friction", "backlash",
                "quantization", "pole_error")


@dataclass
class TruthSpec:
    """One synthetic record.

    Parameters
    ----------
    name : str
    category : str
        Benchmark category (free text for the simulator).
    seed : int
        Seeds the reference and the noise.
    effects : dict
        Hidden effects, name -> parameter (issue 9 names and meanings).
    duration_s : float
    noise : str
        ``"paper"`` (Table 3 R), ``"light"`` or ``"low"``.
    reference : str
        ``"steps"`` (random steps plus a small multisine), ``"slow"`` (a 0.15-0.3 Hz sine
        only: low excitation) or ``"burst"`` (gentle steps, and large fast steps inside
        ``burst``).
    burst : tuple of float
        (t0, t1) of the aggressive part for ``reference="burst"`` [s].
    """

    name: str
    category: str
    seed: int
    effects: dict = field(default_factory=dict)
    duration_s: float = 40.0
    noise: str = "light"
    reference: str = "steps"
    burst: tuple = (0.0, 0.0)
    #: noise on what the *controller* sees when it differs from the logged measurement (a
    #: Kalman-filtered feedback, as in the paper, with the raw sensor logged); None: the same
    feedback_noise: str | None = None

    def __post_init__(self):
        for k in self.effects:
            if k not in EFFECT_NAMES:
                raise ValueError(f"unknown effect {k!r}")


def _reference(spec: TruthSpec, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    r = np.zeros_like(t)
    if spec.reference in ("slow", "slow_smooth"):
        f = rng.uniform(0.15, 0.3)
        r = 0.2 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
        if spec.reference == "slow_smooth":  # raised-cosine fade-in: no step at t = 0
            r *= 0.5 - 0.5 * np.cos(np.pi * np.clip(t / 3.0, 0.0, 1.0))
        return r
    big = spec.reference == "steps"
    tk, level = 0.5, 0.0
    while tk < t[-1]:
        in_burst = spec.reference == "burst" and spec.burst[0] <= tk < spec.burst[1]
        if big:
            level = rng.uniform(-0.25, 0.25)
            hold = rng.uniform(1.0, 2.5)
        elif in_burst:
            level = -np.sign(level or 1.0) * rng.uniform(0.3, 0.45)
            hold = rng.uniform(0.6, 1.0)
        else:
            level = rng.uniform(-0.05, 0.05)
            hold = rng.uniform(1.5, 3.0)
        r[t >= tk] = level
        tk += hold
    if big:  # a small multisine (0.5-8 Hz) for excitation above the loop's corner
        for f in (0.7, 1.9, 3.7, 6.1):
            r += 0.01 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return r


def simulate(spec: TruthSpec) -> dict[str, np.ndarray]:
    """Run the closed loop; return ``time``, ``u``, ``roll``, ``rate`` at 200 Hz."""
    rng = np.random.default_rng(spec.seed)
    e = dict(spec.effects)
    h = 1e-3
    sub = 5  # controller and record at 200 Hz
    n_rec = int(round(spec.duration_s / (h * sub)))
    t_rec = np.arange(n_rec) * h * sub
    ref = _reference(spec, t_rec, rng)
    s_ang, s_rate = NOISE[spec.noise]
    v_ang = rng.normal(0.0, s_ang, n_rec)
    v_rate = rng.normal(0.0, s_rate, n_rec)
    if spec.feedback_noise is None:
        f_ang, f_rate = v_ang, v_rate
    else:
        fa, fr = NOISE[spec.feedback_noise]
        f_ang = rng.normal(0.0, fa, n_rec)
        f_rate = rng.normal(0.0, fr, n_rec)

    c = e.get("viscous_damping", 0.0)
    # pole_error: the motor's bandwidth is factor x w_m (unit DC gain kept: b scales with it)
    pole = e.get("pole_error", 1.0)
    A = np.array([[0, 1, 0], [0, -c, 1], [0, 0, -W_M * pole]], float)
    B = np.array([[0, 0], [0, 1], [B_ROLL * pole, 0]], float)
    M = np.zeros((5, 5))
    M[:3, :3] = A
    M[:3, 3:] = B
    E = linalg.expm(M * h)
    Phi, Gam = E[:3, :3], E[:3, 3:]

    bias = e.get("input_bias", 0.0)
    gain = e.get("gain_error", 1.0)
    q = e.get("quantization", 0.0)
    dticks = int(round(e.get("input_delay", 0.0) / h))
    dz = e.get("deadzone", 0.0)
    half_play = 0.5 * e.get("backlash", 0.0)
    sat = e.get("saturation", np.inf)
    rate_step = e.get("rate_limit", np.inf) * h
    lag = e.get("actuator_lag", np.inf)
    lag_a = 1.0 - np.exp(-lag * h) if np.isfinite(lag) else 1.0
    slag = e.get("sensor_lag", np.inf)
    slag_a = 1.0 - np.exp(-slag * h) if np.isfinite(slag) else 1.0
    fric = e.get("coulomb_friction", 0.0)

    x = np.zeros(3)
    buf = np.zeros(dticks + 1)
    bidx = 0
    play_out = None
    rl_out = 0.0
    lag_x = 0.0
    sens = 0.0
    # controller state
    integ = 0.0
    pf = 0.0
    pf_prev = 0.0
    kp_o, kp, ki, kd, wf, cap = KP_O, 0.066, 0.23, 0.0023, WF, 0.5
    T = h * sub
    af = 1.0 - np.exp(-wf * T)
    U = np.zeros(n_rec)
    ROLL = np.zeros(n_rec)
    RATE = np.zeros(n_rec)
    u_cmd = 0.0
    for k in range(n_rec):
        # measure at t_k, then compute the command held over [t_k, t_k + T)
        ROLL[k], RATE[k] = sens + v_ang[k], x[1] + v_rate[k]
        ang_m = sens + f_ang[k]
        rate_m = x[1] + f_rate[k]
        p_ref = kp_o * (ref[k] - ang_m)
        err = p_ref - rate_m
        pf = pf + af * (rate_m - pf)
        deriv = -(pf - pf_prev) / T  # derivative on the measurement
        pf_prev = pf
        raw = kp * err + ki * integ + kd * deriv
        u_cmd = float(np.clip(raw, -cap, cap))
        if raw == u_cmd or np.sign(err) != np.sign(raw):
            integ += err * T
        U[k] = u_cmd
        for _ in range(sub):
            v = (u_cmd + bias) * gain
            if q > 0:
                v = np.round(v / q) * q
            buf[bidx] = v
            bidx = (bidx + 1) % buf.size
            v = buf[bidx] if dticks else v  # oldest sample: dticks ms ago
            if dz > 0:
                v = np.sign(v) * max(abs(v) - dz, 0.0)
            if half_play > 0:
                if play_out is None:
                    play_out = v
                if v - play_out > half_play:
                    play_out = v - half_play
                elif play_out - v > half_play:
                    play_out = v + half_play
                v = play_out
            v = min(max(v, -sat), sat)
            if np.isfinite(rate_step):
                v = rl_out + min(max(v - rl_out, -rate_step), rate_step)
                rl_out = v
            lag_x += lag_a * (v - lag_x)
            f_in = -fric * np.sign(x[1]) if fric else 0.0
            x = Phi @ x + Gam[:, 0] * lag_x + Gam[:, 1] * f_in
            sens += slag_a * (x[0] - sens)
        if not np.all(np.isfinite(x)) or abs(x[0]) > 50:
            raise RuntimeError(f"truth record {spec.name}: closed loop diverged at t={t_rec[k]:.2f}s")
    return {"time": t_rec, "u": U, "roll": ROLL, "rate": RATE}


def simulate_signals(spec: TruthSpec):
    """:func:`simulate` as :class:`bench.signals.Signals` (what the CSV/MCAP loaders return)."""
    from bench.signals import Signals

    data = simulate(spec)
    return Signals(spec.name, {k: (data["time"], v) for k, v in data.items() if k != "time"})


def write_csv(path: str | Path, data: dict[str, np.ndarray]) -> Path:
    """Write a record as a bench CSV (``time`` first)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    keys = ["time"] + [k for k in data if k != "time"]
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for row in zip(*(data[k] for k in keys)):
            w.writerow([f"{v:.9g}" for v in row])
    return p
