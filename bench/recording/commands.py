"""``bench log``: inspect, plot, export/import, compare and recover MCAP logs.

Human output goes to stderr, ``--json`` output alone to stdout (docs/design.md, CLI conventions).
Heavy imports (numpy, matplotlib) happen inside the commands.
"""

from __future__ import annotations

import sys

import click


def _err(text: str = "") -> None:
    click.echo(text, err=True)


def _json(obj) -> str:
    """Strict JSON for ``--json`` (non-finite numbers become null, odd objects strings)."""
    import orjson

    return orjson.dumps(obj, default=str, option=orjson.OPT_SERIALIZE_NUMPY).decode()


@click.group("log")
def log():
    """Inspect, plot, export and recover MCAP logs."""


def _fmt(v, unit: str = "", digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}{unit}"
    return f"{v}{unit}"


def print_info(info) -> None:
    """The human table of ``bench log info`` (stderr)."""
    from bench.review.plots import limit_text

    state = "complete" if info.complete else (info.truncation or {}).get("state", "truncated").upper()
    _err(f"{info.path}: {state}, {info.size_bytes} bytes, {info.chunks} chunks, "
         f"{info.messages} messages, {_fmt(info.duration_s, ' s')} "
         f"({_fmt(info.start_s, ' s')} .. {_fmt(info.end_s, ' s')})")
    if info.truncation:
        tr = info.truncation
        _err(f"  {tr['state']}: {tr['reason']}; recovered {tr['recovered_chunks']} complete chunks, "
             f"{tr['recovered_messages']} messages up to t = {_fmt(tr['recovered_until_s'], ' s')}; "
             f"{tr['unreadable_bytes']} bytes unreadable. "
             f"Fix with: bench log recover {info.path} -o FIXED.mcap")
        _err(f"  {tr['summary']}")
    _err(f"  {'topic':<28} {'count':>8} {'rate':>10}  fields")
    for t in info.topics:
        fields = ", ".join(f"{f} [{t.units[f]}]" if f in t.units else f
                           for f in t.fields if f not in ("tick", "t_ns"))
        _err(f"  {t.topic:<28} {t.count:>8} {_fmt(t.rate_hz, ' Hz'):>10}  {fields}")
    for name, md in info.metadata.items():
        if name == "system":
            continue
        _err(f"  metadata {name}: " + ", ".join(
            f"{k}={v if not isinstance(v, (dict, list)) else '{...}'}" for k, v in md.items()))
    for a in info.attachments:
        _err(f"  attachment {a['name']} ({a['media_type']}, {a['size_bytes']} bytes)")
    if info.events:
        kinds: dict[str, int] = {}
        for e in info.events:
            kinds[e.get("kind", "?")] = kinds.get(e.get("kind", "?"), 0) + 1
        _err("  events: " + ", ".join(f"{k} x{n}" for k, n in kinds.items()))
    m = info.metrics
    if m:
        _err(f"  verdict: {m.get('verdict', '-')}" + (f" (case {m['case']})" if m.get("case") else ""))
        for s in m.get("specs", []) or []:
            _err(f"    {s.get('verdict', '-'):<5} {s.get('name', s.get('metric', '?')):<24} "
                 f"value {_fmt(s.get('value'))}  limit {limit_text(s)}")


@log.command("info")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
def info_cmd(file, as_json):
    """Topics, counts, rates, duration, metadata, spec verdicts; says if FILE is truncated."""
    from bench.recording.reader import Log

    info = Log(file).info()
    if as_json:
        click.echo(_json(info.to_dict()))
    else:
        print_info(info)


@log.command("recover")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Where to write the repaired log.")
@click.option("--json", "as_json", is_flag=True, help="Print what was recovered as JSON on stdout.")
def recover_cmd(file, output, as_json):
    """Rewrite a truncated or damaged log as a complete MCAP: every intact chunk is kept.

    A damaged chunk is skipped (the chunks after it, the metrics and the summary records are
    kept); one line says what was lost (messages, time ranges).
    """
    from bench.recording.recover import recover

    r = recover(file, output)
    if as_json:
        click.echo(_json(r.to_dict()))
    else:
        lost = f"; {r.summary}" if r.summary else ""
        _err(f"{r.source} was {r.state}: wrote {r.output} with {r.chunks} chunks, {r.messages} messages "
             f"up to t = {_fmt(r.end_s, ' s')}{lost}")


@log.command("export")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for one CSV per topic (and log.json).")
def export_cmd(file, csv_dir):
    """Write one CSV per topic (header row, time in s) plus a manifest for `bench log import`."""
    from bench.recording.csvio import export_csv

    files = export_csv(file, csv_dir)
    _err(f"wrote {len(files)} CSV files to {csv_dir}")


@log.command("import")
@click.argument("source", type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MCAP file to write.")
@click.option("--mapping", metavar="NAME|FILE",
              help="Vehicle-signal mapping: a shipped one (px4, ardupilot), a YAML file, or 'none'. "
                   "Default: the source's shipped mapping.")
@click.option("--json", "as_json", is_flag=True, help="Print what was imported as JSON on stdout.")
def import_cmd(source, output, mapping, as_json):
    """Import a PX4 ULog, ArduPilot DataFlash .bin, ROS 2 bag or `bench log export` folder.

    Every topic and field is kept; the mapping adds /vehicle with bench's signal names (phi, p,
    tau_x_cmd, ...) for `bench identify` and `bench diagnose`.
    """
    from bench.recording.imports import import_log

    r = import_log(source, output, mapping=mapping)
    if as_json:
        click.echo(_json(r.to_dict()))
    else:
        _err(r.line())


def _signal_list(signal, signals) -> list[str]:
    """``--signal A --signal B`` and ``--signals A,B`` together, in order."""
    out = list(signal)
    for group in signals:
        out += [s.strip() for s in group.split(",") if s.strip()]
    return out


@log.command("plot")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--signal", "signal", multiple=True, metavar="TOPIC:FIELD",
              help="Signal to plot (repeatable; also block.port, nested TOPIC:field.sub[0]).")
@click.option("--signals", "signals", multiple=True, metavar="A,B,...", help="Signals, comma-separated.")
@click.option("--view", type=click.Choice(["review", "tracking", "spectra"]), default="review",
              show_default=True,
              help="review: step responses, effort, events; tracking: setpoint vs response per axis; "
                   "spectra: amplitude spectra and spectrograms of rates and actuator commands.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PNG (or SVG/PDF) file.")
def plot_cmd(file, signal, signals, view, output):
    """Plot a log: the review figure (default), setpoint tracking, or spectra."""
    from bench.recording.reader import Log
    from bench.review import views
    from bench.review.plots import plot_log

    log = Log(file)
    chosen = _signal_list(signal, signals) or None
    if view == "review":
        path = plot_log(log, chosen, output)
    elif view == "tracking":
        path = views.plot_tracking(log, output, chosen)
    else:
        path = views.plot_spectra(log, output, chosen)
    _err(f"wrote {path}")


@log.command("compare")
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--signal", "signal", multiple=True, metavar="TOPIC:FIELD",
              help="Signal to compare (repeatable). Default: every numeric field both logs share.")
@click.option("--signals", "signals", multiple=True, metavar="A,B,...", help="Signals, comma-separated.")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Figure to write (overlay and residual, largest differences first).")
@click.option("--max-panels", default=6, show_default=True, type=click.IntRange(1, 40))
@click.option("--json", "as_json", is_flag=True, help="Print every compared signal as JSON on stdout.")
def compare_cmd(a, b, signal, signals, output, max_panels, as_json):
    """Compare the signals A and B share, largest difference (NRMSE) first."""
    from bench.recording.reader import Log
    from bench.review.compare import compare_logs

    if not output and not as_json:
        raise click.UsageError("give -o FIGURE, --json, or both")
    doc = compare_logs(Log(a), Log(b), _signal_list(signal, signals) or None, output,
                       max_panels=max_panels)
    if as_json:
        click.echo(_json(doc))
    else:
        _err(f"{'signal':<40} {'NRMSE':>10} {'max |A-B|':>12}")
        for r in doc["signals"][:40]:
            _err(f"{r['signal']:<40} {_fmt(r['nrmse']):>10} {_fmt(r['max_abs_diff']):>12}")
        if len(doc["signals"]) > 40:
            _err(f"... {len(doc['signals']) - 40} more (--json lists all)")
        _err(f"wrote {output}: {len(doc['shown'])} panels; left out {len(doc['left_out'])} signals "
             f"with smaller differences")


@log.command("layout")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Layout JSON to write.")
def layout_cmd(file, output):
    """Write a Foxglove layout for FILE's case kind (attitude, altitude, position, HIL, flight).

    In Foxglove: Layouts -> Import from file. Every message path in it exists in FILE.
    """
    import json
    from pathlib import Path

    from bench.recording.reader import Log
    from bench.review.layout import layout_for

    doc = layout_for(Log(file))
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    _err(f"wrote {out}: {doc['bench']['kind']} layout, {len(doc['configById'])} panels")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(log())
