"""``--plot out.png`` figures of the identification fits (matplotlib, Agg backend: no display).

Usage: ``plot_dynamic([("validation", t, y, yhat)], "fit.png", title="motor")``; the other
``plot_*`` take a fit of :mod:`bench.sysid` and the output path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.errors import DataError


def _figure(rows: int = 1, cols: int = 1, size=(7.0, 4.0)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=size, squeeze=False)
    return plt, fig, axes.ravel()


def _save(plt, fig, path) -> None:
    fig.tight_layout()
    try:
        fig.savefig(Path(path), dpi=110)
    except OSError as exc:
        raise DataError(f"{path}: cannot write the plot: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def plot_inertia(fit, path, *, kind: str, mass_kg: float, gravity_m_s2: float,
                 spacing_m: float | None = None) -> None:
    """T² against wire length with the eq. (20)/(21) fit (the paper's Fig. 11-12)."""
    plt, fig, (ax,) = _figure()
    L = fit.lengths_m
    grid = np.linspace(float(L.min()), float(L.max()), 200)
    ax.plot(L * 1e3, fit.periods_s ** 2, "o", label="measured")
    ax.plot(grid * 1e3, fit.t2_model(grid, mass_kg=mass_kg, gravity_m_s2=gravity_m_s2, kind=kind,
                                     spacing_m=spacing_m), "-", label="fit")
    name = "I_zz" if kind == "bifilar" else "I"
    ax.set(xlabel="wire length [mm]", ylabel="T² [s²]",
           title=f"{kind}: {name} = {fit.inertia_kg_m2 * 1e3:.2f}e-3 kg·m², R² = {fit.r2:.4f}")
    ax.legend()
    _save(plt, fig, path)


def plot_period(t, angle, fit, path) -> None:
    """Angle trace with the zero crossings used."""
    plt, fig, (ax,) = _figure()
    ax.plot(t, angle, lw=0.8, label="angle")
    ax.plot(fit.crossings_s, np.full(len(fit.crossings_s), fit.offset), "x", label="zero crossings")
    ax.set(xlabel="time [s]", ylabel="angle", title=f"period T = {fit.period_s:.4f} s")
    ax.legend()
    _save(plt, fig, path)


def plot_static(fit, path) -> None:
    """The three straight lines of Sec. 3.1.3 (Fig. 14-17)."""
    plt, fig, axes = _figure(1, 3, size=(12.0, 3.8))
    unit = "N·m" if fit.kind == "drag" else "N"
    sym = "K_d" if fit.kind == "drag" else "K_T"
    gsym = "b_d" if fit.kind == "drag" else "b_T"
    m_cmd = fit.m_star ** 2
    for ax, x, y, slope, xl, yl, title in (
            (axes[0], fit.m_star, fit.speed, fit.b_omega, "M*_cmd", "ω [rad/s]",
             f"b_ω = {fit.b_omega:.4g}"),
            (axes[1], fit.speed ** 2, fit.load, fit.coeff, "ω² [rad²/s²]", f"{fit.kind} [{unit}]",
             f"{sym} = {fit.coeff:.4g}"),
            (axes[2], m_cmd, fit.load, fit.gain, "M_cmd", f"{fit.kind} [{unit}]",
             f"{gsym} = {fit.gain:.4g} ({fit.consistency_percent:.2f} % from b_ω²{sym})")):
        ax.plot(x, y, "o", ms=3)
        xs = np.linspace(0, float(np.max(x)), 50)
        ax.plot(xs, slope * xs, "-")
        ax.set(xlabel=xl, ylabel=yl, title=title)
    _save(plt, fig, path)


def plot_dynamic(records, path, *, title: str, zoom_s: float | None = None) -> None:
    """Measured and simulated output of one or more records: ``[(label, t, y, yhat), ...]``.

    ``zoom_s``: add a panel of that many seconds around 43/60 of each record (the paper's Fig. 20
    zooms in at 43 s of 60).
    """
    cols = 2 if zoom_s else 1
    plt, fig, axes = _figure(len(records), cols, size=(12.0 if zoom_s else 9.0, 3.0 * len(records)))
    for r, (label, t, y, yhat) in enumerate(records):
        ax = axes[r * cols]
        ax.plot(t, y, lw=0.6, label="measured")
        ax.plot(t, yhat, lw=1.0, label="model")
        ax.set(xlabel="time [s]", title=label)
        ax.legend(loc="upper right")
        if zoom_s:
            mid = t[0] + (t[-1] - t[0]) * 43 / 60
            sel = np.abs(t - mid) <= zoom_s / 2
            z = axes[r * cols + 1]
            z.plot(t[sel], y[sel], lw=0.8)
            z.plot(t[sel], yhat[sel], lw=1.2)
            z.set(xlabel="time [s]", title=f"zoom at {mid:.1f} s")
    fig.suptitle(title)
    _save(plt, fig, path)
