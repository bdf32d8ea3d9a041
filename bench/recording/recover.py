"""``bench log recover``: rewrite what is readable in a truncated or damaged log as a complete MCAP.

Usage: ``r = recover("logs/killed.mcap", "fixed.mcap"); print(r.line())``.

Every intact chunk, schema, channel, metadata record and attachment is kept (the scan skips a
damaged chunk and resynchronises after garbage: :mod:`bench.recording.scan`); what was lost is
reported as counts and time ranges.  The output has a fresh summary section (indexes, statistics),
so indexed readers (Foxglove, ``@mcap/core``) open it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bench.errors import DataError
from bench.recording.mcapfile import ChunkWriter, pack_messages
from bench.recording.scan import loss_line, loss_summary, scan


@dataclass
class RecoverResult:
    """What :func:`recover` kept and lost. ``end_s`` is the last recovered log time [s]."""

    source: str
    output: str
    was_complete: bool
    #: ``complete``, ``truncated`` or ``damaged`` (:attr:`bench.recording.scan.Scan.state`)
    state: str
    chunks: int
    messages: int
    end_s: float | None
    dropped_bytes: int
    reason: str
    #: counts and time ranges of what was lost (:func:`bench.recording.scan.loss_summary`)
    losses: dict = field(default_factory=dict)
    summary: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def recover(path: str | Path, output: str | Path) -> RecoverResult:
    """Rewrite the readable part of the log at ``path`` as a complete MCAP file ``output``.

    Raises
    ------
    DataError
        Unreadable input (not MCAP, no header) or ``output`` naming the input.
    """
    sc = scan(path)
    out = Path(output)
    if out.resolve() == sc.path.resolve():
        raise DataError(f"{out}: recover writes a new file; choose an output other than the input")
    w = ChunkWriter(out, compression="zstd")
    w.start(profile=getattr(sc.header, "profile", ""), library=getattr(sc.header, "library", ""))
    used = {c.schema_id for c in sc.channels.values()}
    for s in sc.schemas.values():
        if s.id in used:
            w.add_schema(s.name, s.encoding, s.data, schema_id=s.id)
    for c in sc.channels.values():
        # a channel whose schema was lost is kept schemaless (its JSON still decodes)
        sid = c.schema_id if c.schema_id in sc.schemas else 0
        w.add_channel(c.topic, c.message_encoding, sid, c.metadata, channel_id=c.id)
    for m in sc.metadata:
        w.add_metadata(m.name, m.metadata)
    for a in sc.attachments:
        w.add_attachment(a.name, a.media_type, a.data, log_time=a.log_time, create_time=a.create_time)
    n = 0
    end = None
    for t in sc.chunks:
        if not len(t.channel_ids):
            continue
        if len(t.starts) and t.ends[-1] == t.cut and np.all(t.starts[1:] == t.ends[:-1]) \
                and t.starts[0] == 0:
            records, offsets = t.data[:t.cut], t.starts  # the chunk as written: no repacking
        else:  # messages were dropped (orphans, non-message records): repack what is kept
            records, offsets = pack_messages(t.channel_ids.tolist(), t.sequences.tolist(),
                                             t.log_times.tolist(),
                                             [bytes(t.payload(i)) for i in range(len(t.starts))])
        w.write_chunk(t.channel_ids, t.log_times, records, offsets)
        n += len(t.channel_ids)
        hi = int(t.log_times.max())
        end = hi if end is None else max(end, hi)
    if sc.loose:
        loose = sorted(sc.loose, key=lambda m: m.log_time)
        recs, offs = pack_messages([m.channel_id for m in loose], [m.sequence for m in loose],
                                   [m.log_time for m in loose], [m.data for m in loose])
        w.write_chunk(np.asarray([m.channel_id for m in loose]),
                      np.asarray([m.log_time for m in loose], dtype=np.int64), recs, offs)
        n += len(loose)
        end = max(end or 0, loose[-1].log_time)
    w.finish()
    return RecoverResult(source=str(sc.path), output=str(out), was_complete=sc.complete, state=sc.state,
                         chunks=len(sc.chunks), messages=n, end_s=end / 1e9 if end is not None else None,
                         dropped_bytes=sc.size - sc.good_bytes, reason=sc.stop_reason,
                         losses=loss_summary(sc, n), summary=loss_line(sc, n))
