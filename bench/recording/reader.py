"""Read bench MCAP logs: signals, metadata, events, metrics; detect truncation and damage.

Usage: ``log = Log("logs/roll_lqg.mcap"); t, phi = log.series("/plant/attitude:phi")``.

The file is read by :func:`bench.recording.scan.scan`, which keeps every intact chunk of a
complete, truncated (killed writer) or damaged (flipped bits) file and says what it lost, so the
same code reads all three.  Every unreadable input is one :class:`~bench.errors.DataError` line:
missing, zero-byte, not-MCAP (random bytes), wrong magic/version, truncated or damaged (when
complete data is required).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import orjson

from bench.errors import DataError, nearest
from bench.recording import paths
from bench.recording.mcapfile import EVENTS_TOPIC, METRICS_TOPIC, MSG_HEAD_SIZE, VEHICLE_TOPIC
from bench.recording.scan import loss_line, loss_summary, scan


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
    #: for a truncated or damaged file: why, how much was kept and what was lost
    truncation: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)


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
        self._scan = scan(path)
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
        for t in self._scan.chunks:
            mv = memoryview(t.data)
            rows = zip(t.channel_ids.tolist(), t.sequences.tolist(), t.log_times.tolist(),
                       (t.starts + MSG_HEAD_SIZE).tolist(), t.ends.tolist())
            for cid, seq, lt, a, b in rows:
                if wanted is None or cid in wanted:
                    yield by_id[cid].topic, seq, lt, mv[a:b]
        for m in self._scan.loose:
            ch = by_id.get(m.channel_id)
            if ch is not None and (wanted is None or m.channel_id in wanted):
                yield ch.topic, m.sequence, m.log_time, memoryview(m.data)

    @property
    def losses(self) -> list:
        """What could not be read (:class:`bench.recording.scan.Loss`), in file order."""
        return self._scan.losses

    def require_complete(self) -> None:
        if not self.complete:
            what = "damaged" if self._scan.footer else "truncated"
            raise DataError(f"{self.path}: {what} MCAP log ({self._scan.stop_reason}); run "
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
            raise DataError(f"{self.path}: no topic {name!r}{nearest(name, self.channels)}; "
                            f"topics: {', '.join(sorted(self.channels))}")
        return name

    def messages(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        """Log times [ns] (sorted) and decoded messages of ``topic``."""
        self.topic(topic)
        enc = self.channels[topic].message_encoding
        if enc != "json":
            sch = self.schema_record(topic)
            what = sch.name if sch else "no schema"
            raise DataError(f"{self.path}: topic {topic} is {enc}-encoded ({what}); bench reads signals "
                            f"from JSON topics")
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

    def signals_of(self, topic: str) -> list[str]:
        """Numeric leaf paths of a topic (``q[0]``, ``esc[1].esc_rpm``), from its first message."""
        if self.channels[topic].message_encoding != "json":
            return []
        _, msgs = self.messages(topic)
        if not msgs:
            return []
        return [k for k, v in paths.flatten(msgs[0]).items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("tick", "t_ns")]

    def series(self, address: str) -> tuple[np.ndarray, np.ndarray]:
        """``(t_s, values)`` of ``"TOPIC:PATH"`` (``/plant/attitude:phi``, ``/px4/vehicle_attitude:q[0]``).

        Time is the message's ``t_ns`` when it has one (bench's own topics), else its log time.
        """
        topic, sep, fld = address.rpartition(":")
        if not sep or not topic.startswith("/") or not fld:
            raise DataError(f"signal {address!r}: expected TOPIC:FIELD, e.g. /plant/attitude:phi")
        self.topic(topic)
        lt, msgs = self.messages(topic)
        if msgs and fld in msgs[0]:
            values = [m.get(fld) for m in msgs]
        else:
            tokens = paths.parse(fld)
            if msgs and paths.get(msgs[0], tokens, None) is None:
                leaves = self.signals_of(topic) or list(paths.flatten(msgs[0]))
                raise DataError(f"{self.path}: topic {topic} has no field {fld!r}{nearest(fld, leaves)}; "
                                f"fields: {', '.join(leaves[:40])}{' ...' if len(leaves) > 40 else ''}")
            values = [paths.get(m, tokens, None) for m in msgs]
        if any(v is None or isinstance(v, (str, list, dict)) for v in values):
            raise DataError(f"{self.path}: {address}: expected a number in every message")
        values = np.array(values, dtype=float)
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
            truncation = {"state": self._scan.state, "reason": self._scan.stop_reason,
                          "summary": loss_line(self._scan, n_msg),
                          "recovered_chunks": len(self._scan.chunks),
                          "recovered_messages": n_msg, "recovered_until_s": end,
                          "readable_bytes": self._scan.good_bytes,
                          "unreadable_bytes": self._scan.size - self._scan.good_bytes,
                          **loss_summary(self._scan, n_msg)}
        return LogInfo(
            path=str(self.path), size_bytes=self._scan.size, complete=self.complete,
            library=getattr(self._scan.header, "library", ""), chunks=len(self._scan.chunks),
            messages=n_msg, start_s=start, end_s=end,
            duration_s=(end - start) if start is not None else 0.0, topics=topics,
            metadata=self.metadata,
            attachments=[{"name": a.name, "media_type": a.media_type, "size_bytes": len(a.data)}
                         for a in self._scan.attachments],
            events=self.events(), metrics=self.metrics(), truncation=truncation)


def vehicle_fields(path: str | Path) -> dict[str, str]:
    """Bare signal name -> ``/vehicle:NAME`` of the vehicle record in a log ({} when it has none).

    The vehicle record is the ``/vehicle`` topic ``bench log import`` writes from a mapping: the
    signal names of a vehicle record (``phi``, ``p``, ``tau_x_cmd`` ...).
    """
    log = Log(path)
    if VEHICLE_TOPIC not in log.channels:
        return {}
    return {f: f"{VEHICLE_TOPIC}:{f}" for f in log.signals_of(VEHICLE_TOPIC)}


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
