"""Recording off a real-time thread: a bounded queue of calls run by one writer thread.

A real-time loop (a HIL session) must never wait for the recorder: encoding and compressing a
chunk takes milliseconds, longer than a 1 kHz period.  :class:`BackgroundWriter` runs queued
calls on its own thread, in order; :class:`BackgroundRecorder` puts a
:class:`~bench.recording.recorder.Recorder` behind one, as an observer of the master::

    rec = Recorder("logs/hil.mcap", wall_clock=True)
    writer = BackgroundWriter()
    observer = BackgroundRecorder(rec, writer)            # the loop only copies Y and queues it
    writer.submit(rec.write, "/hil/can", t_ns, msg, label="/hil/can")   # any thread
    master.run(10.0, observers=[observer], pacer=pacer)
    writer.close()                                         # drains the queue, then stops
    rec.close()

Parameters of the queue are in :class:`BackgroundWriter`.  Once a writer runs, every call to its
recorder goes through it (the recorder is not thread-safe).

Decisions
---------
* **Never block the producer, never lose data silently.**  :meth:`BackgroundWriter.submit` does
  not wait: when the queue is full the item is dropped and counted per label, with the first and
  last time dropped (:attr:`BackgroundWriter.drops`); the owner reports them.  A blocking
  :meth:`BackgroundWriter.call` is for threads that may wait (set-up, the end of a session).
* **A deque polled every 2 ms, no condition variable**: appending to a ``collections.deque`` is
  atomic, so the producer pays one append (~0.1 us) and no lock or wake-up; the writer's latency
  is irrelevant as long as it keeps up.
* **A failing call stops the writer** (disk full, I/O error): the error is kept
  (:attr:`BackgroundWriter.error`), every later item is counted as dropped under
  ``"after_error"``, and :meth:`BackgroundWriter.close` raises it, so the owner ends with one line.
"""

from __future__ import annotations

import threading
import time
from collections import deque

from bench.cosim.master import Observer

#: queue capacity [items] by default
DEFAULT_CAPACITY = 20_000


class BackgroundWriter:
    """One writer thread running queued calls in order.

    Parameters
    ----------
    capacity : int
        Largest number of queued items; beyond it :meth:`submit` drops (and counts).
    poll_s : float
        How long the idle writer sleeps before looking at the queue again [s].
    name : str
        Thread name.
    thread_init : callable, optional
        Run first on the writer thread (a real-time session gives it a real-time priority below
        its loop's: a writer preempted by other processes while it holds the GIL would hold up
        the loop).

    Attributes
    ----------
    gate : callable() -> bool, or None
        When given, the writer starts an item only while it returns True (a real-time loop's idle
        time: ``lambda: pacer.idle``, :attr:`bench.hil.realtime.RealtimePacer.idle`), looking
        again every 0.2 ms and at most :attr:`gate_timeout_s` long, so it does not take the GIL
        while the loop works.
    """

    def __init__(self, capacity: int = DEFAULT_CAPACITY, *, poll_s: float = 0.002, name: str = "bench-writer",
                 thread_init=None):
        self.capacity = int(capacity)
        self._thread_init = thread_init
        self.gate = None
        self.gate_timeout_s = 0.05
        #: what ``thread_init`` returned (e.g. notes on a priority not granted)
        self.thread_notes = None
        self.poll_s = float(poll_s)
        self._q: deque = deque()
        self._stop = threading.Event()
        #: label -> {"count", "first_ns", "last_ns"} of the items dropped (monotonic clock [ns])
        self.drops: dict[str, dict] = {}
        #: the exception a queued call raised (the writer stopped running calls then)
        self.error: BaseException | None = None
        #: most items queued at once
        self.high_water = 0
        self.done = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # -- producers -----------------------------------------------------------------------------
    def submit(self, fn, *args, label: str = "data", **kwargs) -> bool:
        """Queue ``fn(*args, **kwargs)``; never waits.  False: dropped (queue full, or the writer
        stopped after an error), counted under ``label``."""
        q = self._q
        n = len(q)
        if n >= self.capacity or self.error is not None or self._stop.is_set():
            self._drop("after_error" if self.error is not None else label)
            return False
        q.append((fn, args, kwargs, None))
        if n >= self.high_water:
            self.high_water = n + 1
        return True

    def call(self, fn, *args, timeout: float = 30.0, **kwargs):
        """Run ``fn(*args, **kwargs)`` on the writer after what is queued, wait for it and return
        its result (its exception is raised here).  For threads that may wait."""
        if threading.current_thread() is self._thread:
            return fn(*args, **kwargs)
        deadline = time.monotonic() + timeout
        while len(self._q) >= self.capacity and time.monotonic() < deadline:
            time.sleep(self.poll_s)
        self._raise_if_failed()
        item = _Call(fn, args, kwargs)
        self._q.append((item.run, (), {}, item))
        if not item.done.wait(max(0.0, deadline - time.monotonic())):
            raise TimeoutError(f"recording: the writer did not run a call within {timeout:g} s")
        if item.error is not None:
            raise item.error
        return item.value

    def flush(self, timeout: float = 30.0) -> None:
        """Wait until everything queued so far has run."""
        self.call(lambda: None, timeout=timeout)

    def close(self, timeout: float = 30.0) -> None:
        """Run what is queued, stop the thread; raise the error a call raised, if any."""
        if self._thread.is_alive():
            try:
                self.flush(timeout)
            finally:
                self._stop.set()
                self._thread.join(timeout)
        self._raise_if_failed()

    def _raise_if_failed(self) -> None:
        if self.error is not None:
            raise self.error

    def _drop(self, label: str) -> None:
        now = time.monotonic_ns()
        d = self.drops.get(label)
        if d is None:
            self.drops[label] = {"count": 1, "first_ns": now, "last_ns": now}
        else:
            d["count"] += 1
            d["last_ns"] = now

    @property
    def dropped(self) -> int:
        """Items dropped in all."""
        return sum(d["count"] for d in self.drops.values())

    # -- the writer thread ----------------------------------------------------------------------
    def _run(self) -> None:
        if self._thread_init is not None:
            self.thread_notes = self._thread_init()
        q = self._q
        while not self._stop.is_set() or q:
            if not q:
                time.sleep(self.poll_s)
                continue
            gate = self.gate
            if gate is not None and not gate():
                t_end = time.monotonic() + self.gate_timeout_s
                while not gate() and time.monotonic() < t_end:
                    time.sleep(0.0002)
            fn, args, kwargs, waiting = q.popleft()
            if self.error is not None:
                if waiting is not None:
                    waiting.abort(self.error)  # the caller gets the error, nothing more runs
                else:
                    self._drop("after_error")
                continue
            try:
                fn(*args, **kwargs)
                self.done += 1
            except BaseException as exc:  # noqa: BLE001 - kept, raised by close()
                self.error = exc


class _Call:
    """A queued :meth:`BackgroundWriter.call`: runs once, hands back its value or error."""

    def __init__(self, fn, args, kwargs):
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self.value = self.error = None
        self.done = threading.Event()

    def run(self) -> None:
        try:
            self.value = self.fn(*self.args, **self.kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, not the writer
            self.error = exc
        finally:
            self.done.set()

    def abort(self, error: BaseException) -> None:
        self.error = error
        self.done.set()


class BackgroundRecorder(Observer):
    """A :class:`~bench.recording.recorder.Recorder` as an observer whose work runs on a writer.

    The loop thread copies the signal buffer and queues it with the wall-clock time of the tick
    (``Recorder.tick(..., wall_ns=...)``); set-up waits for the writer, the end of the run does
    not (the owner closes the writer afterwards).

    Parameters
    ----------
    recorder : Recorder
    writer : BackgroundWriter
    """

    def __init__(self, recorder, writer: BackgroundWriter):
        self.recorder = recorder
        self.writer = writer

    def start(self, master) -> None:
        self.writer.call(self.recorder.start, master)

    def tick(self, k: int, t: float, Y) -> None:
        self.writer.submit(self.recorder.tick, k, t, Y.copy(), time.time_ns(), label="signals")

    def finish(self, result) -> None:
        # queued, not waited for: the master calls this before its blocks' terminate(), and the
        # HIL bridge's terminate() sends the zero command that must not wait for the writer
        self.writer.submit(self.recorder.finish, result, label="finish")
