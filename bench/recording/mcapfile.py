"""The bench record format, defined once: topics, schemas, message layout, and the chunk writer.

Usage: the recorder, the readers and the importers take every definition of the format from here:
``EVENTS_TOPIC``, ``METRICS_TOPIC``, ``signal_topics(block)``, ``signal_schema(...)``,
``dumps(message)``, the binary message head (``MSG_HEAD``, ``MSG_HEAD_DTYPE``), ``pack_messages``
and :class:`ChunkWriter` to write, :func:`index_chunk` to read a chunk's messages.

**Topics and messages** (documented in the README, "Recording"):

* Signal topics: ``/<block>/<group>`` for each entry of :attr:`Block.output_groups`, and
  ``/<block>`` for the outputs in no group.  Message: ``{"tick": int, "t_ns": int, <port>: number, ...}``
  with the ports in declaration order; each port's unit is in the schema's ``description`` and in
  the channel metadata ``units``.
* ``/bench/events``: ``{"tick", "t_ns", "kind", ...}``, one message per event (step, saturation
  on/off, fault, failsafe, run_aborted ...), extra fields free.
* ``/bench/metrics``: ``{"t_ns", "case", "verdict", "specs": [...], "metrics": {...}}`` as the case
  runner passes it, extra fields free.
* Raw topics written with :meth:`Recorder.write` (HIL CAN frames, serial bytes): schema inferred from
  the first message; ``bytes`` values are base64 strings (``contentEncoding: base64``, Foxglove's
  convention for binary data in JSON).

**Writing.**  The ``mcap`` library's :class:`mcap.writer.Writer` builds a ``Message`` object and
packs it with several ``struct`` calls for every message (about 6 µs each here), which alone would
spend the recorder's whole budget (≤ 6 µs per message all-in).  :class:`ChunkWriter` keeps
the library for every record it writes (header, schemas, channels, chunks, indexes, statistics,
footer come from :mod:`mcap.records`) and packs only the *message records inside a chunk* itself,
in one pass per chunk, with the message indexes built by numpy.

**Crash safety** (README, "Recording and log review"): schemas and channels are written in the data
section *outside* chunks as soon as they are registered, and every chunk is flushed to the OS when
it is written, so a process killed with SIGKILL leaves a file whose complete chunks can all be read
back (:mod:`bench.recording.scan`).  Nothing is ever rewritten in place.
"""

from __future__ import annotations

import base64
import errno
import functools
import io
import os
import struct
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np
import orjson
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from bench.errors import BenchError

MAGIC = b"\x89MCAP0\r\n"
#: opcode, record length: the head of every record (MCAP spec, "Records")
RECORD_HEAD = struct.Struct("<BQ")
#: opcode, record length, channel id, sequence, log time, publish time (MCAP spec, "Message")
MSG_HEAD = struct.Struct("<BQHIQQ")
MSG_HEAD_SIZE = MSG_HEAD.size  # 31 bytes
#: the same head as a numpy record, to pack the heads of many messages at once
MSG_HEAD_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("lt", "<u8"),
                           ("pt", "<u8")])
_MSG_FIELDS = struct.Struct("<HIQQ")  # the message head after opcode and length
COMPRESSIONS = ("zstd", "lz4", "none")

# -- topics, schemas and message encoding ------------------------------------------------------
EVENTS_TOPIC = "/bench/events"
#: the vehicle record of an imported flight: bench's signal names (phi, p, tau_x_cmd ...)
VEHICLE_TOPIC = "/vehicle"
METRICS_TOPIC = "/bench/metrics"
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

_TICK = {"type": "integer", "description": "master tick k (t = k*h)"}
_T_NS = {"type": "integer", "description": "simulation time t = k*h [ns]"}


def signal_topics(block) -> list[tuple[str, tuple[str, ...]]]:
    """``[(topic, (port, ...)), ...]`` for one block's outputs (groups first, then the rest)."""
    names = [p.name for p in block.outputs]
    grouped: set[str] = set()
    out = []
    for suffix, ports in (block.output_groups or {}).items():
        ports = tuple(p for p in ports if p in names)
        if ports:
            out.append((f"/{block.name}/{suffix}", ports))
            grouped.update(ports)
    rest = tuple(n for n in names if n not in grouped)
    if rest:
        out.append((f"/{block.name}", rest))
    return out


def signal_schema(topic: str, fields: list[tuple[str, str]]) -> dict:
    """JSON Schema of a signal topic; ``fields`` is ``[(port, unit), ...]``."""
    props = {"tick": _TICK, "t_ns": _T_NS}
    for name, unit in fields:
        props[name] = {"type": "number", "description": f"unit: {unit}"}
    return {"title": topic, "type": "object", "properties": props,
            "required": list(props), "additionalProperties": False}


EVENT_SCHEMA = {
    "title": EVENTS_TOPIC, "type": "object",
    "properties": {"tick": _TICK, "t_ns": _T_NS,
                   "kind": {"type": "string",
                            "description": "step, saturation_on, saturation_off, fault, failsafe, ..."}},
    "required": ["t_ns", "kind"], "additionalProperties": True,
}

METRICS_SCHEMA = {
    "title": METRICS_TOPIC, "type": "object",
    "properties": {
        "t_ns": _T_NS,
        "case": {"type": "string"},
        "verdict": {"type": "string", "description": "pass or fail"},
        "specs": {"type": "array", "items": {"type": "object", "properties": {
            "name": {"type": "string"}, "metric": {"type": "string"}, "value": {},
            "limit": {}, "verdict": {"type": "string"}}}},
        "metrics": {"type": "object"},
    },
    "required": ["t_ns"], "additionalProperties": True,
}


def _json_type(value) -> dict:
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, float):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, (bytes, bytearray, memoryview)):
        return {"type": "string", "contentEncoding": "base64"}
    if isinstance(value, (list, tuple)):
        return {"type": "array"}
    if isinstance(value, dict):
        return {"type": "object"}
    if hasattr(value, "dtype"):  # numpy scalar or array
        kind = value.dtype.kind
        if getattr(value, "ndim", 0):
            return {"type": "array"}
        if kind in "iu":
            return {"type": "integer"}
        return {"type": "boolean"} if kind == "b" else {"type": "number"}
    return {}


def inferred_schema(topic: str, sample: dict) -> dict:
    """A permissive schema for a raw topic from its first message ``sample``."""
    props = {k: _json_type(v) for k, v in sample.items()}
    return {"title": topic, "type": "object", "properties": props, "additionalProperties": True}


def _default(obj):
    if isinstance(obj, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(obj)).decode("ascii")
    if hasattr(obj, "__fspath__"):
        return str(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"cannot record a {type(obj).__name__} in a JSON message")


_OPTS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def dumps(obj) -> bytes:
    """JSON-encode one message (numpy values, bytes as base64, paths as strings)."""
    return orjson.dumps(obj, default=_default, option=_OPTS)


def dumps_schema(schema: dict) -> bytes:
    """Schema bytes (stable key order so files are reproducible)."""
    return orjson.dumps(schema)



# -- message records ---------------------------------------------------------------------------
_MSG_FIXED = MSG_HEAD_SIZE - RECORD_HEAD.size  # channel, sequence, two times: 22 bytes


def message_head(channel_id: int, sequence: int, log_time: int, payload_size: int) -> bytes:
    """The 31-byte head of one message record (publish time = log time) [ns]."""
    return MSG_HEAD.pack(Opcode.MESSAGE, _MSG_FIXED + payload_size, channel_id, sequence, log_time,
                         log_time)


def message_heads(channel_ids, sequences, log_times, payload_sizes) -> list[bytes]:
    """The heads of n message records at once, packed by numpy (one ``bytes`` each).

    Arguments are int arrays (or scalars, broadcast) of length n; times in ns, publish = log time.
    """
    h = np.empty(len(payload_sizes), dtype=MSG_HEAD_DTYPE)
    h["op"] = Opcode.MESSAGE
    h["len"] = np.asarray(payload_sizes) + _MSG_FIXED
    h["ch"] = channel_ids
    h["seq"] = sequences
    h["lt"] = log_times
    h["pt"] = log_times
    return h.view(f"V{MSG_HEAD_DTYPE.itemsize}").tolist()


def pack_messages(channel_ids, sequences, log_times, payloads) -> tuple[bytes, np.ndarray]:
    """Pack message records for one chunk.

    Parameters
    ----------
    channel_ids, sequences, log_times : sequence of int, length n
        Per message; ``log_times`` in ns.
    payloads : list of bytes, length n

    Returns
    -------
    records : bytes
        The concatenated MCAP message records.
    offsets : ndarray of int64, shape (n,)
        Offset of each record inside ``records`` (for the message indexes).
    """
    n = len(payloads)
    sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
    offsets = np.zeros(n, dtype=np.int64)
    if n > 1:
        np.cumsum(sizes[:-1] + MSG_HEAD_SIZE, out=offsets[1:])
    parts = [None] * (2 * n)
    parts[0::2] = message_heads(np.asarray(channel_ids, dtype=np.int64),
                                np.asarray(sequences, dtype=np.int64),
                                np.asarray(log_times, dtype=np.int64), sizes)
    parts[1::2] = payloads
    return b"".join(parts), offsets


class ChunkTable:
    """The message records of one decompressed chunk, located by :func:`index_chunk`.

    ``channel_ids``, ``sequences``, ``log_times`` (ns), ``starts`` (record offsets) and ``ends``
    (payload ends) are int64 arrays, one entry per message in file order; ``cut`` is where the last
    whole record ends (``len(data)`` unless the records run past the chunk); ``inner`` holds the
    Schema and Channel records some writers put inside chunks.
    """

    __slots__ = ("data", "channel_ids", "sequences", "log_times", "starts", "ends", "cut", "inner")

    def payload(self, i: int) -> memoryview:
        return memoryview(self.data)[int(self.starts[i]) + MSG_HEAD_SIZE:int(self.ends[i])]


def index_chunk(data: bytes) -> ChunkTable:
    """Locate every record of a chunk's decompressed ``data`` (see :class:`ChunkTable`).

    Decisions: message heads are read with ``struct`` here, not as the library's ``Message``
    objects (``mcap.stream_reader.breakup_chunk``), which cost several µs each: a 30 s log has
    ~300 000 messages (``benchmarks/recording.py`` prints both).  Schema and Channel records inside
    a chunk are rare and parsed by the library.
    """
    unpack_rec, unpack_msg = RECORD_HEAD.unpack_from, _MSG_FIELDS.unpack_from
    cids, seqs, lts, starts, ends, inner = [], [], [], [], [], []
    pos, end = 0, len(data)
    while pos + 9 <= end:
        op, length = unpack_rec(data, pos)
        nxt = pos + 9 + length
        if nxt > end or (op == Opcode.MESSAGE and length < _MSG_FIXED):
            break
        if op == Opcode.MESSAGE:
            cid, seq, lt, _ = unpack_msg(data, pos + 9)
            cids.append(cid)
            seqs.append(seq)
            lts.append(lt)
            starts.append(pos)
            ends.append(nxt)
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            reader = StreamReader(io.BytesIO(data[pos:nxt]), skip_magic=True, record_size_limit=None)
            try:
                rec = next(iter(reader.records))
            except Exception:  # a damaged inner record: the chunk ends here
                break
            if isinstance(rec, (Schema, Channel)):
                inner.append(rec)
        pos = nxt
    t = ChunkTable()
    t.data, t.cut, t.inner = data, pos, inner
    t.channel_ids = np.asarray(cids, dtype=np.int64)
    t.sequences = np.asarray(seqs, dtype=np.int64)
    t.log_times = np.asarray(lts, dtype=np.int64)
    t.starts = np.asarray(starts, dtype=np.int64)
    t.ends = np.asarray(ends, dtype=np.int64)
    return t


def _message_index(channel_id: int, log_times: np.ndarray, offsets: np.ndarray) -> bytes:
    """One MessageIndex record (opcode 0x07), packed with numpy instead of a loop."""
    pairs = np.empty((len(log_times), 2), dtype="<u8")
    pairs[:, 0] = log_times
    pairs[:, 1] = offsets
    body = pairs.tobytes()
    return struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body)) + body


class RecordingError(BenchError, OSError):
    """Writing a log failed (disk full, file size limit, I/O error): one line, exit 2.

    Raised by :class:`ChunkWriter` (so by the recorder) at the first failed write.  The message
    names the file, what the OS said, how much was written, and where the readable part is:
    ``partial_path`` (``<name>.partial.mcap``), finalised with its summary when that still fit
    (``finalised``), otherwise a truncated log that ``bench log recover`` reads.  The case runner
    catches it to leave no result file that looks like this run's.

    Attributes: ``path`` (the log as named), ``partial_path``, ``finalised`` (bool), ``errno``,
    ``chunks`` and ``messages`` (written before the failure).
    """

    def __init__(self, message: str, *, path: Path, partial_path: Path, finalised: bool,
                 errno: int | None, chunks: int, messages: int):
        super().__init__(message)
        self.path, self.partial_path, self.finalised = path, partial_path, finalised
        self.errno, self.chunks, self.messages = errno, chunks, messages

    def __str__(self) -> str:
        return self.args[0]


def partial_path(path: Path) -> Path:
    """``logs/run.mcap`` -> ``logs/run.partial.mcap``: the name of a log whose writing failed."""
    return path.with_name(f"{path.stem}.partial{path.suffix or '.mcap'}")


def _io(method):
    """Run a writer method; the first OSError becomes :meth:`ChunkWriter._fail`'s RecordingError."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        if self.failure is not None:
            raise self.failure
        try:
            out = method(self, *args, **kwargs)
        except OSError as exc:
            if isinstance(exc, RecordingError) or self._finalising:
                raise
            raise self._fail(exc) from None
        self._good_end = self._pos  # everything up to here is whole records on disk
        return out

    return guarded


class ChunkWriter:
    """Append-only MCAP writer whose unit of message writing is a chunk.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    compression : {"zstd", "lz4", "none"}
        Chunk compression.  zstd level 1 costs about as much as lz4 here and compresses the JSON
        payloads about 3x; both are read by Foxglove, PlotJuggler and the ``@mcap`` readers.

    Raises
    ------
    RecordingError
        From any method, at the first failed write (disk full, ``EFBIG``, ``EIO``).

    Decisions
    ---------
    The file is written unbuffered (each record group is one ``write`` to the OS), so a SIGKILL
    loses nothing already written and a failed write leaves no half-flushed buffer behind.  On a
    failed write the file is cut back to its last whole record, the summary and footer are written
    if they still fit (a few kB: usually they do on a full disk, since the cut frees the failed
    chunk's blocks; never under a file size limit), and the file is renamed to
    ``<name>.partial.mcap`` either way: a partial log must not pass for a whole run's.
    """

    def __init__(self, path: str | Path, *, compression: str = "zstd"):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: expected one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.path = Path(path)
        self.compression = "" if compression == "none" else compression
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor(level=1).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        else:
            self._compress = None
        self._fh = open(self.path, "wb", buffering=0)
        self._rb = RecordBuilder()
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self.counts: dict[int, int] = defaultdict(int)
        self.message_count = 0
        self.start_time: int | None = None
        self.end_time = 0
        self.closed = False
        #: the RecordingError of the first failed write (then every method raises it again)
        self.failure: RecordingError | None = None
        self._finalising = False
        self._started = False
        self._pos = 0  # bytes written
        self._good_end = 0  # end of the last whole record group

    # -- writing -------------------------------------------------------------------------------
    def _put(self, data) -> None:
        """Write all of ``data`` (a raw file may take part of it at the edge of a full disk)."""
        mv = memoryview(data)
        while len(mv):
            n = self._fh.write(mv)
            self._pos += n
            mv = mv[n:]

    def _emit(self, record) -> int:
        """Write one library record now; return its offset."""
        offset = self._pos
        record.write(self._rb)
        self._put(self._rb.end())
        return offset

    def _fail(self, exc: OSError) -> RecordingError:
        """Cut back to whole records, finalise if it fits, rename to ``.partial``; the error."""
        self._finalising = True
        finalised = False
        try:
            if self._started:
                try:
                    self._fh.truncate(self._good_end)
                    self._fh.seek(self._good_end)
                    self._pos = self._good_end
                    self._write_summary()
                    finalised = True
                except OSError:
                    try:
                        self._fh.truncate(self._good_end)
                    except OSError:
                        pass
        finally:
            try:
                self._fh.close()
            except OSError:
                pass
            self.closed = True
        target = partial_path(self.path)
        try:
            os.replace(self.path, target)
        except OSError:
            target = self.path
        what = exc.strerror or str(exc) or type(exc).__name__
        code = errno.errorcode.get(exc.errno, "") if exc.errno else ""
        state = ("finalised with its summary" if finalised
                 else f"no summary fitted: `bench log recover {target} -o FIXED.mcap` reads it")
        self.failure = RecordingError(
            f"{self.path}: recording stopped: {what}{f' ({code})' if code else ''} after "
            f"{self.chunk_count} chunks, {self.message_count} messages; the part written is "
            f"{target} ({state})",
            path=self.path, partial_path=target, finalised=finalised, errno=exc.errno,
            chunks=self.chunk_count, messages=self.message_count)
        return self.failure

    # -- records outside chunks ----------------------------------------------------------------
    @_io
    def start(self, *, profile: str = "", library: str = "") -> None:
        self._put(MAGIC)
        self._emit(Header(profile=profile, library=library))
        self._started = True

    @_io
    def add_schema(self, name: str, encoding: str, data: bytes, *, schema_id: int | None = None) -> int:
        sid = schema_id if schema_id is not None else len(self.schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._emit(schema)
        self.schemas[sid] = schema
        return sid

    @_io
    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str] | None = None, *, channel_id: int | None = None) -> int:
        cid = channel_id if channel_id is not None else len(self.channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._emit(channel)
        self.channels[cid] = channel
        return cid

    @_io
    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = Metadata(name=name, metadata=dict(data))
        offset = self._emit(rec)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._pos - offset, name=name))

    @_io
    def add_attachment(self, name: str, media_type: str, data: bytes, *, log_time: int = 0,
                       create_time: int = 0) -> None:
        rec = Attachment(create_time=create_time, log_time=log_time, name=name,
                         media_type=media_type, data=bytes(data))
        offset = self._emit(rec)
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=self._pos - offset, create_time=create_time,
            log_time=log_time, data_size=len(rec.data), name=name, media_type=media_type))

    # -- chunks --------------------------------------------------------------------------------
    @_io
    def write_chunk(self, channel_ids: np.ndarray, log_times: np.ndarray, records: bytes,
                    offsets: np.ndarray) -> None:
        """Write one chunk of packed message records (:func:`pack_messages`) and its indexes.

        ``channel_ids``, ``log_times`` and ``offsets`` describe each message (int arrays, length n).
        The chunk reaches the OS before this returns: a SIGKILL after it cannot lose it.
        """
        n = len(channel_ids)
        if n == 0:
            return
        channel_ids = np.asarray(channel_ids)
        log_times = np.asarray(log_times, dtype=np.int64)
        t0, t1 = int(log_times.min()), int(log_times.max())
        data = self._compress(records) if self._compress else records
        chunk = Chunk(compression=self.compression, data=data, message_start_time=t0,
                      message_end_time=t1, uncompressed_crc=zlib.crc32(records),
                      uncompressed_size=len(records))
        chunk_offset = self._emit(chunk)
        index_start = self._pos
        index_offsets, counts, parts = {}, {}, []
        pos = index_start
        # group the messages by channel (stable: each index stays in file order)
        by_cid = np.argsort(channel_ids, kind="stable")
        sorted_cids = channel_ids[by_cid]
        bounds = [0, *(np.flatnonzero(np.diff(sorted_cids)) + 1).tolist(), n]
        for a, b in zip(bounds[:-1], bounds[1:]):
            cid = int(sorted_cids[a])
            sel = by_cid[a:b]
            rec = _message_index(cid, log_times[sel], offsets[sel])
            index_offsets[cid] = pos
            counts[cid] = b - a
            pos += len(rec)
            parts.append(rec)
        self._put(b"".join(parts))
        # only a chunk written whole (indexes included) is counted in the summary
        for cid, k in counts.items():
            self.counts[cid] += k
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_offset,
            chunk_length=index_start - chunk_offset, message_index_offsets=index_offsets,
            message_index_length=pos - index_start, compression=self.compression,
            compressed_size=len(data), uncompressed_size=len(records)))
        self.message_count += n
        self.start_time = t0 if self.start_time is None else min(self.start_time, t0)
        self.end_time = max(self.end_time, t1)

    @property
    def chunk_count(self) -> int:
        return len(self._chunk_indexes)

    # -- end -----------------------------------------------------------------------------------
    def _write_summary(self) -> None:
        """DataEnd, the summary section, footer and magic (MCAP spec, "Summary")."""
        self._emit(DataEnd(data_section_crc=0))
        summary_start = self._pos
        rb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode, records):
            start = rb.count
            for r in records:
                r.write(rb)
            if rb.count > start:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                             group_length=rb.count - start))

        group(Opcode.SCHEMA, self.schemas.values())
        group(Opcode.CHANNEL, self.channels.values())
        stats = Statistics(
            message_count=self.message_count, schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self.start_time or 0, message_end_time=self.end_time,
            channel_message_counts=dict(self.counts))
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary = rb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._put(summary)
        self._emit(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                          summary_crc=crc))
        self._put(MAGIC)

    @_io
    def finish(self) -> None:
        """Write the summary section and footer and close the file."""
        if self.closed:
            return
        self._write_summary()
        self._fh.close()
        self.closed = True

    def abandon(self) -> None:
        """Close the file without a summary (it stays readable as a truncated log)."""
        if not self.closed:
            try:
                self._fh.close()
            except OSError:
                pass
            self.closed = True
