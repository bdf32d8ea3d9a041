"""Recording from a writer process: a real-time loop hands pre-packed records to a child process
that owns the MCAP :class:`~bench.recording.recorder.Recorder`.

A real-time loop (a HIL session at 1 kHz) must never wait for the recorder, nor share its
interpreter with it: encoding and compressing a chunk holds Python's GIL for milliseconds, and a
loop thread that wakes at its deadline while another thread of its process holds the GIL starts
late.  :class:`RecordingProcess` starts ``python -m bench.recording.writer_process``, which builds
the recorder and writes the log; the producers (the loop, the links' I/O threads) only pack a
fixed-layout record and write it to a pipe::

    rec = RecordingProcess("logs/hil.mcap", metadata={"case": "hil_roll"}, wall_clock=True,
                           chunk_s=0.1, chunk_bytes=65536, priority=30)
    can = CanLink.open("slcan", "/dev/pts/5", hook=rec.can_frame)   # raw frames, any thread
    rec.event(rec.t_rel(), "armed", armed=True)                     # never waits
    master.run(10.0, observers=[rec.observer()], pacer=pacer)       # the loop packs Y
    rec.call("metrics", {"verdict": "pass"})                        # waits for the writer
    stats = rec.sync()        # drops per topic; raises the writer's own error (disk full)
    rec.close()               # the child writes the summary and exits

Records (little-endian, each at most ``PIPE_BUF`` = 4096 bytes): a 4-byte head (size, kind,
one byte of detail), then per kind: a signal row (tick, wall-clock ns, first column, columns,
float64 values), a CAN frame (id, monotonic ns, direction, data), serial bytes (monotonic ns,
direction, data), or a fragment of a pickled call (set-up, events, the end of a run: rare).

Decisions
---------
* **A process, not a thread**: the writer's encoding then holds its own interpreter's GIL, never
  the loop's.  A fresh interpreter (not a fork): nothing of the parent's threads, locks, frozen
  GC or real-time scheduling is inherited half-way; it costs ~0.4 s of imports at set-up.
* **A pipe of pre-packed bytes, not shared memory**: a write of at most ``PIPE_BUF`` bytes to a
  pipe is atomic, so any thread can write a record without a lock, the kernel orders them, and
  no memory barrier is left to Python; a row is one ``struct.pack_into``, one numpy copy and one
  ``os.write`` (~2 us), no pickling.  Rows wider than a record (over 507 signals) go as several
  column ranges of the same tick.
* **Never block the producer, never lose data silently**: the write end is non-blocking; when
  the pipe is full the record is dropped and counted per topic with the first and last time
  dropped (:attr:`RecordingProcess.drops`).  The pipe is 1 MiB (Linux ``F_SETPIPE_SZ``; ~3 s of
  the roll case at 1 kHz) and the child drains it on a thread of its own into a buffer of
  ``buffer_bytes`` (64 MiB), so a disk that stalls for a minute costs nothing.  The child polls
  every millisecond rather than blocking in ``read``: a reader waiting in the kernel would be
  woken by every record, a wake-up the loop's ``os.write`` pays for.
* **A failing writer** (disk full, I/O error) keeps its error, counts everything after it as
  dropped (``after_error``), and :meth:`RecordingProcess.sync` raises it, so the owner ends with
  one line; the part written is ``<name>.partial.mcap`` (as the recorder does in-process).  A
  writer that dies (killed) makes the next write fail with ``EPIPE`` and its reply pipe report
  end-of-file: the same one-line error, never a hang; its truncated log is renamed
  ``<name>.partial.mcap`` (``bench log recover`` reads it).
* **The child dies with its parent**, SIGKILL included: the parent alone holds the pipe's write
  end, so the child reads end-of-file when the parent is gone, writes ``run_aborted`` (when a run
  was going) and a ``writer_stop`` event with ``reason: parent_gone``, finalises the MCAP and
  exits: the log of a killed session is a complete file.  It runs in its own session (Ctrl-C
  goes to the bench, which ends the session and the log in order) and ignores SIGINT.
* The child starts at normal priority (the recorder asks git for the revision) and takes
  ``priority`` (SCHED_FIFO) once the log is open, below the loop and its I/O threads: a writer
  starved by other processes would fill its pipe.
"""

from __future__ import annotations

import argparse
import base64
import collections
import itertools
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench import errors
from bench.cosim.block import Block
from bench.cosim.master import Observer
from bench.errors import BenchError, DataError
from bench.recording.mcapfile import RecordingError, partial_path

#: the pipe's capacity [bytes] (Linux: raised up to /proc/sys/fs/pipe-max-size)
PIPE_BYTES = 1 << 20
#: what the child buffers in memory beyond the pipe before it stops reading it [bytes]
BUFFER_BYTES = 64 << 20
#: the largest record: a pipe write of at most PIPE_BUF bytes is atomic
MAX_RECORD = min(getattr(select, "PIPE_BUF", 512), 4096)
#: how long the child's reader sleeps when the pipe is empty [s]
POLL_S = 0.001

KIND_SIGNALS, KIND_CAN, KIND_SERIAL, KIND_CALL = 1, 2, 3, 4
_HEAD = struct.Struct("<HBB")            # size [bytes, head included], kind, detail
_SIG = struct.Struct("<HBBxxxxqqII")     # ... tick, wall-clock [ns], first column, columns; float64s
_CAN = struct.Struct("<HBBIq")           # ... direction; CAN id, monotonic [ns]; data
_SER = struct.Struct("<HBBxxxxq")        # ... direction; monotonic [ns]; data
_CALL = struct.Struct("<HBBI")           # ... flags; call id; a fragment of pickle.dumps((method, args))
_REPLY = struct.Struct("<I")             # child -> parent: length, then pickle.dumps(reply)
_MORE, _WANT_REPLY = 1, 2                # _CALL flags
_DIR = {"rx": 0, "tx": 1}
_DIR_NAME = ("rx", "tx")
_SIG_COLS = (MAX_RECORD - _SIG.size) // 8
_F_SETPIPE_SZ, _F_GETPIPE_SZ = 1031, 1032  # Linux fcntl commands
#: what a dropped call is counted under
_CALL_LABEL = {"event": "/bench/events"}


def _count(drops: dict, label: str, now_ns: int, n: int = 1) -> None:
    d = drops.get(label)
    if d is None:
        drops[label] = {"count": n, "first_ns": now_ns, "last_ns": now_ns}
    else:
        d["count"] += n
        d["last_ns"] = now_ns


# -- what Recorder.start reads of a master, as plain data ----------------------------------------
class MasterLayout:
    """The ports, units, rates and connections of a master (what :meth:`Recorder.start` reads),
    picklable: the writer process records the run without the blocks themselves.

    Parameters
    ----------
    master : bench.cosim.master.Master
    """

    def __init__(self, master):
        self.h = float(master.h)
        self.size = int(master.Y.size)
        self.offset = {k: int(v) for k, v in master.offset.items()}
        self.connections = [(c.src_block, c.src_port, c.dst_block, c.dst_port)
                            for c in master.system.connections]
        self.blocks = []
        for b in master.order:
            d = {"name": b.name, "kind": type(b).__name__, "period_ticks": b.period_ticks,
                 "inputs": [(p.name, p.unit) for p in b.inputs],
                 "outputs": [(p.name, p.unit) for p in b.outputs],
                 "output_groups": {k: tuple(v) for k, v in (b.output_groups or {}).items()},
                 "describe": b.describe()}
            for attr in ("limit", "offset"):
                v = getattr(b, attr, None)
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    d[attr] = float(v)
            self.blocks.append(d)

    def rebuild(self) -> "_LaidOutMaster":
        """A master-like object for :meth:`Recorder.start`."""
        return _LaidOutMaster(self)


class _Port:
    __slots__ = ("name", "unit")

    def __init__(self, name, unit):
        self.name, self.unit = name, unit


class _Connection:
    __slots__ = ("src_block", "src_port", "dst_block", "dst_port")

    def __init__(self, src_block, src_port, dst_block, dst_port):
        self.src_block, self.src_port = src_block, src_port
        self.dst_block, self.dst_port = dst_block, dst_port


class _LaidOutBlock:
    """A block's ports and rate, nothing else; its class is named after the block's kind (the
    recorder writes ``type(block).__name__`` into the channel metadata)."""

    def __init__(self, d: dict):
        self.name = d["name"]
        self.period_ticks = d["period_ticks"]
        self.inputs = [_Port(*p) for p in d["inputs"]]
        self.outputs = [_Port(*p) for p in d["outputs"]]
        self.output_groups = d["output_groups"]
        self._describe = d["describe"]
        for attr in ("limit", "offset"):
            if attr in d:
                setattr(self, attr, d[attr])

    output_index = Block.output_index  # reads only ``outputs``

    def describe(self) -> dict:
        return self._describe


_kinds: dict[str, type] = {}


def _block_class(kind: str) -> type:
    cls = _kinds.get(kind)
    if cls is None:
        cls = _kinds[kind] = type(kind, (_LaidOutBlock,), {})
    return cls


class _LaidOutMaster:
    def __init__(self, layout: MasterLayout):
        self.h = layout.h
        self.Y = np.zeros(layout.size)
        self.offset = layout.offset
        self.order = [_block_class(d["kind"])(d) for d in layout.blocks]
        self.system = type("LaidOutSystem", (), {})()
        self.system.connections = [_Connection(*c) for c in layout.connections]


class RunSummary:
    """What :meth:`Recorder.finish` reads of a :class:`~bench.cosim.master.RunResult` (not its
    history arrays)."""

    def __init__(self, result):
        self.stop_time, self.ticks, self.wall_s = result.stop_time, result.ticks, result.wall_s
        self.realtime_factor = result.realtime_factor if result.wall_s > 0 else None
        self.stopped_by, self.stop_reason = result.stopped_by, result.stop_reason


# -- the parent's side ---------------------------------------------------------------------------
class RecordingProcess:
    """A :class:`~bench.recording.recorder.Recorder` in a writer process, fed through a pipe.

    Parameters
    ----------
    path : str or Path
        The MCAP log.
    priority : int, optional
        SCHED_FIFO priority the writer takes once the log is open (quietly not, when not
        permitted); None: normal priority.
    pipe_bytes, buffer_bytes : int
        Capacity of the pipe, and of the child's memory buffer behind it [bytes].
    mono0_ns, wall0_ns : int, optional
        The session's clock origin (monotonic and wall clock, taken together): raw frames and
        events are timed from ``mono0_ns``, their log time is ``wall0_ns`` + that.
    timeout_s : float
        How long set-up and the calls that wait may take [s].
    **recorder_kwargs
        ``metadata``, ``attachments`` (name -> path), ``wall_clock``, ``chunk_s``,
        ``chunk_bytes``, ``compression`` of :class:`~bench.recording.recorder.Recorder`.

    Raises
    ------
    BenchError
        The recorder's own error (a log that cannot be written, a bad setting), or the writer
        process did not start.
    """

    def __init__(self, path, *, priority: int | None = None, pipe_bytes: int = PIPE_BYTES,
                 buffer_bytes: int = BUFFER_BYTES, mono0_ns: int | None = None, wall0_ns: int | None = None,
                 timeout_s: float = 30.0, **recorder_kwargs):
        self.path = Path(path)
        self.mono0_ns = time.monotonic_ns() if mono0_ns is None else int(mono0_ns)
        wall0 = time.time_ns() if wall0_ns is None else int(wall0_ns)
        #: label -> {"count", "first_ns", "last_ns"} of the records dropped here (monotonic [ns])
        self.drops: dict[str, dict] = {}
        #: the writer's failure, once known (raised by sync/call/close)
        self.error: BaseException | None = None
        self.timeout_s = float(timeout_s)
        self._ids = itertools.count(1)
        self._lock = threading.Lock()  # one waiting call at a time
        self._replies = bytearray()
        self._gone = False     # the pipe is broken: the writer died
        self._closed = False
        self._finalised = False
        self._last_stats: dict = {}
        data_r, self._fd = os.pipe()
        reply_r, reply_w = os.pipe()
        try:
            if sys.platform.startswith("linux"):
                try:
                    import fcntl

                    fcntl.fcntl(self._fd, _F_SETPIPE_SZ, int(pipe_bytes))
                except OSError:
                    pass  # above the system's limit: the default size
            self.pipe_bytes = _pipe_size(self._fd)
            cmd = [sys.executable, "-m", "bench.recording.writer_process", "--data-fd", str(data_r),
                   "--reply-fd", str(reply_w), "--buffer-bytes", str(int(buffer_bytes))]
            if priority:
                cmd += ["--priority", str(int(priority))]
            self.proc = subprocess.Popen(cmd, pass_fds=(data_r, reply_w), stdin=subprocess.DEVNULL,
                                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                         start_new_session=True)
        except BaseException:
            for fd in (self._fd, reply_r):
                os.close(fd)
            raise
        finally:
            os.close(data_r)
            os.close(reply_w)
        self._reply_fd = reply_r
        self.pid = self.proc.pid
        os.set_blocking(self._fd, False)
        self.buffer_bytes = int(buffer_bytes)
        try:
            self.call("open", str(self.path), recorder_kwargs, self.mono0_ns, wall0)
        except BaseException:
            try:
                self.close()
            except BenchError:
                pass
            raise

    def t_rel(self) -> float:
        """Seconds since the clock origin (the time base of events)."""
        return (time.monotonic_ns() - self.mono0_ns) * 1e-9

    # -- producers: any thread, never wait ------------------------------------------------------
    def _write(self, record, label: str) -> bool:
        if self._gone or self._closed:
            _count(self.drops, "after_error", time.monotonic_ns())
            return False
        try:
            os.write(self._fd, record)  # at most PIPE_BUF bytes: all or nothing
            return True
        except BlockingIOError:
            _count(self.drops, label, time.monotonic_ns())
        except (BrokenPipeError, OSError):
            self._gone = True
            _count(self.drops, "after_error", time.monotonic_ns())
        return False

    def can_frame(self, direction: str, t_ns: int, can_id: int, data: bytes) -> None:
        """A CAN frame for ``/hil/can`` (the CAN link's hook; ``t_ns`` monotonic [ns])."""
        self._write(_CAN.pack(_CAN.size + len(data), KIND_CAN, _DIR[direction], can_id, t_ns) + data,
                    "/hil/can")

    def serial_bytes(self, direction: str, t_ns: int, data: bytes) -> None:
        """Serial bytes for ``/hil/serial`` (``t_ns`` monotonic [ns]); more than a record holds
        goes as several messages."""
        step = MAX_RECORD - _SER.size
        for i in range(0, max(len(data), 1), step):
            part = data[i:i + step]
            self._write(_SER.pack(_SER.size + len(part), KIND_SERIAL, _DIR[direction], t_ns) + part,
                        "/hil/serial")

    def event(self, t_s: float, kind: str, **fields) -> None:
        """An event at ``t_s`` [s since the clock origin] on ``/bench/events`` (never waits)."""
        self.post("event", t_s, kind, fields, label="/bench/events")

    def post(self, method: str, *args, label: str | None = None) -> bool:
        """Queue a call of the writer without waiting (False: dropped, counted under ``label``).

        A call larger than one record is sent in fragments, waiting for room (set-up and the
        end of a run only)."""
        payload = pickle.dumps((method, args), protocol=pickle.HIGHEST_PROTOCOL)
        label = label or method
        if len(payload) + _CALL.size <= MAX_RECORD:
            return self._write(_CALL.pack(_CALL.size + len(payload), KIND_CALL, 0, next(self._ids))
                               + payload, label)
        try:
            self._send(next(self._ids), payload, 0, time.monotonic() + self.timeout_s)
            return True
        except BenchError:
            _count(self.drops, label, time.monotonic_ns())
            return False

    def observer(self) -> "RecordingObserver":
        """The master's observer: each tick's signal buffer as one record."""
        return RecordingObserver(self)

    # -- calls that wait -------------------------------------------------------------------------
    def call(self, method: str, *args, timeout: float | None = None):
        """Run ``method`` on the writer after everything written before, wait for its result.

        Raises the writer's error (its recorder failed, or it died), one line."""
        if self.error is not None:
            raise self.error
        return self._call(method, args, timeout)

    def _call(self, method: str, args: tuple, timeout: float | None):
        deadline = time.monotonic() + (self.timeout_s if timeout is None else timeout)
        payload = pickle.dumps((method, args), protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            if self._gone or self._closed:
                raise self._died()
            call_id = next(self._ids)
            self._send(call_id, payload, _WANT_REPLY, deadline)
            reply = self._wait(call_id, deadline)
        self._last_stats = reply["stats"]
        if reply["error"] is not None:
            self.error = _error_from(reply["error"], self.path)
            raise self.error
        return reply["value"]

    def sync(self, timeout: float | None = None) -> dict:
        """Wait until the writer has handled everything written so far; its counts.

        Returns ``{"dropped": {label: {"count", "first_ns", "last_ns"}}, "records",
        "high_water_bytes", "chunks", "messages"}``, the drops here and in the writer merged.
        Raises the writer's error (disk full, I/O error, the writer died)."""
        self.call("sync", timeout=timeout)
        return self.stats()

    def stats(self) -> dict:
        """The counts of the last reply, with the drops counted here (see :meth:`sync`)."""
        st = dict(self._last_stats)
        dropped = {k: dict(v) for k, v in st.get("drops", {}).items()}
        for k, d in self.drops.items():
            if k in dropped:
                m = dropped[k]
                m["count"] += d["count"]
                m["first_ns"] = min(m["first_ns"], d["first_ns"])
                m["last_ns"] = max(m["last_ns"], d["last_ns"])
            else:
                dropped[k] = dict(d)
        st.pop("drops", None)
        st["dropped"] = dropped
        return st

    def close(self, timeout: float | None = None) -> None:
        """Let the writer write what it has and the summary, and stop it; raise its error, if
        any (a writer that died: its log renamed ``<name>.partial.mcap``).  Idempotent."""
        if self._closed:
            if self.error is not None:
                raise self.error
            return
        try:
            if not self._gone:
                try:  # after an error too: the writer closes what its recorder can still close
                    self._call("close", (), timeout)
                    self._finalised = True
                except BenchError:
                    pass  # kept in self.error
        finally:
            self._closed = True
            os.close(self._fd)  # end-of-file for the child in any case
            try:
                self.proc.wait(timeout=5 if self._finalised else 10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            if self.proc.stderr is not None:
                self.proc.stderr.close()
            os.close(self._reply_fd)
        if self.error is None and not self._finalised:
            self.error = self._died()
        if self.error is not None:
            raise self.error

    # -- internals --------------------------------------------------------------------------------
    def _send(self, call_id: int, payload: bytes, flags: int, deadline: float) -> None:
        step = MAX_RECORD - _CALL.size
        n = len(payload)
        for i in range(0, max(n, 1), step):
            part = payload[i:i + step]
            more = _MORE if i + step < n else 0
            record = _CALL.pack(_CALL.size + len(part), KIND_CALL, flags | more, call_id) + part
            while True:
                try:
                    os.write(self._fd, record)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise DataError(f"{self.path}: recording: the writer process took no data for "
                                        f"{self.timeout_s:g} s") from None
                    time.sleep(0.0005)
                except OSError:
                    self._gone = True
                    raise self._died() from None

    def _wait(self, call_id: int, deadline: float) -> dict:
        buf = self._replies
        while True:
            while len(buf) >= _REPLY.size:
                (n,) = _REPLY.unpack_from(buf)
                if len(buf) < _REPLY.size + n:
                    break
                reply = pickle.loads(bytes(buf[_REPLY.size:_REPLY.size + n]))
                del buf[:_REPLY.size + n]
                if reply["id"] == call_id:
                    return reply
            left = deadline - time.monotonic()
            if left <= 0:
                raise DataError(f"{self.path}: recording: the writer process (pid {self.pid}) did not "
                                f"answer within {self.timeout_s:g} s")
            ready, _, _ = select.select([self._reply_fd], [], [], min(left, 0.2))
            if ready:
                data = os.read(self._reply_fd, 1 << 16)
                if not data:  # the child closed its end: it is gone
                    self._gone = True
                    raise self._died()
                buf += data

    def _died(self) -> BenchError:
        """The one-line error of a writer that ended without finishing the log (and the log
        renamed ``.partial.mcap``)."""
        if self.error is not None:
            return self.error
        try:
            code = self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            code = None
        how = ("is not responding" if code is None else
               f"was killed by {signal.Signals(-code).name}" if code < 0 else f"exited with status {code}")
        last = ""
        if code is not None and code > 0 and self.proc.stderr is not None:
            try:
                lines = self.proc.stderr.read().decode(errors="replace").strip().splitlines()
                last = f" ({lines[-1]})" if lines else ""
            except (OSError, ValueError):
                pass
        target = partial_path(self.path)
        try:
            os.replace(self.path, target)
        except OSError:
            target = self.path
        st = self._last_stats
        exists = target.exists()
        self.error = RecordingError(
            f"{self.path}: recording stopped: the writer process (pid {self.pid}) {how}{last}; "
            + (f"the part written is {target} (no summary: `bench log recover {target} -o FIXED.mcap` "
               f"reads it)" if exists else "no log was written"),
            path=self.path, partial_path=target, finalised=False, errno=None,
            chunks=st.get("chunks", 0), messages=st.get("messages", 0))
        return self.error


class RecordingObserver(Observer):
    """The master's observer of a :class:`RecordingProcess`: set-up waits for the writer, each
    tick is one packed record (or one per column range, for rows over 507 signals), the end of
    the run does not wait (a HIL bridge's ``terminate()``, after it, sends the zero command)."""

    def __init__(self, proc: RecordingProcess):
        self.proc = proc
        self._records: list[tuple[bytearray, np.ndarray, int, int]] = []  # (record, its values, c0, m)

    def start(self, master) -> None:
        n = int(master.Y.size)
        self.proc.call("start", MasterLayout(master))
        self._records = []
        for c0 in range(0, max(n, 1), _SIG_COLS):
            m = min(_SIG_COLS, n - c0)
            buf = bytearray(_SIG.size + 8 * m)
            self._records.append((buf, np.frombuffer(buf, dtype=np.float64, count=m, offset=_SIG.size),
                                  c0, m))

    def tick(self, k: int, t: float, Y) -> None:
        wall = time.time_ns()
        for buf, row, c0, m in self._records:
            _SIG.pack_into(buf, 0, len(buf), KIND_SIGNALS, 0, k, wall, c0, m)
            row[:] = Y[c0:c0 + m]
            if not self.proc._write(buf, "signals"):
                return  # the rest of this row would be incomplete: the writer drops the part sent

    def finish(self, result) -> None:
        self.proc.post("finish", RunSummary(result) if result is not None else None, label="finish")


def _pipe_size(fd: int) -> int:
    try:
        import fcntl

        return int(fcntl.fcntl(fd, _F_GETPIPE_SZ))
    except (OSError, ImportError):
        return 65536  # the usual default


def _error_info(exc: BaseException) -> dict:
    info = {"type": type(exc).__name__, "message": str(exc).splitlines()[0] if str(exc) else "",
            "bench": isinstance(exc, BenchError)}
    if isinstance(exc, RecordingError):
        info.update(path=str(exc.path), partial_path=str(exc.partial_path), finalised=exc.finalised,
                    errno=exc.errno, chunks=exc.chunks, messages=exc.messages)
    return info


def _error_from(info: dict, path: Path) -> BenchError:
    """The writer's error, re-raised here as the same bench error (one line)."""
    if info["type"] == "RecordingError":
        return RecordingError(info["message"], path=Path(info["path"]),
                              partial_path=Path(info["partial_path"]), finalised=info["finalised"],
                              errno=info["errno"], chunks=info["chunks"], messages=info["messages"])
    cls = getattr(errors, info["type"], None)
    if info["bench"] and isinstance(cls, type) and issubclass(cls, BenchError):
        try:
            return cls(info["message"])
        except TypeError:
            pass
    return DataError(f"{path}: recording stopped: the writer process failed: {info['type']}: "
                     f"{info['message']}")


# -- the child's side ----------------------------------------------------------------------------
class _Writer:
    """The writer process: reads records, runs the recorder, answers calls."""

    def __init__(self, data_fd: int, reply_fd: int, *, buffer_bytes: int, priority: int | None):
        self.fd, self.reply_fd = data_fd, reply_fd
        self.buffer_bytes = buffer_bytes
        self.priority = priority
        self.rec = None
        self.error: BaseException | None = None
        self.drops: dict[str, dict] = {}
        self.records = 0
        self.high_water = 0
        self.mono0_ns = 0
        self.n = 0            # signals per row (after start)
        self.h = 0.0
        self.started = self.finished = self.closed = False
        self._row = None      # a row arriving in column ranges: (tick, wall, values, columns seen)
        self._calls: dict[int, list[bytes]] = {}
        self._chunks: collections.deque = collections.deque()
        self._buffered = 0
        self._lock = threading.Lock()
        self._eof = False

    # -- reading ----------------------------------------------------------------------------------
    def _reader(self) -> None:
        os.set_blocking(self.fd, False)
        while True:
            if self._buffered > self.buffer_bytes:
                time.sleep(POLL_S)  # the pipe fills, the parent drops and counts
                continue
            try:
                data = os.read(self.fd, 1 << 20)
            except BlockingIOError:
                time.sleep(POLL_S)
                continue
            except OSError:
                data = b""
            if not data:
                self._eof = True
                return
            with self._lock:
                self._chunks.append(data)
                self._buffered += len(data)
                self.high_water = max(self.high_water, self._buffered)

    def _take(self) -> bytes | None:
        with self._lock:
            if not self._chunks:
                return None
            data = b"".join(self._chunks)
            self._chunks.clear()
            self._buffered = 0
        return data

    def run(self) -> None:
        # the open call comes first: read it here, at normal priority (the recorder asks git),
        # then take the real-time priority the reader thread inherits
        pending = b""
        while self.rec is None and self.error is None and not self.closed:
            data = os.read(self.fd, 1 << 16)
            if not data:
                return
            pending = self._handle(pending + data)
        if self.priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            except (AttributeError, OSError):
                pass
        threading.Thread(target=self._reader, name="bench-writer-reader", daemon=True).start()
        while not self.closed:
            data = self._take()
            if data is None:
                if self._eof and not self._chunks:
                    self._parent_gone()
                    return
                time.sleep(POLL_S)
                continue
            pending = self._handle(pending + data)

    def _handle(self, data: bytes) -> bytes:
        """Handle the whole records in ``data``; the rest (a record cut by a read) is returned."""
        pos, end = 0, len(data)
        while pos + _HEAD.size <= end and not self.closed:
            size, kind, detail = _HEAD.unpack_from(data, pos)
            if size < _HEAD.size or pos + size > end:
                break
            self.records += 1
            try:
                self._record(kind, detail, data, pos, size)
            except Exception as exc:  # noqa: BLE001 - kept, reported to the parent
                if self.error is None:
                    self.error = exc
            pos += size
        return data[pos:]

    def _drop(self, label: str) -> None:
        _count(self.drops, label, time.monotonic_ns())

    def _record(self, kind: int, detail: int, data: bytes, pos: int, size: int) -> None:
        if kind == KIND_SIGNALS:
            _, _, _, k, wall, c0, m = _SIG.unpack_from(data, pos)
            if self.error is not None or self.rec is None:
                if c0 == 0:
                    self._drop("after_error" if self.error is not None else "signals")
                return
            values = np.frombuffer(data, dtype=np.float64, count=m, offset=pos + _SIG.size)
            if c0 == 0 and m == self.n:
                self.rec.tick(k, k * self.h, values, wall)
                return
            if c0 == 0:
                self._row = (k, wall, np.empty(self.n), 0)
            row = self._row
            if row is None or row[0] != k or row[3] != c0:
                self._row = None  # a part was dropped (the parent counted the row)
                return
            row[2][c0:c0 + m] = values
            self._row = (k, wall, row[2], c0 + m)
            if c0 + m == self.n:
                self._row = None
                self.rec.tick(k, k * self.h, row[2], wall)
        elif kind in (KIND_CAN, KIND_SERIAL):
            topic = "/hil/can" if kind == KIND_CAN else "/hil/serial"
            if self.error is not None or self.rec is None:
                self._drop("after_error" if self.error is not None else topic)
                return
            if kind == KIND_CAN:
                _, _, d, can_id, t_ns = _CAN.unpack_from(data, pos)
                msg = {"dir": _DIR_NAME[d], "id": can_id}
                raw = data[pos + _CAN.size:pos + size]
            else:
                _, _, d, t_ns = _SER.unpack_from(data, pos)
                msg = {"dir": _DIR_NAME[d]}
                raw = data[pos + _SER.size:pos + size]
            msg["data"] = base64.b64encode(raw).decode()  # a string, as the schema has always said
            self.rec.write(topic, max(0, t_ns - self.mono0_ns), msg)
        elif kind == KIND_CALL:
            _, _, flags, call_id = _CALL.unpack_from(data, pos)
            parts = self._calls.setdefault(call_id, [])
            parts.append(data[pos + _CALL.size:pos + size])
            if flags & _MORE:
                return
            del self._calls[call_id]
            method, args = pickle.loads(b"".join(parts))
            self._call(call_id, method, args, bool(flags & _WANT_REPLY))

    def _call(self, call_id: int, method: str, args: tuple, want_reply: bool) -> None:
        value = None
        if method == "close":
            self.closed = True
        if self.error is None or method == "close":
            try:
                value = self._run(method, args)
            except Exception as exc:  # noqa: BLE001 - reported to the parent
                if self.error is None:
                    self.error = exc
        elif not want_reply:
            self._drop(_CALL_LABEL.get(method, method))
        if want_reply:
            self._reply({"id": call_id, "value": value, "stats": self._stats(),
                         "error": _error_info(self.error) if self.error is not None else None})

    def _run(self, method: str, args: tuple):
        rec = self.rec
        if method == "open":
            from bench.recording.recorder import Recorder

            path, kwargs, self.mono0_ns, wall0 = args
            self.rec = Recorder(path, **kwargs)
            self.rec.wall0_ns = wall0  # the session's origin, not this process's start
        elif method == "start":
            master = args[0].rebuild()
            self.n, self.h = master.Y.size, master.h
            rec.start(master)
            self.started = True
        elif method == "finish":
            self.finished = True
            rec.finish(args[0])
        elif method == "event":
            t_s, kind, fields = args
            rec.event(t_s, kind, **fields)
        elif method == "write":
            topic, t_ns, msg = args
            rec.write(topic, t_ns, msg)
        elif method == "timing":
            self._timing(*args)
        elif method == "metrics":
            rec.metrics(*args)
        elif method == "close":
            if rec is not None:
                rec.close()
        elif method != "sync":
            raise ValueError(f"writer process: unknown call {method!r}")
        return None

    def _timing(self, t0_ns: int, period_ns: int, lateness, exec_ns, missed, summary: dict, t_end_ns: int):
        """``/hil/timing/period`` per period and the ``/hil/timing`` summary (HIL sessions)."""
        n = len(lateness)
        write = self.rec.write
        for j in range(n):
            write("/hil/timing/period", t0_ns + j * period_ns + int(lateness[j]),
                  {"period": j, "lateness_us": float(lateness[j]) / 1e3,
                   "exec_us": float(exec_ns[j]) / 1e3 if j < n - 1 else None, "missed": bool(missed[j])})
        write("/hil/timing", t_end_ns, summary)

    def _stats(self) -> dict:
        rec = self.rec
        return {"drops": self.drops, "records": self.records, "high_water_bytes": self.high_water,
                "chunks": rec.chunk_count if rec is not None else 0,
                "messages": rec.message_count if rec is not None else 0}

    def _reply(self, reply: dict) -> None:
        payload = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
        data = _REPLY.pack(len(payload)) + payload
        try:
            while data:
                data = data[os.write(self.reply_fd, data):]
        except OSError:
            pass  # the parent is gone: the data pipe reports it

    def _parent_gone(self) -> None:
        """End-of-file without a close: the parent died.  Finish the log (it stays complete)."""
        rec = self.rec
        if rec is None or self.error is not None:
            return
        try:
            if self.started and not self.finished:
                rec.finish(None)
            rec.event((time.monotonic_ns() - self.mono0_ns) * 1e-9, "writer_stop", reason="parent_gone")
            rec.close()
        except Exception:  # noqa: BLE001 - nobody is left to tell
            pass


def main(argv=None) -> int:
    """``python -m bench.recording.writer_process --data-fd R --reply-fd W`` (started by
    :class:`RecordingProcess`, not by users)."""
    ap = argparse.ArgumentParser(prog="bench.recording.writer_process")
    ap.add_argument("--data-fd", type=int, required=True)
    ap.add_argument("--reply-fd", type=int, required=True)
    ap.add_argument("--buffer-bytes", type=int, default=BUFFER_BYTES)
    ap.add_argument("--priority", type=int)
    args = ap.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the bench ends the session, then the log
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a file size limit is an EFBIG error, not death
    if hasattr(os, "sched_setscheduler"):  # started from a real-time thread: not for the set-up
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    w = _Writer(args.data_fd, args.reply_fd, buffer_bytes=args.buffer_bytes, priority=args.priority)
    w.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
