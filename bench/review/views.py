"""Two more views of a log: setpoint tracking per axis, and spectra (Flight Review's view).

Usage: ``bench log plot LOG --view tracking -o t.png`` / ``--view spectra -o s.png``, or
``plot_tracking(Log(path), "t.png")`` and ``plot_spectra(Log(path), "s.png")``.

**Tracking**: one panel per axis, the setpoint and the response on one axis (one unit), the
tracking error shaded.  Pairs are ``ref_X`` / ``X`` fields of one topic (an imported flight's
``/vehicle``: ``ref_phi``/``phi`` ... ``ref_height``/``height``), and a case log's step events
(the recorded reference block's output against the stepped signal).

**Spectra**: the amplitude spectrum (Welch, Hann windows of about 2 s, one-sided, in the
signal's unit) of the body rates and of the actuator commands, each group on its own axis, and a
spectrogram of each group (the sum of its signals' power, in dB, as Flight Review draws it for
the gyro and the actuator outputs).  Rates are ``p q r`` of ``/vehicle`` or of a topic with those
fields (``/plant/rates``); commands are ``tau_*_cmd``, ``f_t_cmd``, ``m*_cmd`` of ``/vehicle`` or
the controller's outputs.  Every panel says which expected signals the log did not have.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.errors import DataError
from bench.recording.mcapfile import VEHICLE_TOPIC
from bench.review.plots import _mpl, _truncation_note, _unit, effort_addresses, resolve, step_views

_AXES = ("phi", "theta", "psi", "p", "q", "r", "height", "x", "y")
_RATES = ("p", "q", "r")
_COMMANDS = ("tau_x_cmd", "tau_y_cmd", "tau_z_cmd", "f_t_cmd", "m1_cmd", "m2_cmd", "m3_cmd", "m4_cmd")


def tracking_pairs(log) -> list[tuple[str, str]]:
    """``(setpoint, response)`` signal pairs of a log (see the module docstring)."""
    pairs = []
    for topic in sorted(log.channels):
        if topic.startswith("/bench/") or log.channels[topic].message_encoding != "json":
            continue
        fields = log.signals_of(topic)
        for f in fields:
            if f.startswith("ref_") and f[4:] in fields:
                pairs.append((f"{topic}:{f}", f"{topic}:{f[4:]}"))
    refs = [t for t, ch in sorted(log.channels.items()) if ch.metadata.get("block") == "ref"]
    for v in step_views(log):
        for t in refs:
            for f in log.signals_of(t):
                pair = (f"{t}:{f}", v["address"])
                if pair not in pairs:
                    pairs.append(pair)
    order = {name: i for i, name in enumerate(_AXES)}
    return sorted(pairs, key=lambda p: order.get(p[1].rpartition(":")[2], len(order)))


def plot_tracking(log, output: str | Path, signals: list[str] | None = None, *, dpi: int = 110) -> Path:
    """Setpoint vs response per axis (``signals``: ``SETPOINT=RESPONSE`` pairs to choose)."""
    if signals:
        pairs = []
        for s in signals:
            sp, sep, resp = s.partition("=")
            if not sep:
                raise DataError(f"tracking signal {s!r}: expected SETPOINT=RESPONSE, e.g. "
                                f"/vehicle:ref_phi=/vehicle:phi")
            pairs.append((resolve(log, sp), resolve(log, resp)))
    else:
        pairs = tracking_pairs(log)
    if not pairs:
        raise DataError(f"{log.path}: no setpoint/response pairs (ref_X and X fields, or step events); "
                        f"name them with --signal SETPOINT=RESPONSE")
    plt = _mpl()
    fig, axes = plt.subplots(len(pairs), 1, figsize=(9, 2.4 * len(pairs) + 0.8), sharex=True, squeeze=False)
    fig.suptitle(f"{log.path.name}: setpoint tracking", fontsize=11)
    _truncation_note(fig, log)
    for ax, (sp, resp) in zip(axes[:, 0], pairs):
        ts, ys = log.series(sp)
        tr, yr = log.series(resp)
        ax.plot(tr, yr, lw=1.1, label=f"response {resp}")
        ax.step(ts, ys, where="post", lw=1.0, ls="--", color="k", label=f"setpoint {sp}")
        if len(ts) and len(tr):
            on = np.interp(tr, ts, ys)
            ax.fill_between(tr, on, yr, color="tab:red", alpha=0.15, label="error")
            rms = float(np.sqrt(np.nanmean((on - yr) ** 2)))
            ax.set_title(f"{resp.rpartition(':')[2]}: RMS error {rms:.3g}", fontsize=9)
        u = _unit(log, resp) or _unit(log, sp)
        ax.set_ylabel(f"{resp.rpartition(':')[2]} [{u}]" if u else resp.rpartition(":")[2])
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return _save(fig, output, dpi)


def _groups(log) -> list[tuple[str, list[str], list[str]]]:
    """``(title, signals found, expected names not found)`` for the rates and the commands."""
    if VEHICLE_TOPIC in log.channels:
        have = set(log.signals_of(VEHICLE_TOPIC))
        rates = [f"{VEHICLE_TOPIC}:{n}" for n in _RATES if n in have]
        cmds = [f"{VEHICLE_TOPIC}:{n}" for n in _COMMANDS if n in have]
        return [("body rates", rates, [n for n in _RATES if n not in have]),
                ("actuator commands", cmds, [n for n in _COMMANDS if n not in have])]
    rates, missing = [], list(_RATES)
    for topic in sorted(log.channels):
        fields = log.signals_of(topic) if log.channels[topic].message_encoding == "json" else []
        found = [n for n in _RATES if n in fields and n in missing]
        rates += [f"{topic}:{n}" for n in found]
        missing = [n for n in missing if n not in found]
    cmds = effort_addresses(log)
    return [("body rates", rates, missing),
            ("actuator commands", cmds, [] if cmds else ["the controller's outputs"])]


def _uniform(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """The signal on a uniform grid at its median step (logs jitter), and the rate [Hz]."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if len(t) < 16:
        return np.zeros(0), 0.0
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return np.zeros(0), 0.0
    grid = np.arange(t[0], t[-1], dt)
    return np.interp(grid, t, y), 1.0 / dt


def amplitude_spectrum(y: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum (Welch, Hann, ~2 s segments) [Hz], [unit of y]."""
    from scipy.signal import welch

    nper = int(min(len(y), max(64, 2 * fs)))
    f, p = welch(y - np.mean(y), fs=fs, window="hann", nperseg=nper, scaling="spectrum")
    return f, np.sqrt(2 * p)


def plot_spectra(log, output: str | Path, signals: list[str] | None = None, *, dpi: int = 110) -> Path:
    """Amplitude spectra and spectrograms of rates and actuator commands (``signals``: one group)."""
    from scipy.signal import spectrogram

    groups = ([("chosen signals", [resolve(log, s) for s in signals], [])] if signals else _groups(log))
    groups = [g for g in groups if g[1]] or groups
    if not any(g[1] for g in groups):
        raise DataError(f"{log.path}: no body rates or actuator commands to draw spectra of; "
                        f"name signals with --signal")
    plt = _mpl()
    fig, axes = plt.subplots(2 * len(groups), 1, figsize=(9, 2.6 * 2 * len(groups) + 0.8), squeeze=False)
    fig.suptitle(f"{log.path.name}: amplitude spectra and spectrograms", fontsize=11)
    _truncation_note(fig, log)
    for i, (title, addrs, missing) in enumerate(groups):
        ax, axs = axes[2 * i, 0], axes[2 * i + 1, 0]
        power, fs_used, t0 = None, None, 0.0
        units = {_unit(log, a) for a in addrs}
        for a in addrs:
            t, y = log.series(a)
            yu, fs = _uniform(t, y)
            if not len(yu):
                continue
            f, amp = amplitude_spectrum(yu, fs)
            ax.semilogy(f[1:], np.maximum(amp[1:], 1e-12), lw=0.9, label=a.rpartition(":")[2])
            if fs_used is None or abs(fs - fs_used) < 1e-6 * fs:
                fq, tt, sxx = spectrogram(yu - np.mean(yu), fs=fs, nperseg=int(min(len(yu), max(64, fs / 2))),
                                          noverlap=None, scaling="spectrum")
                if power is None:
                    power, fs_used, freqs, times, t0 = sxx, fs, fq, tt, float(t[0])
                elif sxx.shape == power.shape:
                    power = power + sxx
        unit = units.pop() if len(units) == 1 else ""
        note = f" — not in this log: {', '.join(missing)}" if missing else ""
        ax.set_title(f"{title}: amplitude spectrum{note}", fontsize=9)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"amplitude [{unit}]" if unit else "amplitude")
        if addrs:
            ax.legend(fontsize=7, ncol=4)
        ax.grid(True, which="both", alpha=0.3)
        if power is not None:
            mesh = axs.pcolormesh(times + t0, freqs, 10 * np.log10(np.maximum(power, 1e-20)), shading="auto",
                                  cmap="viridis")
            fig.colorbar(mesh, ax=axs, label=f"dB [{unit}²]" if unit else "dB")
            axs.set_title(f"{title}: spectrogram (power summed over {len(addrs)} signals)", fontsize=9)
        else:
            axs.set_title(f"{title}: too few samples for a spectrogram", fontsize=9)
        axs.set_ylabel("frequency [Hz]")
        axs.set_xlabel("time [s]")
    fig.tight_layout()
    return _save(fig, output, dpi)


def _save(fig, output, dpi) -> Path:
    plt = _mpl()
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
