"""``bench report FILE -o report.html``: one self-contained page per log.

The page a reviewer opens after a nightly failure: verdict, the spec table (one row per spec with
value, limit and verdict), the metrics of every step event, the review figure (step responses with
their marks, effort, events; embedded as a base64 PNG so the file needs nothing else), the
parameters and metadata, timing (simulated time, wall time, real-time factor), topics, events and
the attached YAML files.  No JavaScript, no external CSS or fonts.
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from pathlib import Path

from bench.errors import DataError

_CSS = """
body{font:14px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:70em;
color:#222}
h1{font-size:1.5em;margin-bottom:.2em} h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5em 0} td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f4f4f4} td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#11751e;font-weight:600} .fail{color:#b00020;font-weight:600}
.warn{background:#fff4d6;padding:.6em;border:1px solid #e8c15a}
.badge{display:inline-block;padding:.1em .6em;border-radius:.3em;color:#fff} .badge.pass{background:#11751e}
.badge.fail{background:#b00020}
pre{background:#f7f7f7;padding:.6em;overflow:auto;max-height:30em} img{max-width:100%}
"""


def _e(v) -> str:
    return html.escape("-" if v is None else str(v))


def _num(v) -> str:
    if isinstance(v, bool) or v is None:
        return _e(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return _e(v)


def _table(headers, rows, *, num_cols=()) -> str:
    out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in headers) + "</tr>"]
    for r in rows:
        cells = []
        for i, c in enumerate(r):
            if isinstance(c, tuple):  # (html, css class)
                cells.append(f'<td class="{c[1]}">{c[0]}</td>')
            elif i in num_cols:
                cells.append(f'<td class="num">{_num(c)}</td>')
            else:
                cells.append(f"<td>{_e(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _verdict_cell(v) -> tuple[str, str]:
    v = str(v or "-")
    return _e(v), v if v in ("pass", "fail") else ""


def build_report(log, *, figure_png: bytes | None = None) -> str:
    """The HTML text of the report of ``log`` (a :class:`~bench.recording.reader.Log`)."""
    from bench.review.plots import limit_text

    info = log.info()
    m = info.metrics or {}
    meta = info.metadata
    bench_md = meta.get("bench", {})
    case = m.get("case") or bench_md.get("case") or log.path.stem
    verdict = m.get("verdict")
    parts = [f"<!doctype html><html lang=en><head><meta charset=utf-8>"
             f"<title>{_e(case)} — bench report</title>",
             f"<style>{_CSS}</style></head><body>"]
    badge = f' <span class="badge {_e(verdict)}">{_e(verdict).upper()}</span>' if verdict else ""
    parts.append(f"<h1>{_e(case)}{badge}</h1>")
    parts.append(f"<p>Log <code>{_e(info.path)}</code> — {info.messages} messages, "
                 f"{info.duration_s:.4g} s simulated, {len(info.topics)} topics. "
                 f"bench {_e(bench_md.get('bench_version'))}, git {_e(bench_md.get('git_revision'))}, "
                 f"seed {_e(bench_md.get('seed'))}.</p>")
    if m.get("expect") and m.get("ok") is not None:
        parts.append(f"<p>Expected <b>{_e(m['expect'])}</b>: "
                     f"{'as expected' if m['ok'] else '<span class=fail>NOT as expected</span>'}"
                     + (f" ({_e(m.get('reason'))})" if m.get("reason") else "") + "</p>")
    if m.get("error"):
        parts.append(f'<p class="warn">Run error: {_e(m["error"])}</p>')
    if info.truncation:
        tr = info.truncation
        parts.append(f'<p class="warn">{_e(tr["state"]).capitalize()} log ({_e(tr["reason"])}): '
                     f'{tr["recovered_chunks"]} complete chunks, {tr["recovered_messages"]} messages up to '
                     f't = {_num(tr["recovered_until_s"])} s were read; this review covers only '
                     f'them. {_e(tr["summary"])}</p>')
    parts.append("<h2>Specs</h2>")
    specs = m.get("specs") or []
    if specs:
        parts.append((f"<p>Spec row <b>{_e(m.get('spec_row'))}</b>.</p>" if m.get("spec_row") else "")
                     + _table(["spec", "metric", "value", "limit", "verdict", "note"],
                              [[s.get("name"), s.get("metric"), s.get("value"), limit_text(s),
                                _verdict_cell(s.get("verdict")), s.get("note", "")] for s in specs],
                              num_cols=(2,)))
    else:
        parts.append("<p>No spec verdicts in this log (not a test-case run).</p>")
    events = m.get("events") or []
    if events:
        keys = ["signal", "t0", "r0", "r1", "rise_time_s", "settling_time_s", "settled", "overshoot_pct",
                "undershoot_pct", "control_effort", "saturation_fraction", "saturated"]
        parts.append("<h2>Step events</h2>" + _table(keys, [[ev.get(k) for k in keys] for ev in events],
                                                      num_cols=range(1, len(keys))))
        if events[0].get("version"):
            parts.append(f"<p>Metric definition version {_e(events[0]['version'])}.</p>")
    if figure_png:
        b64 = base64.b64encode(figure_png).decode("ascii")
        parts.append(f'<h2>Plots</h2><img alt="step responses, effort and events" '
                     f'src="data:image/png;base64,{b64}">')
    run = meta.get("run", {})
    parts.append("<h2>Timing</h2>")
    timing = [["simulated time [s]", run.get("stop_time_s", info.duration_s)],
              ["ticks", run.get("ticks")],
              ["step [s]", meta.get("system", {}).get("step_s", bench_md.get("step_s"))],
              ["wall time of the stepping loop [s]", run.get("wall_s")],
              ["real-time factor", run.get("realtime_factor")],
              ["case wall time [s]", m.get("wall_s")],
              ["stopped by", run.get("stopped_by") or m.get("stopped_by")]]
    parts.append(_table(["quantity", "value"], timing, num_cols=(1,)))
    blocks = meta.get("system", {}).get("blocks")
    if isinstance(blocks, list) and blocks:
        step = float(meta["system"].get("step_s") or 0) or None

        def ports(ps):
            return ", ".join(f"{p.get('name')} [{p.get('unit')}]" for p in ps or [])

        parts.append("<h2>System</h2>" + _table(
            ["block", "kind", "rate [Hz]", "feedthrough", "inputs", "outputs"],
            [[b.get("name"), b.get("kind"),
              1.0 / (b.get("period_ticks", 1) * step) if step else None, b.get("feedthrough"),
              ports(b.get("inputs")), ports(b.get("outputs"))] for b in blocks], num_cols=(2,)))
    parts.append("<h2>Parameters and metadata</h2>")
    for name, md in meta.items():
        if name == "run":
            continue
        if name == "system":
            md = {k: v for k, v in md.items() if k != "blocks"}  # shown as the System table
        rows = []
        for k, v in md.items():
            if isinstance(v, str) and v[:1] in "{[":
                try:
                    v = json.loads(v)
                except ValueError:
                    pass
            if isinstance(v, (dict, list)):
                rows.append([k, (f"<pre>{_e(json.dumps(v, indent=1))}</pre>", "")])
            else:
                rows.append([k, v])
        parts.append(f"<h3>{_e(name)}</h3>" + _table(["key", "value"], rows))
    parts.append("<h2>Topics</h2>" + _table(
        ["topic", "messages", "rate [Hz]", "fields"],
        [[t.topic, t.count, t.rate_hz, ", ".join(f"{f} [{t.units[f]}]" if f in t.units else f
                                                 for f in t.fields if f not in ("tick", "t_ns"))]
         for t in info.topics], num_cols=(1, 2)))
    if info.events:
        parts.append("<h2>Events</h2>" + _table(
            ["t [s]", "kind", "fields"],
            [[e.get("t_ns", 0) / 1e9, e.get("kind"),
              ", ".join(f"{k}={v}" for k, v in e.items() if k not in ("t_ns", "tick", "kind"))]
             for e in info.events], num_cols=(0,)))
    atts = log.attachments
    if atts:
        parts.append("<h2>Attachments</h2>")
        for name, data in atts.items():
            try:
                text = data.decode("utf-8")
            except UnicodeDecodeError:
                parts.append(f"<p>{_e(name)} ({len(data)} bytes, binary)</p>")
                continue
            parts.append(f"<details><summary>{_e(name)} ({len(data)} bytes)</summary>"
                         f"<pre>{_e(text)}</pre></details>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_report(path: str | Path, output: str | Path) -> Path:
    """Write the HTML report of the log at ``path`` to ``output``."""
    from bench.recording.reader import Log
    from bench.review.plots import plot_log

    log = Log(path)
    info = log.info()
    if info.messages == 0:
        why = f" ({info.truncation['reason']})" if info.truncation else ""
        raise DataError(f"{log.path}: no messages to report{why}; a log of {info.size_bytes} bytes "
                        f"holds only its header")
    png = None
    with tempfile.TemporaryDirectory() as tmp:
        try:
            fig = plot_log(log, None, Path(tmp) / "review.png")
            png = fig.read_bytes()
        except DataError:
            png = None  # a log with nothing to plot still gets its tables
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_report(log, figure_png=png), encoding="utf-8")
    return out
