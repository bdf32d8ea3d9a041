"""Recording off the loop thread.  The writer runs queued calls in order, never makes
a producer wait, counts what it had to drop, and surfaces its own failure; a HIL session reports
drops in its result and its MCAP."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from bench.errors import DataError
from bench.recording.background import BackgroundRecorder, BackgroundWriter
from bench.recording.reader import Log
from bench.recording.recorder import Recorder

pytestmark = pytest.mark.timeout(120)


def test_calls_run_in_order_on_the_writer_thread():
    w = BackgroundWriter(capacity=1000)
    seen, threads = [], set()

    def rec(i):
        seen.append(i)
        threads.add(threading.current_thread().name)

    for i in range(500):
        assert w.submit(rec, i)
    assert w.call(lambda: len(seen)) == 500  # a call runs after everything queued before it
    w.close()
    assert seen == list(range(500)) and threads == {"bench-writer"} and w.dropped == 0


def test_a_full_queue_drops_and_counts_and_never_blocks_the_producer():
    w = BackgroundWriter(capacity=10)
    release = threading.Event()
    w.submit(release.wait, 10)  # the writer is busy with this one
    time.sleep(0.05)
    t0 = time.perf_counter()
    accepted = [w.submit(lambda: None, label="/hil/can") for _ in range(100)]
    elapsed = time.perf_counter() - t0
    release.set()
    w.close()
    assert sum(accepted) == 10 and w.drops["/hil/can"]["count"] == 90 and w.dropped == 90
    assert w.drops["/hil/can"]["first_ns"] <= w.drops["/hil/can"]["last_ns"]
    assert elapsed < 1.0  # (not a timing assertion: a blocked producer would wait 10 s)


def test_a_failing_call_stops_the_writer_and_is_raised_at_close():
    w = BackgroundWriter(capacity=100)

    def fail():
        raise DataError("disk full")

    w.submit(fail)
    w.submit(lambda: None)
    time.sleep(0.1)
    assert not w.submit(lambda: None)  # after the error nothing more is accepted ...
    with pytest.raises(DataError, match="disk full"):
        w.close()
    assert w.drops["after_error"]["count"] >= 1  # ... and what was lost is counted


def test_the_gate_holds_the_writer_while_the_loop_works():
    w = BackgroundWriter(capacity=100)
    w.gate_timeout_s = 5.0
    busy = {"idle": False}
    w.gate = lambda: busy["idle"]
    done = []
    w.submit(done.append, 1)
    time.sleep(0.1)
    assert done == []  # the loop is working: the writer waits
    busy["idle"] = True
    w.flush()
    assert done == [1]
    w.close()


def test_a_background_recorder_records_every_tick_with_its_wall_time(tmp_path):
    from bench.cosim.master import Master
    from bench.cosim.registry import make_block
    from bench.cosim.system import System

    s = System(step_s=0.01)
    s.add(make_block("step", "ref", {"time_s": 0.05, "final": 1.0}))
    rec = Recorder(tmp_path / "bg.mcap", wall_clock=True, chunk_s=0.05)
    w = BackgroundWriter()
    wall0 = time.time_ns()
    Master(s).run(0.3, observers=[BackgroundRecorder(rec, w)])
    w.close()
    rec.close()
    log = Log(tmp_path / "bg.mcap")
    lt, msgs = log.messages("/ref")
    assert [m["tick"] for m in msgs] == list(range(31))
    assert np.all(np.diff(lt) >= 0) and wall0 <= lt[0] <= time.time_ns()


def test_a_session_whose_recording_queue_overflows_reports_the_drops(tmp_path, monkeypatch):
    from hil_helpers import write_case

    import bench.hil.session as session
    from bench.hil.loops import pd_roll_system

    # a slow disk: every raw message takes the writer 5 ms, and its queue holds 40 of them
    slow_write = Recorder.write

    def write(self, *args, **kwargs):
        time.sleep(0.005)
        return slow_write(self, *args, **kwargs)

    monkeypatch.setattr(Recorder, "write", write)
    monkeypatch.setattr(session, "RECORD_QUEUE_ITEMS", 40)
    case = write_case(tmp_path / "drops.yaml", {"rate_hz": 100, "emulated": {"log": "rig.jsonl"}},
                      duration_s=1.5, name="hil_drops")
    out = session.run_session(case, arm=False, log=lambda m: None,
                              system_factory=lambda b: pd_roll_system(b, rate_hz=100.0))
    rec = out.recording
    assert rec["dropped"] > 0 and rec["queue_capacity"] == 40
    assert sum(d["count"] for d in rec["dropped_by_topic"].values()) == rec["dropped"]
    assert any(n.startswith(f"recording: {rec['dropped']} messages dropped") for n in out.notes)
    # the log says so itself: the session's metrics record carries the same counts
    metrics = Log(out.record).metrics()
    assert metrics["hil"]["recording"]["dropped"] == rec["dropped"]
