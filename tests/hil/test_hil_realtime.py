"""The real-time pacer's accounting, checked with a fake clock (no timing asserted)."""

import gc

from bench.hil.realtime import RealtimePacer


class FakeClock:
    def __init__(self):
        self.now = 0

    def __call__(self):
        return self.now


def test_overrun_counts_only_periods_started_late_after_grace():
    clock = FakeClock()
    pacer = RealtimePacer(1e-3, grace=2, realtime=False, clock=clock, max_periods=100)
    pacer.start(t0_ns=0)
    work_ns = [100_000, 2_500_000, 100_000, 100_000, 100_000, 1_200_000, 100_000]
    for k, w in enumerate(work_ns):
        # the fake clock jumps to the deadline when the tick is early (no sleep), then works w ns
        if clock.now < k * 1_000_000:
            clock.now = k * 1_000_000
        pacer(k, k * 1e-3)
        clock.now += w
    pacer.stop()
    s = pacer.stats()
    # period 1 ran 2.5 ms: periods 2 and 3 start late (overruns); period 5 ran 1.2 ms: period 6 late
    assert pacer.overrun[:7].tolist() == [False, False, True, True, False, False, True]
    assert s.overruns == 3 and s.periods == 7
    assert pacer.lateness[2] == 1_500_000 and pacer.lateness[3] == 600_000
    assert s.lateness_max_us == 1500.0
    assert gc.isenabled()


def test_grace_hides_startup_overruns():
    clock = FakeClock()
    pacer = RealtimePacer(1e-3, grace=5, realtime=False, clock=clock, max_periods=10)
    pacer.start(t0_ns=0)
    clock.now = 3_500_000  # the first ticks start very late (imports, first frames)
    for k in range(4):
        pacer(k, k * 1e-3)
    pacer.stop()
    assert pacer.stats().overruns == 0 and pacer.lateness[0] == 3_500_000


def test_every_paces_a_subrate():
    clock = FakeClock()
    pacer = RealtimePacer(10e-3, realtime=False, clock=clock, every=10, max_periods=10)
    pacer.start(t0_ns=0)
    for k in range(0, 31):
        if k % 10 == 0:
            clock.now = (k // 10) * 10_000_000
        pacer(k, k * 1e-3)
    pacer.stop()
    assert pacer.n == 4
