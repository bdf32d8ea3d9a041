"""The real-time pacer's accounting (a late start is a miss), checked with a fake clock
and a fake sleep (no timing asserted)."""

import gc

import pytest

from bench.hil.realtime import RealtimePacer


class FakeClock:
    """A clock [ns] and a sleep that advances it, oversleeping by ``oversleep_ns[k]`` once per call k."""

    def __init__(self, oversleep_ns=None):
        self.now = 0
        self.oversleep_ns = dict(oversleep_ns or {})
        self.sleeps = 0

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.now += int(seconds * 1e9) + self.oversleep_ns.get(self.sleeps, 0)
        self.sleeps += 1


def _pacer(period_s, clock, **kw):
    pacer = RealtimePacer(period_s, realtime=False, clock=clock, sleep=clock.sleep, spin_s=0.0, **kw)
    pacer.start(t0_ns=0)
    return pacer


def test_a_period_that_overslept_is_a_miss_not_hidden_as_no_overrun():
    # a reported 10 ms loop: "max 40824 us, overruns 0" -- period 12 woke 40.8 ms late
    clock = FakeClock(oversleep_ns={11: 40_824_000})
    pacer = _pacer(10e-3, clock, max_periods=50)
    for k in range(20):
        pacer(k, k * 1e-2)
        clock.now += 1_000_000  # 1 ms of work
    pacer.stop()
    s = pacer.stats()
    # period 12 starts 40.8 ms late; the loop catches up on the grid: 13, 14, 15 start 31.8,
    # 22.8, 13.8 ms late (misses too), 16 starts 4.8 ms late (within the 5 ms tolerance: jitter)
    assert [round(x / 1e5) / 10 for x in pacer.lateness[12:17]] == [40.8, 31.8, 22.8, 13.8, 4.8]
    assert pacer.missed[:20].tolist() == [k in (12, 13, 14, 15) for k in range(20)]
    assert s.misses == 4 and s.worst_period == 12 and s.miss_tolerance_us == 5000
    assert s.lateness_max_us == pytest.approx(40824, abs=1) and s.worst_period_t_s == pytest.approx(0.12)
    assert "misses 4" in s.line() and "(period 12, t = 0.120 s)" in s.line()


def test_a_period_whose_predecessor_ran_long_is_a_miss_when_it_starts_past_the_tolerance():
    clock = FakeClock()
    pacer = _pacer(1e-3, clock, grace=2, max_periods=100)
    work_ns = [100_000, 2_500_000, 100_000, 100_000, 100_000, 1_200_000, 100_000]
    for k, w in enumerate(work_ns):
        pacer(k, k * 1e-3)  # early: the pacer sleeps to the deadline; late: starts at once
        clock.now += w
    pacer.stop()
    s = pacer.stats()
    # period 1 ran 2.5 ms: periods 2 and 3 start 1.5 and 0.6 ms late (> 0.5 ms: misses);
    # period 5 ran 1.2 ms: period 6 starts 0.2 ms late (jitter, within the tolerance)
    assert pacer.lateness[2] == 1_500_000 and pacer.lateness[3] == 600_000 and pacer.lateness[6] == 200_000
    assert pacer.missed[:7].tolist() == [False, False, True, True, False, False, False]
    assert s.misses == 2 and s.periods == 7 and s.lateness_max_us == 1500.0 and s.exec_max_us == 2500.0
    assert gc.isenabled()


def test_start_up_misses_are_counted_apart_not_hidden():
    clock = FakeClock()
    pacer = _pacer(1e-3, clock, grace=5, max_periods=10)
    clock.now = 3_500_000  # the first ticks start very late (imports, first frames)
    for k in range(4):
        pacer(k, k * 1e-3)
    pacer.stop()
    s = pacer.stats()
    assert s.misses == 0 and s.grace_misses == 3 and pacer.lateness[0] == 3_500_000
    assert "(3 missed)" in s.line()


def test_the_tolerance_is_the_boundary():
    clock = FakeClock(oversleep_ns={0: 500_000, 1: 500_001})
    pacer = _pacer(1e-3, clock, grace=0, max_periods=10)
    for k in range(3):
        pacer(k, k * 1e-3)
    assert pacer.lateness[1] == 500_000 and pacer.lateness[2] == 500_001
    clock2 = FakeClock(oversleep_ns={0: 499_999})
    p2 = _pacer(1e-3, clock2, grace=0, max_periods=10)
    p2(0, 0.0)
    p2(1, 1e-3)
    assert not p2.missed[1] and not pacer.missed[1] and pacer.missed[2]  # "more than" the tolerance


def test_every_paces_a_subrate():
    clock = FakeClock()
    pacer = _pacer(10e-3, clock, every=10, max_periods=10)
    for k in range(0, 31):
        pacer(k, k * 1e-3)
    pacer.stop()
    assert pacer.n == 4
