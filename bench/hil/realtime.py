"""Real-time pacing of the master: absolute deadlines on a monotonic ns clock.

:class:`RealtimePacer` is the ``pacer(k, t)`` hook of :meth:`bench.cosim.master.Master.run`: at the
start of every tick it waits for the tick's absolute deadline ``t0 + k*period`` (never "sleep one
period", which accumulates the loop's own run time as drift), sleeping until ``spin_s`` before the
deadline and then spinning on :func:`time.monotonic_ns` for the last stretch, because a sleep
wakes up tens of microseconds late::

    pacer = RealtimePacer(1e-3)                   # 1 kHz
    Master(system).run(60.0, pacer=pacer)
    print(pacer.stats().line())                   # misses, lateness p50/p99/max, worst period

Accounting (the timing rule):

* *lateness* of period k = actual start - deadline (>= 0);
* *execution time* of period k = end of its work (the start of the next wait) - its start;
* a **miss** is a period that starts later than its deadline by more than the tolerance
  (:data:`MISS_TOLERANCE` = half a period by default), whatever the cause (the previous period's
  work ran past the deadline, or the host woke the loop late), as NI VeriStand and Simulink
  Real-Time count late starts.  The first ``grace`` periods (start-up: first frames, caches)
  are counted apart (``grace_misses``), not hidden.  The loop does not skip periods: after a
  miss the following deadlines stay on the original grid, so the loop catches up, and the
  periods it catches up with count as misses too while they start more than the tolerance late.
  Execution times (p50/p99/max) tell whether the loop's own work was the cause.
* the summary names the worst period (its index, time and lateness).

Decisions
---------
Half a period as the tolerance: a period starting later than that delivers its command nearer
to the next period's deadline than to its own, i.e. a sample-and-hold slot was lost; lateness
below it is jitter, reported as p50/p99/max.  Per-period lateness is kept in preallocated arrays
(no allocation in the loop) and recorded after the run.

The garbage collector is disabled while the loop runs (a gen-2 collection takes milliseconds)
and collected once before it starts, unless the caller holds it off already (:class:`GcHold`).
Real-time scheduling (SCHED_FIFO) and CPU affinity are requested when permitted; when not (no
CAP_SYS_NICE, a container), :attr:`RealtimePacer.notes` says so and the loop runs at normal
priority.
"""

from __future__ import annotations

import gc
import os
import time
from dataclasses import dataclass, field

import numpy as np

#: a period starting later than this fraction of a period after its deadline is a miss
MISS_TOLERANCE = 0.5


@dataclass
class TimingStats:
    """Per-session timing summary (times in microseconds unless named otherwise)."""

    rate_hz: float
    periods: int
    misses: int
    miss_tolerance_us: float
    grace: int
    grace_misses: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float
    worst_period: int
    worst_period_t_s: float
    exec_p50_us: float
    exec_p99_us: float
    exec_max_us: float
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """Plain JSON types (the ``/hil/timing`` message and ``--json``)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @property
    def miss_pct(self) -> float:
        """Misses as a percentage of the periods after the grace periods [%]."""
        counted = self.periods - min(self.grace, self.periods)
        return 100.0 * self.misses / counted if counted else 0.0

    def line(self) -> str:
        """The one-line summary ``bench hil`` prints."""
        return (f"{self.rate_hz:g} Hz, {self.periods} periods: misses {self.misses} ({self.miss_pct:.2f} %, "
                f"start > {self.miss_tolerance_us:.0f} us late), "
                f"lateness p50 {self.lateness_p50_us:.0f} us, p99 {self.lateness_p99_us:.0f} us, "
                f"max {self.lateness_max_us:.0f} us (period {self.worst_period}, "
                f"t = {self.worst_period_t_s:.3f} s); execution p99 {self.exec_p99_us:.0f} us; "
                f"first {self.grace} periods apart ({self.grace_misses} missed)")


def try_realtime(priority: int = 50, cpu: int | None = None) -> list[str]:
    """Request SCHED_FIFO ``priority`` and pin to ``cpu`` for the calling thread; return notes on
    what was not permitted.  :func:`restore_scheduling` undoes it."""
    notes = []
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, OSError) as exc:
            notes.append(f"real-time priority SCHED_FIFO {priority} not permitted ({exc.strerror or exc}); "
                         "running at normal priority (grant CAP_SYS_NICE or an rtprio limit for "
                         "better jitter)")
    else:
        notes.append("real-time scheduling not available on this OS")
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except (PermissionError, OSError, AttributeError) as exc:
            notes.append(f"CPU affinity to core {cpu} not set ({exc})")
    return notes


def current_scheduling():
    """(policy, priority, affinity) of the calling thread, to restore after the loop."""
    try:
        return (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None


def restore_scheduling(saved) -> None:
    """Restore what :func:`current_scheduling` saved (quietly when not permitted)."""
    if saved is None:
        return
    policy, prio, cpus = saved
    try:
        os.sched_setscheduler(0, policy, os.sched_param(prio))
        os.sched_setaffinity(0, cpus)
    except (PermissionError, OSError):
        pass


class GcHold:
    """The cyclic garbage collector held off for the length of a HIL session.

    A collection holds the GIL for its whole length (100-300 ms once the case's controller stack
    is loaded), which would stall the threads that keep the ESCs fed and the IMU read.
    :meth:`hold` collects once and freezes what exists (later collections would not rescan it),
    then disables the collector; :meth:`release` undoes both.  Memory held by reference cycles
    created during the session is freed after it.
    """

    def __init__(self):
        self.active = False
        self._was_enabled = False

    def hold(self) -> None:
        """Collect once, freeze what exists and disable the collector (idempotent)."""
        if self.active:
            return
        self.active = True
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()

    def release(self) -> None:
        """Unfreeze and re-enable the collector if it was enabled (idempotent)."""
        if not self.active:
            return
        self.active = False
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()


class RealtimePacer:
    """Wait for absolute deadlines; record lateness, misses and execution time per period.

    Parameters
    ----------
    period_s : float
        Loop period [s] (one master tick of a HIL session).
    spin_s : float
        Spin (busy-wait) this long before each deadline [s]; default 200 us (ours).
    grace : int
        Periods at the start counted apart from the misses (start-up).
    miss_tolerance : float
        A start later than this fraction of the period after its deadline is a miss.
    max_periods : int
        Preallocated length of the timing arrays (no allocation in the loop).
    every : int
        Pace only every ``every``-th master tick (HIL loop rate below the master rate).
    clock, sleep : callable
        ``clock() -> ns`` and ``sleep(seconds)`` (default the monotonic clock and time.sleep;
        tests give a fake pair).
    """

    def __init__(self, period_s: float, *, spin_s: float = 200e-6, grace: int = 10,
                 miss_tolerance: float = MISS_TOLERANCE, max_periods: int = 1_000_000, every: int = 1,
                 realtime: bool = True, cpu: int | None = None, clock=time.monotonic_ns, sleep=time.sleep):
        if not period_s > 0:
            raise ValueError(f"real-time period: expected > 0 s, got {period_s!r}")
        self.period_ns = int(round(period_s * 1e9))
        self.spin_ns = int(spin_s * 1e9)
        self.grace = int(grace)
        self.tolerance_ns = int(miss_tolerance * self.period_ns)
        self.every = int(every)
        self.realtime = realtime
        self.cpu = cpu
        self.clock = clock
        self.sleep = sleep
        self.lateness = np.zeros(max_periods, dtype=np.int64)
        self.exec_ns = np.zeros(max_periods, dtype=np.int64)
        self.missed = np.zeros(max_periods, dtype=bool)
        self.n = 0
        self.t0_ns: int | None = None
        self._k0 = 0
        self._last_start = 0
        self.notes: list[str] = []
        self._gc_was_enabled = False
        self._prepared = False
        self._saved_sched = None

    def prepare(self) -> None:
        """One full collection, then the GC off (idempotent; nothing when the caller holds it off).

        Call it before the loop's blocks are initialised: a collection can hold the GIL for tens
        of milliseconds, which the I/O thread (and the IMU staleness watchdog) would feel.
        """
        if self._prepared:
            return
        self._prepared = True
        self._gc_was_enabled = gc.isenabled()
        if self._gc_was_enabled:
            gc.collect()
            gc.disable()

    def start(self, t0_ns: int | None = None) -> None:
        """Real-time priority (when permitted), then arm the clock: deadline of period j is
        ``t0_ns + j*period`` (default: one period from now).

        Priority is raised here, at the first tick, not in :meth:`prepare`: building a system
        (controller design) at SCHED_FIFO would starve the devices' threads and processes.
        """
        self.prepare()
        self._saved_sched = current_scheduling()
        if self.realtime:
            self.notes = try_realtime(cpu=self.cpu)
        self.t0_ns = self.clock() + self.period_ns if t0_ns is None else t0_ns

    def stop(self) -> None:
        """Re-enable the garbage collector and restore the thread's scheduling (idempotent)."""
        restore_scheduling(self._saved_sched)
        self._saved_sched = None
        self._prepared = False
        if self._gc_was_enabled:
            gc.enable()
            self._gc_was_enabled = False

    def __call__(self, k: int, t: float) -> None:
        if k % self.every:
            return
        if self.t0_ns is None:
            self.start()
            self._k0 = k // self.every
        clock = self.clock
        j = k // self.every - self._k0
        now = clock()
        i = self.n
        if i > 0 and i <= self.exec_ns.size:
            self.exec_ns[i - 1] = now - self._last_start
        deadline = self.t0_ns + j * self.period_ns
        if now < deadline:
            if deadline - now > self.spin_ns:
                self.sleep((deadline - now - self.spin_ns) * 1e-9)
            while clock() < deadline:
                pass
            now = clock()
        late = now - deadline
        if i < self.lateness.size:
            self.lateness[i] = late
            self.missed[i] = late > self.tolerance_ns
        self.n = i + 1
        self._last_start = now

    def current_lateness_ns(self) -> int:
        """Lateness [ns] of the period in progress (0 before the first)."""
        i = self.n - 1
        return int(self.lateness[i]) if 0 <= i < self.lateness.size else 0

    # -- results -----------------------------------------------------------------------------
    def stats(self, rate_hz: float | None = None) -> TimingStats:
        """The :class:`TimingStats` of the periods run so far (``rate_hz`` for the summary line)."""
        n = min(self.n, self.lateness.size)
        late = self.lateness[:n] / 1e3
        # the last period's execution time is not closed by a following tick
        ex = self.exec_ns[:max(n - 1, 0)] / 1e3
        g = min(self.grace, n)
        worst = int(np.argmax(self.lateness[:n])) if n else 0

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else 0.0

        return TimingStats(
            rate_hz=rate_hz if rate_hz is not None else 1e9 / self.period_ns, periods=n,
            misses=int(self.missed[g:n].sum()), miss_tolerance_us=self.tolerance_ns / 1e3, grace=self.grace,
            grace_misses=int(self.missed[:g].sum()),
            lateness_p50_us=pct(late, 50), lateness_p99_us=pct(late, 99),
            lateness_max_us=float(late.max()) if n else 0.0,
            worst_period=worst, worst_period_t_s=worst * self.period_ns * 1e-9,
            exec_p50_us=pct(ex, 50), exec_p99_us=pct(ex, 99),
            exec_max_us=float(ex.max()) if ex.size else 0.0, notes=list(self.notes))
