"""Read every readable record of an MCAP file, complete, truncated or damaged.

Usage: ``sc = scan("logs/run.mcap")``; then ``sc.chunks`` (the decompressed records of every intact
chunk), ``sc.schemas``, ``sc.channels``, ``sc.metadata``, ``sc.attachments``, ``sc.loose`` and
``sc.losses`` (what could not be read, with byte ranges, message counts and time ranges).

Records are framed here (opcode, length) and parsed by the ``mcap`` library's record classes
(:mod:`mcap.records`, ``Chunk.read`` ...), one record at a time; a chunk is decompressed and its
CRC checked by the library's :func:`~mcap.stream_reader.get_chunk_data_stream`.  Framing records
ourselves is what lets one bad record cost only itself: the library's reader stops at the first
record it cannot parse, and a flipped bit in chunk 2 of 9 then loses the 7 intact chunks after it,
the summary and the run's verdict.

Decisions
---------
* **A bad chunk is skipped, not the rest of the file.**  A chunk whose decompression or CRC fails,
  or whose sizes disagree, is reported as a loss; its time range comes from its header and its
  message count from the message index records that follow it (they are outside the chunk).
* **Resynchronisation** after bytes that do not frame as a record (a damaged length, garbage): the
  scan moves forward to the next offset where a record of a known opcode fits in the file, parses,
  and is followed by something that looks like a record header (or the end of the file).  Random
  bytes rarely pass all three; compressed chunk data practically never.
* **Schemas and channels** are taken from the data section and completed from the summary section's
  copies, so a damaged Channel record loses no messages when the summary is intact.
* The file is memory-mapped, so a multi-gigabyte log is not read into memory to be scanned.
"""

from __future__ import annotations

import io
import mmap
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import orjson
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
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
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import get_chunk_data_stream

from bench.errors import DataError
from bench.recording.mcapfile import MAGIC, RECORD_HEAD, ChunkTable, index_chunk

#: opcodes the MCAP specification defines (Header 0x01 .. DataEnd 0x0F)
_OPCODES = frozenset(range(0x01, 0x10))
#: a record length above this (1 TiB) is a damaged length field, not a record
_MAX_LENGTH = 1 << 40
#: a chunk that claims to decompress to more than this is refused before decompressing
MAX_CHUNK_BYTES = 1 << 31


@dataclass
class Loss:
    """A part of the file that could not be read.

    ``kind``: ``"chunk"`` (a chunk whose data fails its CRC, decompression or sizes), ``"bytes"``
    (bytes that frame as no record, skipped up to the next record), ``"tail"`` (the file ends inside
    a record: a writer killed mid-write), ``"records"`` (the end of a chunk without a CRC whose
    records run past it), ``"record"`` (a record that parses but is damaged: a JSON Schema that is not
JSON), ``"channel"`` (messages of a channel whose Channel record was lost).
    ``messages``/``topics``/``start_s``/``end_s`` are filled when the file says them
    (chunk header, message indexes); ``None`` means unknown, not zero.
    """

    kind: str
    offset: int
    bytes: int
    reason: str
    messages: int | None = None
    topics: dict[str, int] = field(default_factory=dict)
    start_s: float | None = None
    end_s: float | None = None
    #: channel id -> messages, from the message indexes (``topics`` once channels are known)
    by_channel: dict[int, int] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        del d["by_channel"]
        return d

    def add_index(self, index: MessageIndex) -> None:
        """Count a message index record of the lost region (messages and their time range)."""
        n = len(index.records)
        self.messages = (self.messages or 0) + n
        self.by_channel[index.channel_id] = self.by_channel.get(index.channel_id, 0) + n
        if n:
            t = [lt for lt, _ in index.records]
            lo, hi = min(t) / 1e9, max(t) / 1e9
            self.start_s = lo if self.start_s is None else min(self.start_s, lo)
            self.end_s = hi if self.end_s is None else max(self.end_s, hi)


@dataclass
class Scan:
    """What :func:`scan` read (see the module docstring)."""

    path: Path
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    #: every intact chunk: its decompressed records, located (:func:`index_chunk`)
    chunks: list[ChunkTable] = field(default_factory=list)
    loose: list[Message] = field(default_factory=list)  # Message records outside chunks
    statistics: Statistics | None = None
    losses: list[Loss] = field(default_factory=list)
    footer: bool = False
    #: bytes that were read as records (the rest is in ``losses``)
    good_bytes: int = 0

    @property
    def complete(self) -> bool:
        """The file has its footer and nothing in it was lost."""
        return self.footer and not self.losses

    @property
    def state(self) -> str:
        """``complete``, ``truncated`` (no footer: a killed writer) or ``damaged`` (losses inside)."""
        return "complete" if self.complete else "damaged" if self.footer else "truncated"

    @property
    def stop_reason(self) -> str:
        """One phrase: why the file is not complete ('' when it is)."""
        if self.complete:
            return ""
        parts = [loss.reason for loss in self.losses[:3]]
        if len(self.losses) > 3:
            parts.append(f"{len(self.losses) - 3} more losses")
        if not self.footer and not any(loss.kind == "tail" for loss in self.losses):
            parts.append("no footer")
        return "; ".join(parts)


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


_READERS = {Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
            Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read,
            Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.ATTACHMENT: Attachment.read,
            Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.STATISTICS: Statistics.read,
            Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read,
            Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.DATA_END: DataEnd.read}


class _ExactStream(ReadDataStream):
    """The library's data stream, but a read cut short by the record's end is an error."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def parse_record(buf, pos: int, length: int):
    """The library's record object for the record at ``pos`` and whether it fills ``length``.

    Returns ``(record, exact)``; ``(None, False)`` if it does not parse.  ``exact`` is False when
    the record's fields end before ``length`` (padding, or a damaged length field).
    """
    op = buf[pos]
    body = io.BytesIO(buf[pos + RECORD_HEAD.size:pos + RECORD_HEAD.size + length])
    stream = _ExactStream(body)
    try:
        rec = Message.read(stream, length) if op == Opcode.MESSAGE else _READERS[op](stream)
    except Exception:  # a damaged record can trip anything in a parser: it is simply unreadable
        return None, False
    return rec, body.tell() == length


def chunk_data(chunk: Chunk) -> bytes:
    """Decompressed, CRC-checked records of a chunk; :class:`ValueError` saying why not."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise ValueError(f"chunk claims {chunk.uncompressed_size} uncompressed bytes")
    try:
        stream, n = get_chunk_data_stream(chunk, validate_crc=True)
        data = stream.read(n)
    except Exception as exc:  # zstd/lz4 errors, CRC mismatch, unknown compression
        raise ValueError(f"chunk data unreadable ({exc})") from None
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompresses to {len(data)} bytes, its header says "
                         f"{chunk.uncompressed_size}")
    return data


class _Framer:
    """Record framing over the mapped file: where records start and whether they fit."""

    def __init__(self, buf, size: int):
        self.buf, self.size = buf, size
        self._arr = np.frombuffer(buf, dtype=np.uint8) if size else np.zeros(0, np.uint8)

    def release(self) -> None:
        """Drop the numpy view so the map can close."""
        self._arr = None

    def frame(self, pos: int) -> tuple[int, int] | None:
        """``(opcode, length)`` of a record that fits in the file at ``pos``, else ``None``."""
        if self.size - pos < RECORD_HEAD.size:
            return None
        op, length = RECORD_HEAD.unpack_from(self.buf, pos)
        if op not in _OPCODES or length > self.size - pos - RECORD_HEAD.size:
            return None
        return op, length

    def looks_like_head(self, pos: int) -> bool:
        """End of file, the trailing magic, or a record header (possibly cut by the end)."""
        if pos >= self.size or self.buf[pos:pos + len(MAGIC)] == MAGIC[:self.size - pos]:
            return True
        if self.buf[pos] not in _OPCODES:
            return False
        if self.size - pos < RECORD_HEAD.size:
            return True
        return RECORD_HEAD.unpack_from(self.buf, pos)[1] < _MAX_LENGTH

    def resync(self, start: int):
        """First ``(pos, opcode, length, record)`` at or after ``start`` that reads as a record."""
        block = 1 << 20
        for lo in range(start, self.size - RECORD_HEAD.size + 1, block):
            hi = min(lo + block, self.size - RECORD_HEAD.size + 1)
            a = self._arr
            # opcode known and the length's top three bytes zero (length < 2**40)
            cand = ((a[lo:hi] >= 0x01) & (a[lo:hi] <= 0x0F) & (a[lo + 6:hi + 6] == 0)
                    & (a[lo + 7:hi + 7] == 0) & (a[lo + 8:hi + 8] == 0))
            for q in (lo + np.flatnonzero(cand)).tolist():
                fr = self.frame(q)
                if fr is None:
                    continue
                rec, _ = parse_record(self.buf, q, fr[1])
                if rec is not None and self.looks_like_head(q + RECORD_HEAD.size + fr[1]):
                    return q, fr[0], fr[1], rec
        return None


def _ns_s(ns: int | None) -> float | None:
    return None if ns is None else ns / 1e9


def _schema_ok(schema: Schema) -> bool:
    """A ``jsonschema`` schema's data must be JSON (other encodings are taken as they are)."""
    if schema.encoding != "jsonschema" or not schema.data:
        return True
    try:
        orjson.loads(schema.data)
    except orjson.JSONDecodeError:
        return False
    return True


def _drop_orphans(sc: Scan) -> None:
    """Drop messages whose channel is unknown (its Channel record was lost), as one loss each."""
    known = np.fromiter(sc.channels, dtype=np.int64, count=len(sc.channels))
    lost: dict[int, list] = {}
    for t in sc.chunks:
        keep = np.isin(t.channel_ids, known)
        if keep.all():
            continue
        for cid in np.unique(t.channel_ids[~keep]).tolist():
            sel = t.log_times[t.channel_ids == cid]
            n, lo, hi = lost.get(cid, (0, sel.min(), sel.max()))
            lost[cid] = (n + len(sel), min(lo, sel.min()), max(hi, sel.max()))
        for name in ("channel_ids", "sequences", "log_times", "starts", "ends"):
            setattr(t, name, getattr(t, name)[keep])
    orphans = [m for m in sc.loose if m.channel_id not in sc.channels]
    for m in orphans:
        n, lo, hi = lost.get(m.channel_id, (0, m.log_time, m.log_time))
        lost[m.channel_id] = (n + 1, min(lo, m.log_time), max(hi, m.log_time))
    sc.loose = [m for m in sc.loose if m.channel_id in sc.channels]
    for cid, (n, lo, hi) in sorted(lost.items()):
        sc.losses.append(Loss("channel", 0, 0, f"{n} messages of channel {cid}, whose Channel "
                                              f"record was lost", messages=n,
                              by_channel={cid: n}, start_s=lo / 1e9, end_s=hi / 1e9))


def _read_records(sc: Scan, fr: "_Framer", summary_schemas: dict, summary_channels: dict) -> None:
    """The record loop of :func:`scan`: fills ``sc`` (summary copies of schemas/channels apart)."""
    buf = fr.buf
    pos = len(MAGIC)
    sc.good_bytes = pos
    in_summary = False
    indexed: Loss | None = None  # the loss whose message indexes follow (counts, times)
    while pos < sc.size:
        frame = fr.frame(pos)
        rec, exact = parse_record(buf, pos, frame[1]) if frame else (None, False)
        end = pos + RECORD_HEAD.size + frame[1] if frame else pos
        if rec is not None and not exact and not fr.looks_like_head(end):
            rec = None  # padded, and what follows is no record: the length field is wrong
        if rec is None:
            found = fr.resync(pos + 1)
            nxt = found[0] if found else sc.size
            if found is None and fr.looks_like_head(pos):
                loss = Loss("tail", pos, nxt - pos, f"file ends inside a record after byte {pos} "
                                                    f"(writer killed while writing?)")
            else:
                loss = Loss("bytes", pos, nxt - pos,
                            f"{nxt - pos} unreadable bytes at byte {pos}")
            sc.losses.append(loss)
            indexed = loss
            if found is None:
                break
            pos, (_, _, length, rec) = nxt, found
            end = pos + RECORD_HEAD.size + length
        if isinstance(rec, Chunk):
            try:
                data = chunk_data(rec)
            except ValueError as exc:
                loss = Loss("chunk", pos, end - pos, f"chunk at byte {pos} skipped: {exc}",
                            start_s=_ns_s(rec.message_start_time),
                            end_s=_ns_s(rec.message_end_time))
                sc.losses.append(loss)
                indexed = loss
            else:
                table = index_chunk(data)
                for r in table.inner:  # schemas/channels written inside the chunk
                    (sc.schemas if isinstance(r, Schema) else sc.channels)[r.id] = r
                sc.chunks.append(table)
                indexed = None
                if table.cut < len(data):  # only where the writer left the CRC out
                    sc.losses.append(Loss("records", pos, 0,
                                          f"chunk at byte {pos}: its last {len(data) - table.cut} "
                                          f"uncompressed bytes frame as no record"))
                sc.good_bytes += end - pos
        else:
            sc.good_bytes += end - pos
            if isinstance(rec, MessageIndex):
                if indexed is not None:  # the lost chunk's index: what it held
                    indexed.add_index(rec)
            else:
                indexed = None
                if isinstance(rec, Schema) and not _schema_ok(rec):
                    # framed and parsed, but its JSON Schema is not JSON: a damaged record (the
                    # summary's copy, when intact, stands in for it)
                    sc.good_bytes -= end - pos
                    sc.losses.append(Loss("record", pos, end - pos,
                                          f"schema record {rec.id} at byte {pos} is damaged"))
                elif isinstance(rec, Schema):
                    (summary_schemas if in_summary else sc.schemas)[rec.id] = rec
                elif isinstance(rec, Channel):
                    (summary_channels if in_summary else sc.channels)[rec.id] = rec
                elif isinstance(rec, Message):
                    sc.loose.append(rec)
                elif isinstance(rec, Metadata):
                    sc.metadata.append(rec)
                elif isinstance(rec, Attachment):
                    sc.attachments.append(rec)
                elif isinstance(rec, Header):
                    sc.header = sc.header or rec
                elif isinstance(rec, Statistics):
                    sc.statistics = rec
                elif isinstance(rec, DataEnd):
                    in_summary = True
                elif isinstance(rec, Footer):
                    sc.footer = True
                    sc.good_bytes += min(len(MAGIC), sc.size - end)
                    break
        pos = end

def scan(path: str | Path) -> Scan:
    """Read every readable record of the MCAP file at ``path`` (see the module docstring).

    Raises
    ------
    DataError
        Missing, empty or non-MCAP file, or no readable Header record (one line).
    """
    p = check_file(path)
    sc = Scan(p, p.stat().st_size)
    summary_schemas: dict[int, Schema] = {}
    summary_channels: dict[int, Channel] = {}
    with p.open("rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        fr = _Framer(buf, sc.size)
        try:
            _read_records(sc, fr, summary_schemas, summary_channels)
        finally:
            fr.release()  # the numpy view must go before the map closes
    for sid, s in summary_schemas.items():
        sc.schemas.setdefault(sid, s)
    for cid, c in summary_channels.items():
        sc.channels.setdefault(cid, c)
    _drop_orphans(sc)
    for loss in sc.losses:  # message indexes name channel ids: topics once channels are known
        loss.topics = {(sc.channels[c].topic if c in sc.channels else f"channel {c}"): n
                       for c, n in loss.by_channel.items()}
    if sc.header is None:
        raise DataError(f"{p}: MCAP magic present but no readable header ({sc.size} bytes)")
    return sc


def loss_summary(sc: Scan, kept_messages: int) -> dict:
    """What was lost, for ``--json``: the losses, their message total and the expected count.

    ``lost_messages`` counts the messages the file says were in the lost parts (message indexes,
    orphaned channels); ``unknown_losses`` is how many losses the file says nothing about (a cut
    tail, garbage without an index after it).  ``expected_messages`` is the Statistics record's
    count when the summary survived (then ``expected - kept`` is the exact loss).
    """
    known = [x.messages for x in sc.losses if x.messages is not None]
    return {
        "lost": [x.to_dict() for x in sc.losses],
        "lost_chunks": sum(x.kind == "chunk" for x in sc.losses),
        "lost_messages": sum(known),
        "unknown_losses": sum(x.messages is None and x.kind not in ("records", "record")
                              for x in sc.losses),
        "expected_messages": sc.statistics.message_count if sc.statistics else None,
        "kept_messages": kept_messages,
    }


def _span(lo: float | None, hi: float | None) -> str:
    if lo is None:
        return "time unknown"
    return f"t = {lo:.3f} s" if hi is None or hi == lo else f"t = {lo:.3f}..{hi:.3f} s"


def loss_line(sc: Scan, kept_messages: int) -> str:
    """One line: what was kept and what was lost (counts, time ranges), or '' when nothing was."""
    if not sc.losses:
        return ""
    s = loss_summary(sc, kept_messages)
    exp = s["expected_messages"]
    head = f"kept {kept_messages}" + (f" of {exp}" if exp is not None else "") + " messages"
    parts = []
    for x in sc.losses:
        if x.kind == "chunk":
            what = f"chunk at byte {x.offset} ({x.messages if x.messages is not None else '?'} messages, " \
                   f"{_span(x.start_s, x.end_s)})"
        elif x.kind == "tail":
            what = f"last {x.bytes} bytes (file cut inside a record)"
        elif x.kind == "channel":
            what = f"{x.messages} messages of a lost channel ({_span(x.start_s, x.end_s)})"
        elif x.kind == "records":
            what = f"the end of the chunk at byte {x.offset}"
        elif x.kind == "record":
            what = x.reason
        else:
            what = f"{x.bytes} unreadable bytes at byte {x.offset}" + (
                f" ({x.messages} indexed messages, {_span(x.start_s, x.end_s)})" if x.messages else "")
        parts.append(what)
    if len(parts) > 4:
        parts = parts[:4] + [f"{len(parts) - 4} more"]
    return f"{head}; lost " + ", ".join(parts)
