"""``bench log export --csv DIR`` and ``bench log import DIR -o FILE``.

Export writes one CSV per topic plus a manifest, so a folder can be turned back into an MCAP log:

* ``DIR/<topic>.csv`` (``/plant/attitude`` -> ``plant.attitude.csv``): header row ``time,<field>...``,
  ``time`` = log time in s written as an exact decimal of the nanoseconds (``1.001000000``), one row
  per message; fields in first-seen order.  Cells: numbers in shortest round-trip form, strings as
  they are, ``true``/``false``, an empty cell for a field a message lacks, and JSON text for lists
  and objects (or for a column whose values mix kinds).
* ``DIR/log.json``: header, metadata records, channels (topic, file, schema, channel metadata,
  column types) and attachments (copied to ``DIR/attachments/``).

Only JSON channels are exported: Foxglove's protobuf views of a log (``/tf``, ``/bench/log``)
restate its JSON topics.  Export -> import -> export gives byte-identical folders (tested): every
cell is written so that parsing it back and writing it again gives the same text.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import orjson

from bench.errors import DataError
from bench.recording.mcapfile import ChunkWriter, dumps, pack_messages
from bench.recording.reader import Log

FORMAT = "bench-log-csv/1"
MANIFEST = "log.json"
_INT = re.compile(r"-?\d+\Z")


def topic_file(topic: str) -> str:
    """CSV file name of a topic: ``/plant/attitude`` -> ``plant.attitude.csv``."""
    name = topic.strip("/").replace("/", ".") or "root"
    return re.sub(r"[^A-Za-z0-9._-]", "_", name) + ".csv"


def _ns_text(ns: int) -> str:
    sign = "-" if ns < 0 else ""
    ns = abs(int(ns))
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _parse_ns(text: str, where: str) -> int:
    m = re.fullmatch(r"(-?)(\d+)(?:\.(\d{1,9}))?", text.strip())
    if not m:
        raise DataError(f"{where}: time: expected seconds like 1.250000000, got {text!r}")
    ns = int(m.group(2)) * 1_000_000_000 + int((m.group(3) or "").ljust(9, "0"))
    return -ns if m.group(1) else ns


def _kind(v) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string" if v != "" else "json"
    return "json"


def _cell(v, kind: str) -> str:
    if v is _MISSING:
        return ""
    if kind == "number":
        return repr(v)
    if kind == "string":
        return v
    if kind == "boolean":
        return "true" if v else "false"
    return orjson.dumps(v).decode()


def _parse(cell: str, kind: str, where: str):
    if kind == "number":
        try:
            return int(cell) if _INT.match(cell) else float(cell)
        except ValueError:
            raise DataError(f"{where}: expected a number, got {cell!r}") from None
    if kind == "string":
        return cell
    if kind == "boolean":
        if cell not in ("true", "false"):
            raise DataError(f"{where}: expected true or false, got {cell!r}")
        return cell == "true"
    try:
        return orjson.loads(cell)
    except orjson.JSONDecodeError:
        raise DataError(f"{where}: expected JSON, got {cell!r}") from None


_MISSING = object()


def export_csv(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write every topic of the log at ``path`` as CSV into ``out_dir`` (plus ``log.json``).

    Returns the CSV files written.
    """
    log = Log(path)
    log.require_complete()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    channels = []
    for cid in sorted(log._by_id):
        ch = log._by_id[cid]
        if ch.message_encoding != "json":
            # Foxglove's protobuf views (/tf, /bench/log) restate JSON topics: not CSV material
            continue
        lts, msgs = log.messages(ch.topic)
        cols: dict[str, None] = {}
        for m in msgs:
            for k in m:
                cols.setdefault(k, None)
        if not msgs:
            cols = dict.fromkeys(log.fields_of(ch.topic))
        kinds = {}
        for c in cols:
            seen = {_kind(m[c]) for m in msgs if c in m}
            kinds[c] = seen.pop() if len(seen) == 1 else "json"
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["time", *cols])
        for lt, m in zip(lts.tolist(), msgs):
            w.writerow([_ns_text(lt)] + [_cell(m.get(c, _MISSING), kinds[c]) for c in cols])
        f = out / topic_file(ch.topic)
        f.write_text(buf.getvalue(), encoding="utf-8")
        written.append(f)
        sch = log.schema_record(ch.topic)
        channels.append({
            "topic": ch.topic, "file": f.name, "message_encoding": ch.message_encoding,
            "metadata": dict(ch.metadata),
            "schema": None if sch is None else {"name": sch.name, "encoding": sch.encoding,
                                                "data": sch.data.decode("utf-8")},
            "columns": [{"name": c, "type": kinds[c]} for c in cols]})
    attachments = []
    if log._scan.attachments:
        (out / "attachments").mkdir(exist_ok=True)
    for a in log._scan.attachments:
        fname = re.sub(r"[^A-Za-z0-9._-]", "_", a.name)
        (out / "attachments" / fname).write_bytes(a.data)
        attachments.append({"name": a.name, "media_type": a.media_type, "file": f"attachments/{fname}",
                            "log_time": a.log_time, "create_time": a.create_time})
    manifest = {
        "format": FORMAT,
        "header": {"profile": getattr(log._scan.header, "profile", ""),
                   "library": getattr(log._scan.header, "library", "")},
        "metadata": [{"name": m.name, "data": dict(m.metadata)} for m in log._scan.metadata],
        "channels": channels, "attachments": attachments}
    (out / MANIFEST).write_bytes(orjson.dumps(manifest, option=orjson.OPT_INDENT_2) + b"\n")
    return written


def import_csv(in_dir: str | Path, output: str | Path, *, chunk_s: float = 1.0) -> int:
    """Build an MCAP log from a folder written by :func:`export_csv`; return the message count."""
    src = Path(in_dir)
    mf = src / MANIFEST
    if not mf.is_file():
        raise DataError(f"{src}: no {MANIFEST}; expected a folder written by `bench log export --csv`")
    try:
        manifest = orjson.loads(mf.read_bytes())
    except orjson.JSONDecodeError as exc:
        raise DataError(f"{mf}: not valid JSON ({exc})") from None
    if manifest.get("format") != FORMAT:
        raise DataError(f"{mf}: format: expected {FORMAT!r}, got {manifest.get('format')!r}")
    w = ChunkWriter(output, compression="zstd")
    hdr = manifest.get("header", {})
    w.start(profile=hdr.get("profile", ""), library=hdr.get("library", ""))
    for m in manifest.get("metadata", []):
        w.add_metadata(m["name"], m["data"])
    for a in manifest.get("attachments", []):
        p = src / a["file"]
        if not p.is_file():
            raise DataError(f"{mf}: attachment {a['name']!r}: file {p} is missing")
        w.add_attachment(a["name"], a["media_type"], p.read_bytes(), log_time=a.get("log_time", 0),
                         create_time=a.get("create_time", 0))
    msgs = []  # (log_time, channel order, channel id, payload)
    for order, ch in enumerate(manifest.get("channels", [])):
        sid = 0
        if ch.get("schema"):
            s = ch["schema"]
            sid = w.add_schema(s["name"], s["encoding"], s["data"].encode("utf-8"))
        cid = w.add_channel(ch["topic"], ch["message_encoding"], sid, ch.get("metadata", {}))
        f = src / ch["file"]
        if not f.is_file():
            raise DataError(f"{mf}: topic {ch['topic']}: file {f} is missing")
        with f.open(newline="", encoding="utf-8") as fh:
            rows = csv.reader(fh)
            header = next(rows, None)
            cols = [c["name"] for c in ch["columns"]]
            if header != ["time", *cols]:
                raise DataError(f"{f}:1: expected columns {','.join(['time', *cols])}, "
                                f"got {','.join(header or [])}")
            kinds = [c["type"] for c in ch["columns"]]
            for line, row in enumerate(rows, start=2):
                where = f"{f}:{line}"
                if len(row) != len(header):
                    raise DataError(f"{where}: expected {len(header)} cells, got {len(row)}")
                lt = _parse_ns(row[0], where)
                d = {c: _parse(cell, k, f"{where}: column {c!r}")
                     for c, k, cell in zip(cols, kinds, row[1:]) if cell != ""}
                msgs.append((lt, order, cid, dumps(d)))
    msgs.sort(key=lambda m: (m[0], m[1]))
    seq: dict[int, int] = {}
    span = round(chunk_s * 1e9)
    start = 0
    while start < len(msgs):
        t_first = msgs[start][0]
        end = start
        while end < len(msgs) and msgs[end][0] - t_first < span:
            end += 1
        part = msgs[start:end]
        seqs = []
        for m in part:
            seqs.append(seq.get(m[2], 0))
            seq[m[2]] = seqs[-1] + 1
        recs, offs = pack_messages([m[2] for m in part], seqs, [m[0] for m in part], [m[3] for m in part])
        w.write_chunk(np.asarray([m[2] for m in part]), np.asarray([m[0] for m in part], dtype=np.int64),
                      recs, offs)
        start = end
    w.finish()
    return len(msgs)
