"""Read bench MCAP logs: signals, metadata, events, metrics; detect truncation; recover.

The file is read front to back with the ``mcap`` library's :class:`~mcap.stream_reader.StreamReader`
(chunks kept whole), so the same code reads a complete log and one whose writer was killed: a
truncated file simply ends early, and everything up to the last complete chunk is used.  Message
records inside a chunk are walked with ``struct.unpack_from`` (the library's per-record objects
cost several µs each, and a 30 s roll_lqg log has ~100 000 messages).

Every unreadable input is one :class:`~bench.errors.DataError` line: missing, zero-byte,
not-MCAP (random bytes), wrong magic/version, truncated (when complete data is required).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import orjson

from bench.errors import DataError
from bench.recording.mcapfile import MAGIC, ChunkWriter
from bench.recording.schemas import EVENTS_TOPIC, METRICS_TOPIC

_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_REC = struct.Struct("<BQ")


@dataclass
class TopicInfo:
    """One channel of a log. Times in s, rate in Hz (from the message count)."""

    topic: str
    schema: str
    count: int
    first_s: float | None
    last_s: float | None
    rate_hz: float | None
    fields: list[str]
    units: dict[str, str]
    block: str = ""


@dataclass
class LogInfo:
    """What ``bench log info`` prints (``--json``: this dataclass as JSON)."""

    path: str
    size_bytes: int
    complete: bool
    library: str
    chunks: int
    messages: int
    start_s: float | None
    end_s: float | None
    duration_s: float
    topics: list[TopicInfo]
    metadata: dict[str, dict]
    attachments: list[dict]
    events: list[dict]
    metrics: dict | None
    #: for a truncated file: why reading stopped and how much was kept
    truncation: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class _Scan:
    path: Path
    size: int
    header: object = None
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    metadata: list = field(default_factory=list)
    attachments: list = field(default_factory=list)
    chunks: list = field(default_factory=list)  # decompressed chunk record bytes
    loose: list = field(default_factory=list)  # Message records outside chunks
    complete: bool = False
    good_bytes: int = 0
    stop_reason: str = ""


def check_file(path: str | Path) -> Path:
    """Raise a one-line :class:`DataError` unless ``path`` starts like an MCAP file."""
    p = Path(path)
    if not p.exists():
        raise DataError(f"{p}: file not found")
    if p.is_dir():
        raise DataError(f"{p}: is a directory, expected an MCAP log file")
    size = p.stat().st_size
    if size == 0:
        raise DataError(f"{p}: empty file (0 bytes), expected an MCAP log")
    with p.open("rb") as fh:
        head = fh.read(len(MAGIC))
    if head != MAGIC:
        if head[:5] == MAGIC[:5]:
            raise DataError(f"{p}: MCAP magic with unsupported version {head[5:6]!r} or damaged "
                            f"bytes ({head.hex(' ')}), expected {MAGIC.hex(' ')} (MCAP version 0)")
        raise DataError(f"{p}: not an MCAP file: it starts with {head.hex(' ')}, expected the MCAP "
                        f"magic {MAGIC.hex(' ')}")
    return p


def _decompress(chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return chunk.data
    raise DataError(f"unsupported chunk compression {chunk.compression!r}")


def _scan(path: str | Path) -> _Scan:
    from mcap.exceptions import McapError
    from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    p = check_file(path)
    sc = _Scan(p, p.stat().st_size)
    with p.open("rb") as fh:
        reader = StreamReader(fh, emit_chunks=True, record_size_limit=sc.size)
        stream = reader._stream  # byte count of what was parsed, for the truncation report
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    data = _decompress(rec)
                    if rec.uncompressed_crc and zlib.crc32(data) != rec.uncompressed_crc:
                        sc.stop_reason = f"chunk at byte {stream.count} fails its CRC check"
                        break
                    sc.chunks.append(data)
                elif isinstance(rec, Message):
                    sc.loose.append(rec)
                elif isinstance(rec, Schema):
                    sc.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    sc.channels[rec.id] = rec
                elif isinstance(rec, Metadata):
                    sc.metadata.append(rec)
                elif isinstance(rec, Attachment):
                    sc.attachments.append(rec)
                elif isinstance(rec, Header):
                    sc.header = rec
                elif isinstance(rec, DataEnd):
                    sc.good_bytes = stream.count
                if isinstance(rec, Footer):
                    sc.complete = True
                    sc.good_bytes = sc.size
                elif not isinstance(rec, DataEnd):
                    sc.good_bytes = stream.count
            else:
                if not sc.complete:
                    sc.stop_reason = "no footer"
        except (McapError, struct.error, EOFError, ValueError, MemoryError, OSError) as exc:
            # a killed writer leaves a partial last record: everything before it is kept
            if not sc.complete:
                ended = type(exc).__name__ in ("EndOfFile", "RecordLengthLimitExceeded") \
                    or isinstance(exc, (EOFError, struct.error))
                sc.stop_reason = (f"file ends inside a record after byte {sc.good_bytes} (writer "
                                  f"killed while writing?)" if ended
                                  else f"unreadable record after byte {sc.good_bytes}: {exc}")
            else:
                sc.stop_reason = ""
        except Exception as exc:  # a damaged record can trip anything in a parser
            if not sc.complete:
                sc.stop_reason = f"unreadable record after byte {sc.good_bytes}: {type(exc).__name__}"
    if sc.header is None:
        raise DataError(f"{p}: MCAP magic present but no readable header ({sc.size} bytes)")
    return sc


def _walk(data: bytes, wanted: set[int] | None):
    """Yield ``(channel_id, sequence, log_time, payload)`` for the messages in one chunk."""
    unpack_rec, unpack_msg = _REC.unpack_from, _MSG.unpack_from
    pos, end = 0, len(data)
    mv = memoryview(data)
    while pos + 9 <= end:
        op, length = unpack_rec(data, pos)
        if op == 0x05:
            cid, seq, lt, _ = unpack_msg(data, pos + 9)
            if wanted is None or cid in wanted:
                yield cid, seq, lt, mv[pos + 31:pos + 9 + length]
        pos += 9 + length


def _decode_meta(value: str):
    if value[:1] in ("{", "[") or value in ("null", "true", "false"):
        try:
            return orjson.loads(value)
        except orjson.JSONDecodeError:
            return value
    return value


class Log:
    """A bench MCAP log opened for reading (complete or truncated).

    Parameters
    ----------
    path : str or Path

    Raises
    ------
    DataError
        Missing, empty or non-MCAP file (one line).
    """

    def __init__(self, path: str | Path):
        self._scan = _scan(path)
        self.path = self._scan.path
        self.complete = self._scan.complete
        #: topic -> mcap Channel record
        self.channels = {c.topic: c for c in self._scan.channels.values()}
        self._by_id = self._scan.channels
        self._cache: dict[str, tuple[np.ndarray, list[dict]]] = {}

    # -- raw access ----------------------------------------------------------------------------
    def iter_raw(self, topics=None):
        """Yield ``(topic, sequence, log_time_ns, payload bytes)`` in file order."""
        wanted = None
        if topics is not None:
            wanted = {self.channels[t].id for t in topics if t in self.channels}
        by_id = self._by_id
        for data in self._scan.chunks:
            for cid, seq, lt, payload in _walk(data, wanted):
                ch = by_id.get(cid)
                if ch is not None:
                    yield ch.topic, seq, lt, payload
        for m in self._scan.loose:
            ch = by_id.get(m.channel_id)
            if ch is not None and (wanted is None or m.channel_id in wanted):
                yield ch.topic, m.sequence, m.log_time, memoryview(m.data)

    def require_complete(self) -> None:
        if not self.complete:
            raise DataError(f"{self.path}: truncated MCAP log ({self._scan.stop_reason}); run "
                            f"`bench log recover {self.path} -o FIXED.mcap` and read FIXED.mcap")

    def schema_of(self, topic: str) -> dict:
        ch = self.channels[topic]
        s = self._scan.schemas.get(ch.schema_id)
        if s is None or not s.data:
            return {}
        try:
            return orjson.loads(s.data)
        except orjson.JSONDecodeError:
            return {}

    def schema_record(self, topic: str):
        return self._scan.schemas.get(self.channels[topic].schema_id)

    def fields_of(self, topic: str) -> list[str]:
        """Field names of a topic, from its schema (first message when the schema says none)."""
        props = list(self.schema_of(topic).get("properties", {}))
        if props:
            return props
        _, msgs = self.messages(topic)
        return list(msgs[0]) if msgs else []

    def units_of(self, topic: str) -> dict[str, str]:
        ch = self.channels[topic]
        try:
            return orjson.loads(ch.metadata.get("units", "{}"))
        except orjson.JSONDecodeError:
            return {}

    # -- decoded access ------------------------------------------------------------------------
    def topic(self, name: str) -> str:
        """Validate a topic name (one-line error with the nearest topic)."""
        if name not in self.channels:
            from bench.cosim.system import nearest

            raise DataError(f"{self.path}: no topic {name!r}{nearest(name, self.channels)}; "
                            f"topics: {', '.join(sorted(self.channels))}")
        return name

    def messages(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        """Log times [ns] (sorted) and decoded messages of ``topic``."""
        self.topic(topic)
        if topic not in self._cache:
            lts, msgs = [], []
            loads = orjson.loads
            for _, _, lt, payload in self.iter_raw([topic]):
                lts.append(lt)
                try:
                    msgs.append(loads(payload))
                except orjson.JSONDecodeError:
                    raise DataError(f"{self.path}: topic {topic}: a message at log time {lt} ns "
                                    f"is not JSON") from None
            t = np.asarray(lts, dtype=np.int64)
            order = np.argsort(t, kind="stable")
            if len(order) and np.any(order != np.arange(len(order))):
                t = t[order]
                msgs = [msgs[i] for i in order]
            self._cache[topic] = (t, msgs)
        return self._cache[topic]

    def series(self, address: str) -> tuple[np.ndarray, np.ndarray]:
        """``(t_s, values)`` of ``"TOPIC:FIELD"``; time from the message's ``t_ns`` (else log time)."""
        topic, sep, fld = address.rpartition(":")
        if not sep or not topic.startswith("/") or not fld:
            raise DataError(f"signal {address!r}: expected TOPIC:FIELD, e.g. /plant/attitude:phi")
        self.topic(topic)
        lt, msgs = self.messages(topic)
        if msgs and fld not in msgs[0]:
            from bench.cosim.system import nearest

            raise DataError(f"{self.path}: topic {topic} has no field {fld!r}{nearest(fld, msgs[0])}; "
                            f"fields: {', '.join(msgs[0])}")
        try:
            values = np.array([m[fld] for m in msgs], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise DataError(f"{self.path}: {address}: expected a number in every message") from None
        if msgs and "t_ns" in msgs[0]:
            t = np.array([m["t_ns"] for m in msgs], dtype=np.int64) / 1e9
        else:
            t = lt / 1e9
        return t, values

    # -- metadata, events, metrics -------------------------------------------------------------
    @property
    def metadata(self) -> dict[str, dict]:
        """Metadata records by name; JSON-looking values decoded."""
        return {m.name: {k: _decode_meta(v) for k, v in m.metadata.items()} for m in self._scan.metadata}

    @property
    def attachments(self) -> dict[str, bytes]:
        return {a.name: a.data for a in self._scan.attachments}

    def events(self) -> list[dict]:
        if EVENTS_TOPIC not in self.channels:
            return []
        return list(self.messages(EVENTS_TOPIC)[1])

    def metrics(self) -> dict | None:
        """The last ``/bench/metrics`` message (the run's verdict), or ``None``."""
        if METRICS_TOPIC not in self.channels:
            return None
        msgs = self.messages(METRICS_TOPIC)[1]
        return msgs[-1] if msgs else None

    def info(self) -> LogInfo:
        """Topics (counts, rates, times), metadata, attachments, events, verdicts, truncation."""
        counts: dict[str, int] = {t: 0 for t in self.channels}
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        n_msg = 0
        for topic, _, lt, _ in self.iter_raw():
            n_msg += 1
            counts[topic] += 1
            if topic not in first or lt < first[topic]:
                first[topic] = lt
            if topic not in last or lt > last[topic]:
                last[topic] = lt
        topics = []
        for name in sorted(self.channels):
            ch = self.channels[name]
            sch = self.schema_record(name)
            f, l_ = first.get(name), last.get(name)
            rate = None
            if name.startswith("/bench/"):
                pass  # events and results are not periodic: a rate would mislead
            elif counts[name] > 1 and l_ > f:
                rate = (counts[name] - 1) / ((l_ - f) / 1e9)
            elif "rate_hz" in ch.metadata:
                rate = float(ch.metadata["rate_hz"])
            topics.append(TopicInfo(
                topic=name, schema=sch.name if sch else "", count=counts[name],
                first_s=f / 1e9 if f is not None else None, last_s=l_ / 1e9 if l_ is not None else None,
                rate_hz=rate, fields=[x for x in self.schema_of(name).get("properties", {})],
                units=self.units_of(name), block=ch.metadata.get("block", "")))
        starts = [v for v in first.values()]
        ends = [v for v in last.values()]
        start = min(starts) / 1e9 if starts else None
        end = max(ends) / 1e9 if ends else None
        truncation = None
        if not self.complete:
            truncation = {"reason": self._scan.stop_reason, "recovered_chunks": len(self._scan.chunks),
                          "recovered_messages": n_msg, "recovered_until_s": end,
                          "readable_bytes": self._scan.good_bytes,
                          "unreadable_bytes": self._scan.size - self._scan.good_bytes}
        return LogInfo(
            path=str(self.path), size_bytes=self._scan.size, complete=self.complete,
            library=getattr(self._scan.header, "library", ""), chunks=len(self._scan.chunks),
            messages=n_msg, start_s=start, end_s=end,
            duration_s=(end - start) if start is not None else 0.0, topics=topics,
            metadata=self.metadata,
            attachments=[{"name": a.name, "media_type": a.media_type, "size_bytes": len(a.data)}
                         for a in self._scan.attachments],
            events=self.events(), metrics=self.metrics(), truncation=truncation)


def read_fields(path: str | Path, names: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read signals ``"TOPIC:FIELD"`` from a bench MCAP log.

    Returns
    -------
    dict of str -> (t_s, values)
        Per name: time [s] (the messages' ``t_ns``) and values, both float arrays of shape (n,).

    Raises
    ------
    DataError
        Unreadable or truncated file, unknown topic/field (with the nearest name).
    """
    log = Log(path)
    log.require_complete()
    return {n: log.series(n) for n in names}


@dataclass
class RecoverResult:
    """What :func:`recover` kept. ``end_s`` is the last recovered log time [s]."""

    source: str
    output: str
    was_complete: bool
    chunks: int
    messages: int
    end_s: float | None
    dropped_bytes: int
    reason: str


def recover(path: str | Path, output: str | Path) -> RecoverResult:
    """Rewrite the readable part of a (truncated) log as a complete MCAP file.

    Every complete chunk, schema, channel, metadata record and attachment is kept; the partial
    record at the end (the chunk being written when the process died) is dropped.
    """
    import numpy as np

    sc = _scan(path)
    out = Path(output)
    if out.resolve() == sc.path.resolve():
        raise DataError(f"{out}: recover writes a new file; choose an output other than the input")
    w = ChunkWriter(out, compression="zstd")
    w.start(profile=getattr(sc.header, "profile", ""), library=getattr(sc.header, "library", ""))
    for s in sc.schemas.values():
        w.add_schema(s.name, s.encoding, s.data, schema_id=s.id)
    for c in sc.channels.values():
        w.add_channel(c.topic, c.message_encoding, c.schema_id, c.metadata, channel_id=c.id)
    for m in sc.metadata:
        w.add_metadata(m.name, m.metadata)
    for a in sc.attachments:
        w.add_attachment(a.name, a.media_type, a.data, log_time=a.log_time, create_time=a.create_time)
    n = 0
    end = None
    for data in sc.chunks:
        cids, lts, offs = [], [], []
        pos = 0
        while pos + 9 <= len(data):
            op, length = _REC.unpack_from(data, pos)
            if op == 0x05:
                cid, _, lt, _ = _MSG.unpack_from(data, pos + 9)
                cids.append(cid)
                lts.append(lt)
                offs.append(pos)
            pos += 9 + length
        if cids:
            w.write_chunk(np.asarray(cids), np.asarray(lts, dtype=np.int64), data,
                          np.asarray(offs, dtype=np.int64))
            n += len(cids)
            end = max(lts) if end is None else max(end, max(lts))
    if sc.loose:
        from bench.recording.mcapfile import pack_messages

        loose = sorted(sc.loose, key=lambda m: m.log_time)
        recs, offs = pack_messages([m.channel_id for m in loose], [m.sequence for m in loose],
                                   [m.log_time for m in loose], [m.data for m in loose])
        w.write_chunk(np.asarray([m.channel_id for m in loose]),
                      np.asarray([m.log_time for m in loose], dtype=np.int64), recs, offs)
        n += len(loose)
    w.finish()
    return RecoverResult(source=str(sc.path), output=str(out), was_complete=sc.complete,
                         chunks=len(sc.chunks), messages=n, end_s=end / 1e9 if end is not None else None,
                         dropped_bytes=sc.size - sc.good_bytes, reason=sc.stop_reason)
