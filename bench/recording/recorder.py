"""The MCAP recorder: an :class:`~bench.cosim.master.Observer` that logs every block output.

Cost model (a budget of ≤ 6 µs per message all-in, ours).  The stepping loop only copies the master's
signal buffer ``Y`` into a preallocated row of a chunk buffer (one numpy assignment per tick,
whatever the number of topics).  When the buffer holds one chunk (``chunk_s`` of simulated time or
about ``chunk_bytes`` of messages, whichever comes first), the chunk is encoded in one batch:

* per topic, the ticks it updates on are selected with one vectorised mask, each field column is
  turned into JSON number tokens by one ``orjson.dumps`` call, and the messages are filled into a
  preformatted ``bytes`` template (``b'{"tick":%b,"t_ns":%b,"phi":%b}'``): no dict is built per
  message, and numbers are written in shortest round-trip form (so the payloads of the same run are
  byte-identical, and a CSV export round-trips exactly);
* the message records are packed and written as one MCAP chunk by
  :class:`bench.recording.mcapfile.ChunkWriter`, compressed with zstd (level 1) and flushed to the
  OS, so a killed run loses at most the chunk in memory.

Message ``log_time`` is the simulation time ``t = k*h`` in ns (``wall_clock=True``, for HIL: the
wall clock when the tick's outputs were seen; ``t_ns`` in the message stays the tick time).
"""

from __future__ import annotations

import operator
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import orjson

from bench.cosim.master import Observer
from bench.errors import ConfigError, DataError, nearest
from bench.recording import foxglove as fx
from bench.recording import mcapfile as fmt
from bench.recording.mcapfile import MSG_HEAD_SIZE, ChunkWriter, message_head, message_heads
from bench.workspace import git_revision

PROFILE = ""  # JSON messages with jsonschema schemas need no MCAP profile
_NUM = orjson.OPT_SERIALIZE_NUMPY

_MEDIA_TYPES = {".yaml": "application/yaml", ".yml": "application/yaml", ".json": "application/json",
                ".xml": "application/xml", ".csv": "text/csv", ".txt": "text/plain",
                ".md": "text/markdown", ".png": "image/png", ".html": "text/html"}


class _SignalChannel:
    """One signal topic: which columns of ``Y``, how often, and its message template."""

    __slots__ = ("topic", "cid", "cols", "every", "template", "record_template", "fixed_len", "fields",
                 "seq", "order")

    def __init__(self, topic, cid, cols, every, fields, order):
        self.topic, self.cid, self.every, self.fields, self.order = topic, cid, every, fields, order
        self.cols = np.asarray(cols, dtype=np.intp)
        parts = [b'{"tick":%b,"t_ns":%b']
        for f in fields:
            parts.append(b"," + orjson.dumps(f).replace(b"%", b"%%") + b":%b")
        self.template = b"".join(parts) + b"}"
        self.record_template = b"%b" + self.template  # header, then the JSON payload
        # payload bytes that do not come from tokens (each %b placeholder is filled by one)
        self.fixed_len = len(self.template % ((b"",) * (len(fields) + 2)))
        self.seq = 0


class _ChunkParts:
    """Records of one chunk being assembled, with their channel, log time, sort order and size."""

    def __init__(self):
        self.records: list[bytes] = []
        self.sizes, self.cids, self.times, self.orders = [], [], [], []

    def add(self, records, sizes, cid, times, order) -> None:
        self.records += records
        self.sizes.append(np.asarray(sizes, dtype=np.int64))
        self.cids.append(np.full(len(records), cid, dtype=np.int64))
        self.times.append(np.asarray(times, dtype=np.int64))
        self.orders.append(np.full(len(records), order, dtype=np.int64))

    def arrays(self):
        return (np.concatenate(self.cids), np.concatenate(self.times), np.concatenate(self.orders),
                np.concatenate(self.sizes))


def _tokens(values: np.ndarray) -> tuple[list[bytes], np.ndarray]:
    """JSON number tokens of an array and their lengths, from one ``orjson`` call.

    ``values`` is 1-D (one column) or 2-D (fields x messages: the tokens come field after field).
    The lengths come from the comma positions in the encoded text, so no per-token ``len``.
    """
    raw = orjson.dumps(np.ascontiguousarray(values), option=_NUM)
    raw = raw[2:-2].replace(b"],[", b",") if values.ndim == 2 else raw[1:-1]
    commas = np.flatnonzero(np.frombuffer(raw, dtype=np.uint8) == 0x2C)
    bounds = np.empty(commas.size + 2, dtype=np.int64)
    bounds[0], bounds[-1] = -1, len(raw)
    bounds[1:-1] = commas
    return raw.split(b","), np.diff(bounds) - 1


def _resolved_units(master) -> dict[tuple[str, str], str]:
    """``(block, port) -> unit`` with each ``*`` ("as its input", e.g. a noise or delay block)
    replaced by the unit of what drives the block's first input, followed upstream."""
    blocks = {b.name: b for b in master.order}
    drives = {(c.dst_block, c.dst_port): (c.src_block, c.src_port) for c in master.system.connections}

    def unit(block: str, port: str, depth: int = 0) -> str:
        b = blocks[block]
        u = next((p.unit for p in b.outputs if p.name == port), "")
        if u != "*" or depth > len(blocks) or not b.inputs:
            return u
        src = drives.get((block, b.inputs[0].name))
        return unit(*src, depth + 1) if src else u

    return {(b.name, p.name): unit(b.name, p.name) for b in master.order for p in b.outputs}


@lru_cache(maxsize=None)  # each reads the installed metadata (~1.5 ms): once per process
def _version(distribution: str) -> str:
    from importlib.metadata import version

    return version(distribution)


def _metadata_strings(data: dict) -> dict[str, str]:
    """MCAP metadata is str -> str: strings stay as they are, anything else is JSON."""
    return {str(k): v if isinstance(v, str) else fmt.dumps(v).decode() for k, v in data.items()}


class Recorder(Observer):
    """Record a run (and anything else: events, metrics, raw frames) to one MCAP file.

    Parameters
    ----------
    path : str or Path
        Output ``.mcap`` file (overwritten; its folder is created).
    metadata : dict, optional
        Written as the ``bench`` metadata record (case, seed, FMU GUID, parameters ...; non-string
        values JSON-encoded), with ``bench_version`` and ``git_revision`` added.
    attachments : dict of str -> bytes | str | Path, optional
        Attachment name -> content.  A :class:`~pathlib.Path` (or a one-line ``str`` naming an
        existing file) is read from disk; other ``str`` values are the text itself.
    decimation : dict of str -> int, optional
        Signal topic -> keep every n-th update (1 = all, the default).
    chunk_s : float
        Chunk length in simulated time [s] (crash safety: a SIGKILL loses at most this much).
    chunk_bytes : int
        Approximate upper bound of a chunk's uncompressed size [bytes].
    compression : {"zstd", "lz4", "none"}
    wall_clock : bool
        Use the wall clock (ns since the epoch) as log time (HIL, real-time runs): signals get the
        time their tick was seen; events and raw frames, whose ``t_s``/``t_ns`` count from the
        recorder's creation, get ``wall0_ns + t_ns``.  ``t_ns`` in the message stays as given.

    Raises
    ------
    RecordingError
        (:mod:`bench.recording.mcapfile`) at the first failed write: disk full, file size limit,
        I/O error.  The part written is kept as ``<name>.partial.mcap``; later calls are no-ops
        (``finish``, ``close``) or raise the same error (``event``, ``metrics``, ``write``).

    Examples
    --------
    >>> with Recorder("logs/run.mcap", metadata={"case": "roll_lqg", "seed": 1}) as rec:  # doctest: +SKIP
    ...     result = master.run(10.0, observers=[rec])
    ...     rec.event(1.0, "step", signal="/plant/attitude:phi", r0=0.0, r1=0.1)
    ...     rec.metrics({"case": "roll_lqg", "verdict": "pass", "specs": []})
    """

    def __init__(self, path: str | Path, *, metadata: dict | None = None,
                 attachments: dict[str, bytes | str | Path] | None = None,
                 decimation: dict[str, int] | None = None, chunk_s: float = 1.0,
                 chunk_bytes: int = 4 * 1024 * 1024, compression: str = "zstd",
                 wall_clock: bool = False):
        if chunk_s <= 0:
            raise ConfigError(f"recorder chunk_s: expected > 0 s, got {chunk_s!r}")
        if chunk_bytes < 1024:
            raise ConfigError(f"recorder chunk_bytes: expected >= 1024, got {chunk_bytes!r}")
        for topic, n in (decimation or {}).items():
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:
                raise ConfigError(f"recorder decimation[{topic!r}]: expected an integer >= 1, got {n!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.decimation = dict(decimation or {})
        self.chunk_s = float(chunk_s)
        self.chunk_bytes = int(chunk_bytes)
        self.wall_clock = bool(wall_clock)
        try:
            self._w = ChunkWriter(self.path, compression=compression)
        except ValueError as exc:
            raise ConfigError(f"recorder: {exc}") from None
        except OSError as exc:
            raise DataError(f"{self.path}: cannot write: {exc.strerror}") from None
        try:
            self._begin(metadata, attachments)
        except BaseException:
            self._w.abandon()  # a bad attachment must not leave an open file behind
            raise
        self._raw: dict[str, tuple[int, int]] = {}  # topic -> (channel id, sort order)
        self._seq: dict[int, int] = {}
        self._signals: list[_SignalChannel] = []
        self._pending: list[tuple[int, int, int, bytes]] = []  # (log_time, order, cid, payload)
        self._pending_bytes = 0
        self._master = None
        self._h = None
        self._step_ns = None
        self._n = 0
        self._cap = 0
        self._last_t_ns = 0
        #: wall clock [ns since the epoch] when the recorder was created (``wall_clock`` log times)
        self.wall0_ns = time.time_ns()
        self._events_cid = self._fixed_channel(fmt.EVENTS_TOPIC, "bench.event", fmt.EVENT_SCHEMA)
        self._metrics_cid = self._fixed_channel(fmt.METRICS_TOPIC, "bench.metrics", fmt.METRICS_SCHEMA)
        self._log_cid = self._foxglove_channel(fx.LOG_TOPIC, fx.log_schema())
        self._tf = None  # (channel id, columns of phi, theta, psi, x, y, z) once start() finds a pose
        self._running = False

    # -- setup ---------------------------------------------------------------------------------
    def _begin(self, metadata, attachments) -> None:
        self._w.start(profile=PROFILE, library=f"bench/{_version('bench')} mcap-python/{_version('mcap')}")
        meta = {"bench_version": _version("bench"), "git_revision": ""}
        meta.update(metadata or {})
        if "git_revision" not in (metadata or {}):  # a case run brings its own: no second git
            meta["git_revision"] = git_revision(Path.cwd()) or ""
        self._w.add_metadata("bench", _metadata_strings(meta))
        for name, content in (attachments or {}).items():
            self._attach(name, content)

    def _attach(self, name: str, content) -> None:
        if isinstance(content, str) and "\n" not in content and len(content) < 4096:
            try:
                if Path(content).is_file():
                    content = Path(content)
            except OSError:  # a long one-line text is not a file name
                pass
        if isinstance(content, Path):
            try:
                data = content.read_bytes()
            except OSError as exc:
                raise DataError(f"attachment {name!r}: cannot read {content}: {exc.strerror}") from None
        elif isinstance(content, str):
            data = content.encode()
        else:
            data = bytes(content)
        media = _MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")
        self._w.add_attachment(name, media, data, log_time=0, create_time=0)

    def _fixed_channel(self, topic: str, schema_name: str, schema: dict,
                       metadata: dict | None = None) -> int:
        sid = self._w.add_schema(schema_name, fmt.SCHEMA_ENCODING, fmt.dumps_schema(schema))
        cid = self._w.add_channel(topic, fmt.MESSAGE_ENCODING, sid, metadata)
        self._seq[cid] = 0
        return cid

    def _foxglove_channel(self, topic: str, schema: tuple[str, str, bytes]) -> int:
        name, encoding, data = schema
        sid = self._w.add_schema(name, encoding, data)
        cid = self._w.add_channel(topic, encoding, sid, {})
        self._seq[cid] = 0
        return cid

    def _find_pose(self, master) -> None:
        """The first block with ``phi``, ``theta``, ``psi`` outputs drives ``/tf`` (its x, y, z too)."""
        for b in master.order:
            names = [p.name for p in b.outputs]
            if {"phi", "theta", "psi"} <= set(names):
                cols = [master.offset[b.name] + b.output_index(n) if n in names else -1
                        for n in ("phi", "theta", "psi", "x", "y", "z")]
                cid = self._foxglove_channel(fx.TF_TOPIC, fx.frame_transform_schema())
                self._w.channels[cid].metadata.update(
                    {"block": b.name, "frames": f"{fx.WORLD} -> {fx.PARENT} -> {fx.BODY}"})
                self._tf = (cid, cols)
                return

    def start(self, master) -> None:
        """Register one channel per block port group of ``master.order`` and size the chunk buffer."""
        if self._master is not None:
            raise ConfigError(f"{self.path}: a Recorder records one run; make a new one for the next")
        self._running = True
        self._master = master
        self._h = h = float(master.h)
        step_ns = round(h * 1e9)
        self._step_ns = step_ns if abs(step_ns - h * 1e9) < 1e-6 else None
        known = []
        est_tick_bytes = 0.0
        resolved = _resolved_units(master)
        for b in master.order:
            units = {p.name: resolved.get((b.name, p.name), p.unit) for p in b.outputs}
            for topic, ports in fmt.signal_topics(b):
                known.append(topic)
                every = b.period_ticks * self.decimation.get(topic, 1)
                schema = fmt.signal_schema(topic, [(p, units[p]) for p in ports])
                meta = {"block": b.name, "kind": type(b).__name__, "period_ticks": str(every),
                        "rate_hz": repr(1.0 / (every * h)),
                        "units": fmt.dumps({p: units[p] for p in ports}).decode()}
                # an output limit around an offset (controllers: ±0.5 around 0, or around the
                # hover command for altitude), for the saturation shading of the review plots
                limit, offset = getattr(b, "limit", None), getattr(b, "offset", 0.0)
                if isinstance(limit, (int, float)) and not isinstance(limit, bool):
                    meta["limit"] = repr(float(limit))
                    if isinstance(offset, (int, float)) and not isinstance(offset, bool) and offset:
                        meta["offset"] = repr(float(offset))
                sid = self._w.add_schema(f"bench{topic.replace('/', '.')}", fmt.SCHEMA_ENCODING,
                                         fmt.dumps_schema(schema))
                cid = self._w.add_channel(topic, fmt.MESSAGE_ENCODING, sid, meta)
                cols = [master.offset[b.name] + b.output_index(p) for p in ports]
                ch = _SignalChannel(topic, cid, cols, every, list(ports), order=len(self._signals))
                self._signals.append(ch)
                # ~22 characters per number, tick and t_ns, template and record header
                est_tick_bytes += (len(ch.template) + 22 * (len(ports) + 2) + MSG_HEAD_SIZE) / every
        unknown = sorted(set(self.decimation) - set(known))
        if unknown:
            raise ConfigError(f"recorder decimation: unknown topic {unknown[0]!r}"
                              f"{nearest(unknown[0], known)}; topics: {', '.join(known)}")
        meta = {"step_s": repr(h), "blocks": fmt.dumps([b.describe() for b in master.order]).decode()}
        self._w.add_metadata("system", meta)
        if not self.wall_clock:
            self._find_pose(master)
        by_time = max(1, round(self.chunk_s / h))
        by_bytes = max(1, int(self.chunk_bytes / max(est_tick_bytes, 1.0)))
        self._cap = min(by_time, by_bytes)
        self._rows = np.empty((self._cap, master.Y.size))
        self._ticks = np.empty(self._cap, dtype=np.int64)
        self._walls = np.empty(self._cap, dtype=np.int64) if self.wall_clock else None
        self._n = 0

    # -- the stepping path ---------------------------------------------------------------------
    def tick(self, k: int, t: float, Y: np.ndarray, wall_ns: int | None = None) -> None:
        # wall_ns: the wall clock when the tick was seen, from a recorder run off the loop
        # thread or process (bench.recording.writer_process); default now
        i = self._n
        self._rows[i] = Y
        self._ticks[i] = k
        if self._walls is not None:
            self._walls[i] = time.time_ns() if wall_ns is None else wall_ns
        self._n = i = i + 1
        if i == self._cap:
            self._flush()

    # -- batch encoding ------------------------------------------------------------------------
    def _tick_ns(self, ticks: np.ndarray) -> np.ndarray:
        if self._step_ns is not None:
            return ticks * self._step_ns
        return np.rint(ticks * (self._h * 1e9)).astype(np.int64)

    def _add_transforms(self, parts: "_ChunkParts", ticks, tns, rows) -> None:
        """The pose at <= 50 Hz on ``/tf`` (Foxglove's FrameTransform), world -> ned first."""
        cid, cols = self._tf
        step = round(1e9 / fx.TF_RATE_HZ)
        sel = np.flatnonzero(tns % step < (self._step_ns or 1))
        if not len(sel):
            return
        vals = [rows[sel, c] if c >= 0 else None for c in cols]
        payloads = fx.frame_transforms(tns[sel], *vals)
        times = tns[sel].tolist()
        if self._seq[cid] == 0:
            payloads.insert(0, fx.world_transform(times[0]))
            times.insert(0, times[0])
        recs, sizes = [], []
        for t, pl in zip(times, payloads):
            rec = message_head(cid, self._seq[cid], t, len(pl)) + pl
            self._seq[cid] += 1
            recs.append(rec)
            sizes.append(len(rec))
        parts.add(recs, sizes, cid, times, 1 << 28)

    def _flush(self, *, final: bool = False) -> None:
        """Encode the buffered ticks and pending messages as one chunk and write it.

        ``final``: also the events scheduled after the last tick (the end of the run).
        """
        n, self._n = self._n, 0
        parts = _ChunkParts()
        if n:
            ticks = self._ticks[:n]
            rows = self._rows[:n]
            walls = self._walls[:n] if self._walls is not None else None
            tns_all = self._tick_ns(ticks)
            self._last_t_ns = int(tns_all[-1])
            # tick and t_ns tokens are shared by every topic of the chunk: encode them once
            tick_tok, tick_len = _tokens(ticks)
            tns_tok, tns_len = _tokens(tns_all)
            contiguous = int(ticks[-1] - ticks[0]) == n - 1
            for ch in self._signals:
                if ch.every == 1:
                    idx = slice(None)
                elif contiguous:  # the ticks this topic updates on are every `every`-th row
                    idx = slice(int(-ticks[0] % ch.every), None, ch.every)
                else:
                    idx = np.flatnonzero(ticks % ch.every == 0)
                if isinstance(idx, slice):
                    tk_tok, tn_tok = tick_tok[idx], tns_tok[idx]
                else:
                    tk_tok = [tick_tok[i] for i in idx.tolist()]
                    tn_tok = [tns_tok[i] for i in idx.tolist()]
                m = len(tk_tok)
                if m == 0:
                    continue
                vals = rows[idx][:, ch.cols]
                val_tok, val_len = _tokens(vals.T)
                nf = len(ch.cols)
                columns = [tk_tok, tn_tok] + [val_tok[j * m:(j + 1) * m] for j in range(nf)]
                # payload length = fixed template text + the tokens; known before formatting,
                # so the binary record header is built for all m messages at once by numpy and
                # formatted in the same pass as the JSON (one bytes object per record)
                size = ch.fixed_len + tick_len[idx] + tns_len[idx] + val_len.reshape(nf, m).sum(axis=0)
                seq = np.arange(ch.seq, ch.seq + m, dtype=np.int64)
                ch.seq += m
                lt = tns_all[idx] if walls is None else walls[idx]
                heads = message_heads(ch.cid, seq, lt, size)
                tpl = ch.record_template
                parts.add([tpl % r for r in zip(heads, *columns)], size + MSG_HEAD_SIZE,
                          ch.cid, lt, ch.order)
            if self._tf is not None:
                self._add_transforms(parts, ticks, tns_all, rows)
        if self._pending and parts.times and min(p[0] for p in self._pending) < int(parts.times[0][0]) \
                and self._walls is None:
            # events posted after the fact (the case runner's step events) go in a chunk of
            # their own, so the signal chunks stay bounded in simulated time
            self._write(parts)
            parts = _ChunkParts()
        if self._pending:
            pending, later = self._pending, []
            if not final and self._running and self._walls is None:
                # an event scheduled ahead (a case's step at t0) is written with the chunk that
                # reaches its time, so a log cut short holds only the events that happened
                pending = [p for p in self._pending if p[0] <= self._last_t_ns]
                later = [p for p in self._pending if p[0] > self._last_t_ns]
            self._pending = later
            self._pending_bytes = sum(len(p[3]) + MSG_HEAD_SIZE for p in later)
            for lt, order, cid, payload in pending:
                seq = self._seq[cid]
                self._seq[cid] = seq + 1
                rec = message_head(cid, seq, lt, len(payload)) + payload
                parts.add([rec], np.array([len(rec)]), cid, np.array([lt]), order)
        self._write(parts)

    def _write(self, parts: "_ChunkParts") -> None:
        if not parts.records:
            return
        cid_a, time_a, order_a, size_a = parts.arrays()
        records = parts.records
        # log-time order inside the chunk, ties in topic order: readers that go by file order
        # (and the CSV export) see messages as they happened
        perm = np.lexsort((order_a, time_a))
        if len(records) > 1:
            records = operator.itemgetter(*perm.tolist())(records)
            cid_a, time_a, size_a = cid_a[perm], time_a[perm], size_a[perm]
        offsets = np.zeros(len(size_a), dtype=np.int64)
        np.cumsum(size_a[:-1], out=offsets[1:])
        self._w.write_chunk(cid_a, time_a, b"".join(records), offsets)

    # -- everything else -----------------------------------------------------------------------
    def _t_ns(self, t_s: float) -> int:
        return round(t_s * 1e9)

    def _log_time(self, t_ns: int) -> int:
        # wall-clock logs (HIL, real time): events and raw frames carry their time since the
        # recorder was created, so their log time is that offset from the creation wall time
        return self.wall0_ns + t_ns if self.wall_clock else t_ns

    def _queue(self, t_ns: int, order: int, cid: int, payload: bytes) -> None:
        self._check_open()
        lt = self._log_time(t_ns)
        # bounded in time when no run fills the chunk buffer (a recorder used only through
        # write(), e.g. an identification experiment): a chunk covers [t_first, t_first + chunk_s)
        if self._pending and self._n == 0 and lt - self._pending[0][0] >= self.chunk_s * 1e9:
            self._flush()
        self._pending.append((lt, order, cid, payload))
        self._pending_bytes += len(payload) + MSG_HEAD_SIZE
        if self._pending_bytes >= self.chunk_bytes:
            self._flush()

    def _check_open(self) -> None:
        if self._w.failure is not None:
            raise self._w.failure  # the disk filled up earlier: say it again, once per caller
        if self._w.closed:
            raise DataError(f"{self.path}: the recorder is closed")

    def event(self, t_s: float, kind: str, **fields) -> None:
        """Record an event at simulation time ``t_s`` [s] on ``/bench/events``.

        ``kind`` is e.g. ``"step"``, ``"saturation_on"``, ``"saturation_off"``, ``"fault"``,
        ``"failsafe"``; ``fields`` are free (numbers, strings, lists, dicts).
        """
        t_ns = self._t_ns(t_s)
        msg = {"tick": round(t_s / self._h)} if self._h else {}
        msg.update(t_ns=t_ns, kind=str(kind))
        msg.update(fields)
        self._queue(t_ns, 1 << 30, self._events_cid, fmt.dumps(msg))
        # the same event in Foxglove's Log panel
        self._queue(t_ns, (1 << 30) + 2, self._log_cid,
                    fx.log_message(self._log_time(t_ns), fx.event_text(msg), level=fx.event_level(str(kind))))

    def metrics(self, data: dict, *, t_s: float | None = None) -> None:
        """Record the run's results (spec verdicts, metrics) on ``/bench/metrics`` and flush.

        ``t_s`` defaults to the last recorded tick time.
        """
        t_ns = self._t_ns(t_s) if t_s is not None else self._last_t_ns
        self._queue(t_ns, (1 << 30) + 1, self._metrics_cid, fmt.dumps({"t_ns": t_ns, **data}))
        self._flush(final=True)  # the verdict is worth having on disk at once

    def write(self, topic: str, t_ns: int, data: dict, *, tick: int | None = None) -> None:
        """Record a raw message (HIL CAN frame, serial bytes ...) on ``topic`` at ``t_ns`` [ns].

        The channel is created on first use, with a schema inferred from ``data``; ``bytes``
        values are stored as base64 strings.
        """
        entry = self._raw.get(topic)
        if entry is None:
            if not topic.startswith("/"):
                raise ConfigError(f"recorder topic {topic!r}: expected a name starting with '/'")
            cid = self._fixed_channel(topic, f"bench{topic.replace('/', '.')}",
                                      fmt.inferred_schema(topic, {"tick": 0, "t_ns": 0, **data}))
            entry = self._raw[topic] = (cid, (1 << 29) + len(self._raw))
        msg = {"tick": int(tick)} if tick is not None else {}
        msg["t_ns"] = int(t_ns)
        msg.update(data)
        self._queue(int(t_ns), entry[1], entry[0], fmt.dumps(msg))

    def finish(self, result) -> None:
        """End of the run: write the buffered chunk and the run's timing (``run`` metadata)."""
        if self._w.closed:
            return
        self._flush()
        self._running = False
        # events scheduled past the point the run reached (it stopped early) never happened
        self._pending = [p for p in self._pending if p[0] <= self._last_t_ns]
        if result is None:
            self.event(self._last_t_ns / 1e9, "run_aborted", reason="the run raised an error")
        self._flush(final=True)
        if result is not None:
            self._w.add_metadata("run", _metadata_strings({
                "stop_time_s": result.stop_time, "ticks": result.ticks, "wall_s": result.wall_s,
                "realtime_factor": result.realtime_factor if result.wall_s > 0 else None,
                "stopped_by": result.stopped_by, "stop_reason": result.stop_reason}))

    def close(self) -> None:
        """Write what is buffered and the summary; the file is then a complete MCAP."""
        if self._w.closed:
            return
        try:
            self._flush(final=True)
        finally:
            self._w.finish()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def chunk_count(self) -> int:
        """Chunks written so far."""
        return self._w.chunk_count

    @property
    def message_count(self) -> int:
        """Messages written so far (excluding the buffered chunk)."""
        return self._w.message_count
