"""``bench log compare A B``: the signals two logs share, differences first.

Usage: ``doc = compare_logs(Log(a), Log(b), None, "diff.png")``; ``doc["signals"]`` holds one row
per shared signal (``nrmse``, ``max_abs_diff``, ``samples``), sorted largest difference first.

Without ``signals`` every numeric field (nested ones as ``TOPIC:field.sub[0]``) of every JSON
topic both logs have is compared, bench's own ``/bench/*`` topics aside.  The figure draws the
``max_panels`` largest differences, one signal per panel (so one unit per axis) over its residual
B − A, and says in its caption how many shared signals it left out and which (all of them are in
``--json``, with the signals only one log has).

Decisions: NRMSE = RMS(B − A) / (max A − min A) over the common time span, B interpolated on A's
samples; a constant A has no range, so its rows rank by ``max_abs_diff`` after the others.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bench.errors import DataError
from bench.review.plots import _mpl, _unit, resolve


def nrmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMS(a - b) / (max(a) - min(a)): the residual relative to A's range (NaN for a constant A)."""
    if a.size == 0:
        return math.nan
    rng = float(np.max(a) - np.min(a))
    rms = float(np.sqrt(np.mean((a - b) ** 2)))
    if rng > 0:
        return rms / rng
    return 0.0 if rms == 0 else math.nan


def comparable(log) -> dict[str, None]:
    """``TOPIC:PATH`` of every numeric signal of a log's JSON topics (bench's own topics aside)."""
    out: dict[str, None] = {}
    for topic in sorted(log.channels):
        if topic.startswith("/bench/"):
            continue
        for f in log.signals_of(topic):
            out[f"{topic}:{f}"] = None
    return out


def _rank(row: dict) -> tuple:
    e, d = row["nrmse"], row["max_abs_diff"]
    if e is not None:
        return (0, -e)
    return (1, -(d or 0.0)) if d is not None else (2, 0.0)


def compare_logs(a, b, signals: list[str] | None, output: str | Path | None, *, dpi: int = 110,
                 max_panels: int = 6) -> dict:
    """Compare two :class:`~bench.recording.reader.Log` (see the module docstring).

    Returns
    -------
    dict
        ``signals`` (every compared signal, largest difference first), ``shown`` (the panels
        drawn), ``left_out`` (compared but not drawn), ``only_in_a``, ``only_in_b``, ``output``.
    """
    only_a = only_b = []
    if signals:
        addrs = [resolve(a, s) for s in signals]
    else:
        sa, sb = comparable(a), comparable(b)
        addrs = [s for s in sa if s in sb]
        only_a, only_b = [s for s in sa if s not in sb], [s for s in sb if s not in sa]
        if not addrs:
            raise DataError(f"{a.path} and {b.path} share no signal; name signals with --signal")
    rows, curves = [], {}
    for addr in addrs:
        ta, ya = a.series(addr)
        tb, yb = b.series(resolve(b, addr))
        ok_a, ok_b = np.isfinite(ya), np.isfinite(yb)
        ta, ya, tb, yb = ta[ok_a], ya[ok_a], tb[ok_b], yb[ok_b]
        if not len(ta) or not len(tb):
            rows.append({"signal": addr, "nrmse": None, "max_abs_diff": None, "samples": 0})
            continue
        lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
        sel = (ta >= lo) & (ta <= hi)
        if not sel.any():
            rows.append({"signal": addr, "nrmse": None, "max_abs_diff": None, "samples": 0})
            continue
        yb_on_a = np.interp(ta[sel], tb, yb)
        res = yb_on_a - ya[sel]
        e = nrmse(ya[sel], yb_on_a)
        rows.append({"signal": addr, "nrmse": None if math.isnan(e) else e,
                     "max_abs_diff": float(np.max(np.abs(res))), "samples": int(sel.sum())})
        curves[addr] = (ta, ya, tb, yb, ta[sel], res, e)
    rows.sort(key=_rank)
    drawable = [r["signal"] for r in rows if r["signal"] in curves]
    shown, left_out = drawable[:max_panels], drawable[max_panels:]
    doc = {"output": str(output) if output else None, "signals": rows, "shown": shown,
           "left_out": left_out + [r["signal"] for r in rows if r["signal"] not in curves],
           "only_in_a": only_a, "only_in_b": only_b}
    if output is None:
        return doc
    if not shown:
        raise DataError(f"{a.path} and {b.path} have no overlapping time span for {', '.join(addrs)}")
    _draw(a, b, shown, curves, doc, output, dpi)
    return doc


def _names(items: list[str], limit: int = 8) -> str:
    return ", ".join(items[:limit]) + (f" and {len(items) - limit} more" if len(items) > limit else "")


def _draw(a, b, shown, curves, doc, output, dpi) -> None:
    plt = _mpl()
    n = len(shown)
    fig, axes = plt.subplots(2 * n, 1, figsize=(9, 2.2 * 2 * n + 1.2), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1] * n})
    fig.suptitle(f"A = {a.path.name}   B = {b.path.name}: {n} of {len(doc['signals'])} compared "
                 f"signals, largest NRMSE first", fontsize=10)
    for i, addr in enumerate(shown):
        ta, ya, tb, yb, tr, res, e = curves[addr]
        ax, axr = axes[2 * i, 0], axes[2 * i + 1, 0]
        ax.plot(ta, ya, lw=1.1, label="A")
        ax.plot(tb, yb, lw=1.1, ls="--", label="B")
        u = _unit(a, addr)
        ax.set_ylabel(f"{addr.rpartition(':')[2]} [{u}]" if u else addr.rpartition(":")[2])
        ax.set_title(f"{i + 1}/{n}  {addr}" + (f"  NRMSE {e:.3g}" if not math.isnan(e) else ""), fontsize=9)
        ax.legend(fontsize=7)
        axr.plot(tr, res, color="tab:red", lw=0.9)
        axr.axhline(0, color="k", lw=0.5)
        axr.set_ylabel(f"B − A [{u}]" if u else "B − A")
        for x in (ax, axr):
            x.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    notes = []
    if doc["left_out"]:
        notes.append(f"left out ({len(doc['left_out'])}, smaller differences): {_names(doc['left_out'])}")
    if doc["only_in_a"] or doc["only_in_b"]:
        notes.append(f"only in A: {len(doc['only_in_a'])}, only in B: {len(doc['only_in_b'])} signals "
                     f"(all listed by --json)")
    fig.text(0.01, 0.005, "\n".join(notes) or "every compared signal is drawn", fontsize=7, va="bottom",
             wrap=True)
    fig.tight_layout(rect=(0, 0.03 * max(1, len(notes)), 1, 1))
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
