"""Plots of a bench log: step responses with their spec marks, control effort, events.

What a step-response panel shows (docs/design.md, "Step-response metrics"): the response and the ideal
step r0 -> r1, the settling band yfinal ± band·|Δ| (2 % by default) shaded from t0 to the window
end, the settling instant (and the spec's upper settling bound when the log holds the spec table),
the overshoot peak, and every event as a vertical marker.  The metrics come from the log's
``/bench/metrics`` message (the case runner's numbers); a log without one (a plain ``bench sim``
recording) gets them from :func:`bench.cases.metrics.step_metrics` (the one versioned definition).

The control-effort panel shows the controller's outputs with the effort spec (dashed) and the
command limit shaded beyond ±limit, and the saturation intervals (``saturation_on`` /
``saturation_off`` events) shaded in time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bench.cases.specs import limit_text
from bench.errors import DataError
from bench.recording.mcapfile import EVENTS_TOPIC, METRICS_TOPIC, VEHICLE_TOPIC

_BENCH_TOPICS = (EVENTS_TOPIC, METRICS_TOPIC)
_SKIP_FIELDS = ("tick", "t_ns")


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# -- signal addressing ---------------------------------------------------------------------------
def resolve(log, signal: str) -> str:
    """``TOPIC:FIELD`` for ``signal`` given as ``TOPIC:FIELD`` or as a ``block.port`` address."""
    if ":" in signal:
        return signal
    block, sep, port = signal.partition(".")
    if sep:
        for topic, ch in sorted(log.channels.items()):
            if ch.metadata.get("block") == block and port in log.fields_of(topic):
                return f"{topic}:{port}"
    raise DataError(f"{log.path}: signal {signal!r}: expected TOPIC:FIELD (e.g. /plant/attitude:phi) "
                    f"or block.port of a recorded block")


def signal_topics(log) -> list[str]:
    """Topics holding block outputs (not the bench's own, not raw HIL topics without a block)."""
    return [t for t, ch in sorted(log.channels.items())
            if t not in _BENCH_TOPICS and ch.metadata.get("block")]


def numeric_fields(log, topic: str) -> list[str]:
    props = log.schema_of(topic).get("properties", {})
    return [f for f, p in props.items() if f not in _SKIP_FIELDS and p.get("type") in ("number", "integer")]


def _unit(log, address: str) -> str:
    topic, _, fld = address.rpartition(":")
    return log.units_of(topic).get(fld, "") if topic in log.channels else ""


# -- step events ---------------------------------------------------------------------------------
def _spec(metrics: dict | None, metric: str) -> dict | None:
    for s in (metrics or {}).get("specs", []) or []:
        if s.get("metric") == metric:
            return s
    return None


def command_limit(log, metrics: dict | None, addresses=()) -> tuple[float, float] | None:
    """The command (saturation) limit and the offset it applies around (hover for altitude).

    From the recorded block's own output ``limit``/``offset`` (channel metadata), else the metrics
    message, else the saturation events; ``None`` when none says.
    """
    for a in addresses:  # the block's own limit first: a cascade's outputs have different ones
        topic = a.rpartition(":")[0]
        md = log.channels[topic].metadata if topic in log.channels else {}
        if "limit" in md:
            try:
                return float(md["limit"]), float(md.get("offset", 0.0))
            except ValueError:
                pass
    for src in (metrics or {}, (metrics or {}).get("metrics") or {}):
        for key in ("command_limit", "u_limit"):
            if isinstance(src.get(key), (int, float)):
                ref = src.get("u_ref")
                return float(src[key]), float(ref) if isinstance(ref, (int, float)) else 0.0
    for e in log.events():
        if e.get("kind", "").startswith("saturation") and isinstance(e.get("limit"), (int, float)):
            return float(e["limit"]), 0.0
    return None


def step_views(log) -> list[dict]:
    """One dict per step event: ``address``, ``t0``, ``r0``, ``r1`` and its ``metrics`` dict."""
    metrics = log.metrics()
    measured = list((metrics or {}).get("events") or [])
    views = []
    for e in log.events():
        if e.get("kind") != "step" or "signal" not in e:
            continue
        try:
            address = resolve(log, str(e["signal"]))
        except DataError:
            continue
        t0 = e.get("t_ns", 0) / 1e9
        m = next((x for x in measured if math.isclose(x.get("t0", -1), t0, abs_tol=1e-9)
                  and x.get("signal") in (e["signal"], address)), None)
        views.append({"address": address, "t0": t0, "r0": float(e.get("r0", 0.0)),
                      "r1": float(e.get("r1", 0.0)), "metrics": m})
    for v in views:
        if v["metrics"] is None:
            v["metrics"] = _local_metrics(log, v)
    return views


def _local_metrics(log, view) -> dict | None:
    try:
        from bench.cases.metrics import step_metrics
    except ImportError:
        return None
    t, y = log.series(view["address"])
    if t.size < 2:
        return None
    return step_metrics(t, y, t0=view["t0"], r0=view["r0"], r1=view["r1"]).as_dict()


def effort_addresses(log) -> list[str]:
    """The controller's outputs (block named ``controller``, else kinds that look like one)."""
    out = []
    for t in signal_topics(log):
        ch = log.channels[t]
        kind = ch.metadata.get("kind", "").lower()
        if ch.metadata.get("block") == "controller" or any(w in kind for w in ("controller", "lqservo",
                                                                              "pid", "compensator")):
            out += [f"{t}:{f}" for f in numeric_fields(log, t)]
    return out


# -- drawing -------------------------------------------------------------------------------------
def _events_markers(ax, events, t_range) -> None:
    for e in events:
        t = e.get("t_ns", 0) / 1e9
        if t_range and not (t_range[0] <= t <= t_range[1]):
            continue
        kind = e.get("kind", "")
        color = {"step": "0.5", "fault": "tab:red", "failsafe": "tab:red"}.get(kind, "tab:purple")
        ax.axvline(t, color=color, lw=0.8, ls=":", zorder=0)
        ax.annotate(kind, (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7, color=color,
                    rotation=90, va="top", ha="right")


def _saturation_spans(events) -> list[tuple[float, float | None]]:
    spans, on = [], None
    for e in sorted(events, key=lambda e: e.get("t_ns", 0)):
        if e.get("kind") == "saturation_on" and on is None:
            on = e["t_ns"] / 1e9
        elif e.get("kind") == "saturation_off" and on is not None:
            spans.append((on, e["t_ns"] / 1e9))
            on = None
    if on is not None:
        spans.append((on, None))
    return spans


def draw_step(ax, log, view, metrics_msg) -> None:
    """One step-response panel with band, settling and overshoot marks."""
    t, y = log.series(view["address"])
    m = view["metrics"] or {}
    r0, r1, t0 = view["r0"], view["r1"], view["t0"]
    unit = _unit(log, view["address"])
    ax.plot(t, y, lw=1.2, label=view["address"])
    ax.step([t[0], t0, t[-1]], [r0, r1, r1], where="post", color="k", ls="--", lw=0.9, label="reference")
    yfinal = m.get("yfinal", r1) if m.get("yfinal") is not None else r1
    yinit = m.get("yinit", r0) if m.get("yinit") is not None else r0
    delta = abs(yfinal - yinit)
    rel = (m.get("band") or 0.02) * delta
    band = max(rel, m.get("abs_tol") or 0.0)
    t_end = m.get("t_end") or t[-1]
    label = (f"settling band ±{100 * (m.get('band') or 0.02):g} %" if band == rel else
             f"settling band ±{band:.3g} (floor: abs_tol)")
    ax.fill_between([t0, t_end], yfinal - band, yfinal + band, color="tab:green", alpha=0.18,
                    label=label)
    ts = m.get("settling_time_s")
    if ts is not None and m.get("settled", True):
        ax.axvline(t0 + ts, color="tab:green", lw=1.0)
        ax.annotate(f"settled {ts:.3g} s", (t0 + ts, yinit + 0.3 * (yfinal - yinit)), fontsize=8,
                    color="tab:green", xytext=(4, 0), textcoords="offset points")
    elif m:
        ax.annotate("not settled in window", (t_end, yfinal), fontsize=8, color="tab:red", ha="right")
    spec = _spec(metrics_msg, "settling_time_s")
    if spec and spec.get("max") is not None:
        ax.axvline(t0 + spec["max"], color="tab:orange", ls="--", lw=0.9,
                   label=f"settling spec {limit_text(spec)} s")
    win = (t >= t0) & (t <= t_end)
    if win.any() and delta > 0:
        sign = 1.0 if yfinal >= yinit else -1.0
        i = int(np.argmax(sign * y[win]))
        tp, yp = t[win][i], y[win][i]
        ov = m.get("overshoot_pct")
        if ov is None:
            ov = 100 * max(0.0, (yp - yinit) / (yfinal - yinit) - 1)
        ax.plot([tp], [yp], "v", color="tab:red", ms=6)
        spec_o = _spec(metrics_msg, "overshoot_pct")
        txt = f"overshoot {ov:.2g} %" + (f" (spec {limit_text(spec_o)})" if spec_o else "")
        ax.annotate(txt, (tp, yp), fontsize=8, color="tab:red", xytext=(4, 4), textcoords="offset points")
    ax.set_ylabel(f"{view['address'].rpartition(':')[2]} [{unit}]" if unit else view["address"])
    ax.legend(fontsize=7, loc="lower right")


def draw_effort(ax, log, addresses, metrics_msg, *, with_spec: bool = True) -> None:
    """Control effort panel: outputs, effort spec, command limit shaded, saturation spans."""
    for a in addresses:
        t, u = log.series(a)
        ax.step(t, u, where="post", lw=1.0, label=a)
    found = command_limit(log, metrics_msg, addresses)
    off = found[1] if found else 0.0
    spec = _spec(metrics_msg, "control_effort") if with_spec else None
    if spec and spec.get("max") is not None:
        # the effort is measured from the same offset (altitude: |f_tCMD - hover|, docs/design.md)
        for s in (1, -1):
            ax.axhline(off + s * spec["max"], color="tab:orange", ls="--", lw=0.9,
                       label=f"effort spec {limit_text(spec)}" if s == 1 else None)
    if found is not None:
        lim, off = found
        lo, hi = ax.get_ylim()
        top, bottom = max(hi, off + 1.2 * lim), min(lo, off - 1.2 * lim)
        label = f"saturation |u| >= {lim:g}" if not off else f"saturation |u - {off:.3g}| >= {lim:g}"
        ax.axhspan(off + lim, top, color="tab:red", alpha=0.12, label=label)
        ax.axhspan(bottom, off - lim, color="tab:red", alpha=0.12)
        ax.set_ylim(min(lo, off - 1.1 * lim), max(hi, off + 1.1 * lim))
    for a, b in _saturation_spans(log.events()):
        ax.axvspan(a, b if b is not None else ax.get_xlim()[1], color="tab:red", alpha=0.2)
    units = {_unit(log, a) for a in addresses}
    ax.set_ylabel(f"command [{units.pop()}]" if len(units) == 1 else "command")
    ax.legend(fontsize=7, loc="upper right")


def plot_log(log, signals: list[str] | None, output: str | Path, *, dpi: int = 110) -> Path:
    """Write the review figure of ``log`` (:func:`review_figure`) to ``output`` (PNG; SVG/PDF by suffix)."""
    plt = _mpl()
    fig = review_figure(log, signals)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def review_figure(log, signals: list[str] | None = None):
    """The review figure of ``log`` as a matplotlib Figure.

    Parameters
    ----------
    signals : list of str or None
        ``TOPIC:FIELD`` (or ``block.port``) to plot, one panel each; ``None``: every step event's
        response, then the control effort (or every signal topic when the log has no step event).
    """
    plt = _mpl()
    metrics_msg = log.metrics()
    views = step_views(log)
    events = log.events()
    panels: list[tuple[str, object]] = []
    if signals:
        for s in signals:
            a = resolve(log, s)
            log.series(a)  # validate now: one clear error before drawing anything
            v = next((v for v in views if v["address"] == a), None)
            panels.append(("step", v) if v else ("signal", a))
    else:
        panels += [("step", v) for v in views]
        eff = effort_addresses(log)
        if views and eff:
            groups = _effort_groups(log, eff)
            measured = _measured_group(log, groups, metrics_msg)
            panels += [("effort", (g, g is measured)) for g in groups]
        if not views:
            panels += [("fields", g) for g in _field_groups(log)]
    left_out = [what for kind, what in panels[MAX_PANELS:]]
    panels = panels[:MAX_PANELS]
    if not panels:
        raise DataError(f"{log.path}: nothing to plot (no signal topics); name signals with --signal")
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.6 * len(panels) + 0.6), sharex=True,
                             squeeze=False)
    title = (metrics_msg or {}).get("case") or log.metadata.get("bench", {}).get("case") or log.path.name
    verdict = (metrics_msg or {}).get("verdict")
    fig.suptitle(f"{title}" + (f" — {verdict.upper()}" if verdict else ""), fontsize=11)
    _truncation_note(fig, log)
    t_all = []
    for ax, (kind, what) in zip(axes[:, 0], panels):
        if kind == "step":
            draw_step(ax, log, what, metrics_msg)
        elif kind == "effort":
            draw_effort(ax, log, what[0], metrics_msg, with_spec=what[1])
        elif kind == "signal":
            t, y = log.series(what)
            ax.plot(t, y, lw=1.0, label=what)
            u = _unit(log, what)
            ax.set_ylabel(f"{what.rpartition(':')[2]} [{u}]" if u else what)
            ax.legend(fontsize=7)
        else:  # fields of one topic that share a unit: one unit per axis
            topic, fields, unit = what
            for f in fields:
                t, y = log.series(f"{topic}:{f}")
                ax.plot(t, y, lw=1.0, label=f)
            ax.set_ylabel(f"{topic} [{unit}]" if unit else topic)
            ax.legend(fontsize=7, loc="upper right", ncol=min(4, len(fields)))
        ax.grid(True, alpha=0.3)
        t_all.append(ax.get_xlim())
    rng = (min(a for a, _ in t_all), max(b for _, b in t_all))
    for ax in axes[:, 0]:
        _events_markers(ax, [e for e in events if e.get("kind") != "step"] if views else events, rng)
    axes[-1, 0].set_xlabel("time [s]")
    if left_out:
        names = [w[0] if isinstance(w, tuple) else (w["address"] if isinstance(w, dict) else str(w))
                 for w in left_out]
        fig.text(0.01, 0.002, f"left out {len(left_out)} more panels (name signals with --signal): "
                 f"{', '.join(map(str, names[:8]))}{' ...' if len(names) > 8 else ''}", fontsize=7,
                 va="bottom")
    fig.tight_layout(rect=(0, 0.02 if left_out else 0, 1, 1))
    return fig


MAX_PANELS = 8


def _effort_groups(log, addresses: list[str]) -> list[list[str]]:
    """Controller outputs grouped by unit and by their block's limit/offset (a cascade's angle
    references, hover-centred thrust and torques each get their own axis)."""
    groups: dict[tuple, list[str]] = {}
    for a in addresses:
        md = log.channels[a.rpartition(":")[0]].metadata
        groups.setdefault((_unit(log, a), md.get("limit"), md.get("offset")), []).append(a)
    return list(groups.values())


def _measured_group(log, groups: list[list[str]], metrics_msg):
    """The group holding the command the case's effort spec measured: the output whose peak
    |u - offset| over the step window is the recorded ``control_effort`` (else the first group)."""
    m = (metrics_msg or {}).get("metrics") or {}
    value, t0, t1 = m.get("control_effort"), m.get("t0"), m.get("t_end")
    if isinstance(value, (int, float)) and isinstance(t0, (int, float)) and isinstance(t1, (int, float)):
        for g in groups:
            off = float(log.channels[g[0].rpartition(":")[0]].metadata.get("offset", 0.0))
            for a in g:
                t, u = log.series(a)
                win = (t >= t0) & (t <= t1)
                if win.any() and math.isclose(float(np.max(np.abs(u[win] - off))), value, rel_tol=1e-6):
                    return g
    return groups[0] if groups else None


def _field_groups(log) -> list[tuple[str, list[str], str]]:
    """``(topic, fields, unit)`` panels of a log without step events: each topic's numeric
    fields split by unit (an imported flight's /vehicle first)."""
    topics = signal_topics(log)
    if not topics:  # an imported log: its vehicle record, then the source topics
        topics = sorted((t for t in log.channels if not t.startswith("/bench/")
                         and log.channels[t].message_encoding == "json"),
                        key=lambda t: (t != VEHICLE_TOPIC, t))
    out = []
    for t in topics:
        by_unit: dict[str, list[str]] = {}
        units = log.units_of(t)
        for f in (numeric_fields(log, t) or log.signals_of(t)):
            by_unit.setdefault(units.get(f, ""), []).append(f)
        out += [(t, fs, u) for u, fs in by_unit.items()]
    return out


def _truncation_note(fig, log) -> None:
    """Say on the figure that the log is truncated or damaged, and up to when it was read."""
    if log.complete:
        return
    info = log.info()
    tr = info.truncation or {}
    end = info.end_s if info.end_s is not None else 0.0
    why = tr.get("summary") or tr.get("reason", "")
    fig.text(0.01, 0.995, f"{tr.get('state', 'truncated').upper()} log: reviewed up to t = {end:.3f} s "
             f"({why})"[:160], color="tab:red", fontsize=8, va="top")
