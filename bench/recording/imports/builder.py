"""Collect the topics of a foreign log and write them as a bench MCAP.

Usage (inside an importer)::

    b = ImportBuilder("px4", source=path)
    b.add_columns("vehicle_attitude", t_ns, {"timestamp": ts, "q[0]": q0, ...}, instance=0)
    b.metadata["parameters"] = {...}
    b.log(t_ns, "warning", "Low battery")
    vehicle, missing = vehicle_topic(b, load_mapping("px4"))
    result = b.write("flight.mcap", vehicle=vehicle, missing=missing)

Each source topic becomes one JSON channel ``/<prefix>/<name>`` (``/<prefix>/<name>/<i>`` for each
instance of a multi-instance topic) whose messages are the source's messages, every field kept,
flat names such as ``q[0]`` or ``esc[1].esc_rpm`` nested back into arrays and objects (so
Foxglove's message paths ``.q[0]`` and bench's ``TOPIC:q[0]`` both reach them).  Log time is the
time since the log's first sample [ns]; the source's own timestamp field stays in the message.

Decisions
---------
* The messages of all topics are merged in time order into chunks of at most 1 s (ours), so a
  reader that goes by file order sees them as they happened.
* A mapping (:mod:`bench.recording.imports.mapping`) adds the ``/vehicle`` topic with bench's
  signal names, and the vehicle's pose goes to ``/tf`` as ``foxglove.FrameTransform``; log
  messages go to ``/bench/log`` as ``foxglove.Log`` and to the ``log_messages`` metadata record.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path

import numpy as np
import orjson

from bench.recording import foxglove as fx
from bench.recording.mcapfile import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    ChunkWriter,
    dumps_schema,
    inferred_schema,
    pack_messages,
)
from bench.recording.paths import get, nest, parse

CHUNK_NS = 1_000_000_000
CHUNK_BYTES = 4 << 20


@dataclass
class SourceTopic:
    """One source topic (or one instance of it) on its way to a channel."""

    topic: str  # the MCAP topic
    name: str  # the source's message name
    instance: int
    t_ns: np.ndarray
    columns: dict[str, np.ndarray] | None = None  # flat path -> values
    messages: list[dict] | None = None  # already nested (ROS 2)
    units: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)

    def payloads(self) -> list[bytes]:
        if self.messages is not None:
            return [orjson.dumps(m, option=orjson.OPT_SERIALIZE_NUMPY) for m in self.messages]
        return [orjson.dumps(r) for r in _rows(self.columns)]

    def column(self, path: str) -> np.ndarray | None:
        """Numeric values of one flat field, or ``None`` when the topic has no such field."""
        if self.columns is not None:
            v = self.columns.get(path)
            return None if v is None else np.asarray(v, dtype=float)
        tokens = parse(path)
        vals = [get(m, tokens, None) for m in self.messages]
        if not vals or any(not isinstance(v, (int, float)) or isinstance(v, bool) for v in vals):
            return None
        return np.asarray(vals, dtype=float)


def _rows(columns: dict[str, np.ndarray]) -> list[dict]:
    """Nested message dicts, one per row, from flat columns (arrays built column-wise)."""
    groups: dict[str, list[str]] = {}
    for path in columns:
        groups.setdefault(str(parse(path)[0]), []).append(path)
    keys, values = [], []
    n = len(next(iter(columns.values()))) if columns else 0
    for key, members in groups.items():
        keys.append(key)
        if members == [key]:
            values.append(np.asarray(columns[key]).tolist())
            continue
        tokens = [parse(p) for p in members]
        if all(len(t) == 2 and isinstance(t[1], int) for t in tokens) and \
                sorted(t[1] for t in tokens) == list(range(len(tokens))):
            order = sorted(range(len(members)), key=lambda i: tokens[i][1])
            stacked = np.column_stack([np.asarray(columns[members[i]]) for i in order]) if n else []
            values.append(stacked.tolist() if n else [])
            continue
        # deeper nesting (arrays of structs): rebuilt row by row, rare in practice
        cols = [np.asarray(columns[p]).tolist() for p in members]
        values.append([nest(dict(zip(members, row)))[key] for row in zip(*cols)])
    return [dict(zip(keys, row)) for row in zip(*values)]


@dataclass
class ImportResult:
    """What :meth:`ImportBuilder.write` wrote (``--json`` of ``bench log import``)."""

    source: str
    output: str
    format: str
    topics: int
    messages: int
    duration_s: float
    vehicle_signals: list[str]
    vehicle_missing: list[str]
    dropouts: int
    dropout_s: float
    log_messages: int
    parameters: int
    problem: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        v = (f"; /vehicle: {len(self.vehicle_signals)} signals ({' '.join(self.vehicle_signals)})"
             if self.vehicle_signals else "; no /vehicle signals (no mapping matched)")
        miss = f", not in this log: {' '.join(self.vehicle_missing)}" if self.vehicle_missing else ""
        drop = f"; {self.dropouts} dropouts ({self.dropout_s:.3f} s lost)" if self.dropouts else ""
        return (f"wrote {self.output} from {self.format} {self.source}: {self.topics} topics, "
                f"{self.messages} messages, {self.duration_s:.3f} s, {self.parameters} parameters, "
                f"{self.log_messages} log messages{drop}{v}{miss}")


class ImportBuilder:
    """Source topics, metadata and log messages of one import (see the module docstring)."""

    def __init__(self, prefix: str, *, source: str | Path, format: str):
        self.prefix = "/" + prefix.strip("/")
        self.source, self.format = str(source), format
        self.topics: dict[str, SourceTopic] = {}
        self.metadata: dict[str, dict] = {}
        self.logs: list[tuple[int, str, str]] = []  # (t_ns, level, text)
        self.dropouts: list[tuple[int, float]] = []  # (t_ns, duration s)
        self.parameters: dict[str, object] = {}

    def topic_name(self, name: str, instance: int, multi: bool) -> str:
        return f"{self.prefix}/{name}" + (f"/{instance}" if multi else "")

    def add_columns(self, name: str, t_ns, columns: dict[str, np.ndarray], *, instance: int = 0,
                    multi: bool = False, units: dict[str, str] | None = None,
                    metadata: dict[str, str] | None = None) -> SourceTopic:
        topic = self.topic_name(name, instance, multi)
        st = SourceTopic(topic, name, instance, np.asarray(t_ns, dtype=np.int64), columns=columns,
                         units=dict(units or {}), metadata=dict(metadata or {}))
        self.topics[topic] = st
        return st

    def add_messages(self, topic: str, name: str, t_ns, messages: list[dict], *,
                     units: dict[str, str] | None = None, metadata: dict[str, str] | None = None):
        st = SourceTopic(topic, name, 0, np.asarray(t_ns, dtype=np.int64), messages=messages,
                         units=dict(units or {}), metadata=dict(metadata or {}))
        self.topics[topic] = st
        return st

    def find(self, name: str, instance: int = 0) -> SourceTopic | None:
        """The source topic ``name`` (its ``instance``), for the mapping."""
        for st in self.topics.values():
            if st.name == name and st.instance == instance:
                return st
        return None

    def log(self, t_ns: int, level: str, text: str) -> None:
        self.logs.append((int(t_ns), level, str(text)))

    # -- writing -------------------------------------------------------------------------------
    def write(self, output: str | Path, *, vehicle: SourceTopic | None = None,
              missing: list[str] = (), mapping_name: str = "", problem: str = "") -> ImportResult:
        """Write the MCAP; ``vehicle`` is the mapped ``/vehicle`` topic (``mapping.vehicle_topic``)."""
        w = ChunkWriter(output, compression="zstd")
        w.start(library=f"bench/{version('bench')} import {self.format}")
        meta = {"format": self.format, "source": Path(self.source).name, "prefix": self.prefix}
        if mapping_name:
            meta["mapping"] = mapping_name
        if problem:
            meta["problem"] = problem
        w.add_metadata("import", meta)
        for name, md in self.metadata.items():
            w.add_metadata(name, {str(k): v if isinstance(v, str) else orjson.dumps(v, default=str).decode()
                                  for k, v in md.items()})
        if self.parameters:
            w.add_metadata("parameters", {k: orjson.dumps(v).decode() for k, v in self.parameters.items()})
        if self.dropouts:
            w.add_metadata("dropouts", {"count": str(len(self.dropouts)), "list": orjson.dumps(
                [{"t_s": t / 1e9, "duration_s": d} for t, d in self.dropouts]).decode()})
        if self.logs:
            w.add_metadata("log_messages", {"count": str(len(self.logs)), "list": orjson.dumps(
                [{"t_s": t / 1e9, "level": lv, "text": tx} for t, lv, tx in self.logs]).decode()})

        streams = []  # (channel id, t_ns array, payloads)
        topics = list(self.topics.values()) + ([vehicle] if vehicle is not None else [])
        for st in topics:
            payloads = st.payloads()
            if not payloads:
                continue
            sample = orjson.loads(payloads[0])
            name = f"{self.prefix.strip('/')}.{st.name}" if st is not vehicle else "bench.vehicle"
            sid = w.add_schema(name, SCHEMA_ENCODING, dumps_schema(inferred_schema(st.topic, sample)))
            md = {"source_name": st.name, "instance": str(st.instance), **st.metadata}
            if st.units:
                md["units"] = orjson.dumps(st.units).decode()
            cid = w.add_channel(st.topic, MESSAGE_ENCODING, sid, md)
            streams.append((cid, st.t_ns, payloads))
        if vehicle is not None and {"phi", "theta", "psi"} <= set(vehicle.columns):
            streams.append(_tf_stream(w, vehicle))
        if self.logs:
            name, enc, data = fx.log_schema()
            sid = w.add_schema(name, enc, data)
            cid = w.add_channel(fx.LOG_TOPIC, enc, sid, {})
            streams.append((cid, np.array([t for t, _, _ in self.logs], dtype=np.int64),
                            [fx.log_message(t, tx, level=lv, name=self.format) for t, lv, tx in self.logs]))
        n = _write_chunks(w, streams)
        w.finish()
        t_all = [s[1] for s in streams if len(s[1])]
        dur = (max(int(t.max()) for t in t_all) - min(int(t.min()) for t in t_all)) / 1e9 if t_all else 0.0
        return ImportResult(
            source=self.source, output=str(output), format=self.format, topics=len(streams),
            messages=n, duration_s=dur,
            vehicle_signals=[c for c in (vehicle.columns if vehicle is not None else {}) if c != "t_s"],
            vehicle_missing=list(missing), dropouts=len(self.dropouts),
            dropout_s=float(sum(d for _, d in self.dropouts)), log_messages=len(self.logs),
            parameters=len(self.parameters), problem=problem)


def _tf_stream(w: ChunkWriter, vehicle: SourceTopic):
    """``/tf``: the static world -> ned transform, then the pose at <= 50 Hz."""
    name, enc, data = fx.frame_transform_schema()
    sid = w.add_schema(name, enc, data)
    cid = w.add_channel(fx.TF_TOPIC, enc, sid, {"frames": f"{fx.WORLD} -> {fx.PARENT} -> {fx.BODY}"})
    t = vehicle.t_ns
    keep = _decimate(t, fx.TF_RATE_HZ)
    c = vehicle.columns
    pos = [c[k][keep] if k in c else None for k in ("x", "y", "z")]
    if pos[2] is None and "height" in c:
        pos[2] = -c["height"][keep]
    payloads = [fx.world_transform(int(t[0]))] + fx.frame_transforms(
        t[keep], c["phi"][keep], c["theta"][keep], c["psi"][keep], *pos)
    return cid, np.concatenate([[t[0]], t[keep]]).astype(np.int64), payloads


def _decimate(t_ns: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of samples at most ``rate_hz`` apart (the first sample of each period)."""
    bins = (t_ns - t_ns[0]) // int(1e9 / rate_hz)
    return np.flatnonzero(np.diff(bins, prepend=-1) > 0)


def _write_chunks(w: ChunkWriter, streams) -> int:
    """Merge ``(channel id, times, payloads)`` streams in time order into bounded chunks."""
    if not streams:
        return 0
    cids = np.concatenate([np.full(len(t), cid, dtype=np.int64) for cid, t, _ in streams])
    times = np.concatenate([np.asarray(t, dtype=np.int64) for _, t, _ in streams])
    order_in = np.concatenate([np.full(len(t), i, dtype=np.int64) for i, (_, t, _) in enumerate(streams)])
    payloads = [p for _, _, ps in streams for p in ps]
    perm = np.lexsort((order_in, times))
    seq = {cid: 0 for cid, _, _ in streams}
    start = 0
    n = len(perm)
    sizes = np.fromiter((len(payloads[i]) for i in perm.tolist()), dtype=np.int64, count=n)
    while start < n:
        t0 = times[perm[start]]
        end = int(np.searchsorted(times[perm], t0 + CHUNK_NS, side="left"))
        csum = np.cumsum(sizes[start:end])
        end = max(start + 1, start + int(np.searchsorted(csum, CHUNK_BYTES, side="right")))
        idx = perm[start:end].tolist()
        ch = cids[idx]
        seqs = []
        for c in ch.tolist():
            seqs.append(seq[c])
            seq[c] += 1
        recs, offs = pack_messages(ch, seqs, times[idx], [payloads[i] for i in idx])
        w.write_chunk(ch, times[idx], recs, offs)
        start = end
    return n
