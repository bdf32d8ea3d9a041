"""Recording from a writer process (bench.recording.writer_process).  What a run sends comes
through the child process complete and in order and reads back (with the ``mcap`` library) as
the in-process recorder writes it; the producers never wait; what a full pipe cost is counted per
topic with its time range; a failing, killed or orphaned writer gives one line, never a hang."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hil_helpers import PY, ROOT, process_gone, read_rig_log, retry_if_starved, wait_for, write_case
from mcap.reader import make_reader

from bench.cosim.block import Block, ports
from bench.cosim.master import Master
from bench.cosim.registry import make_block
from bench.cosim.system import System
from bench.errors import BenchError
from bench.recording.mcapfile import RecordingError
from bench.recording.reader import Log
from bench.recording.recorder import Recorder
from bench.recording.writer_process import RecordingProcess

pytestmark = pytest.mark.timeout(120)


class _Wide(Block):
    """600 outputs: a row wider than one pipe record (507 signals) goes as column ranges."""

    outputs = ports(*[(f"y{i}", "1") for i in range(600)])

    def output(self, t):
        self.y[:] = np.arange(600.0) + t

    def step(self, t, h):
        pass


def _system():
    s = System(step_s=0.01)
    s.add(make_block("step", "ref", {"time_s": 0.05, "final": 1.0}))
    s.add(make_block("gain", "g", {"k": 2.0}))
    s.add(_Wide("wide"))
    s.connect("ref.y", "g.u")
    return s


def _mcap(path):
    """(topic, schema name, schema, channel metadata, log time, payload) of every message, read
    by the mcap library, and whether the file has its summary (a complete MCAP)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        complete = reader.get_summary() is not None
        msgs = [(ch.topic, sch.name, sch.data, tuple(sorted(ch.metadata.items())), m.log_time, m.data)
                for sch, ch, m in reader.iter_messages(log_time_order=False)]
    return msgs, complete


def _messages(path, topic):
    return [json.loads(m[5]) for m in _mcap(path)[0] if m[0] == topic]


def test_a_run_through_the_writer_process_is_the_log_the_recorder_writes(tmp_path):
    meta = {"case": "x", "git_revision": "r"}
    rp = RecordingProcess(tmp_path / "child.mcap", metadata=meta, chunk_s=0.05)
    assert rp.pid != os.getpid()
    rp.event(0.02, "hello", n=1)
    rp.can_frame("tx", rp.mono0_ns + 5000, 0x123, b"\x01\x02")
    rp.serial_bytes("rx", rp.mono0_ns + 7000, b"\xbb\x02\x10\x20")
    Master(_system()).run(0.3, observers=[rp.observer()])
    rp.call("metrics", {"verdict": "pass"})
    assert rp.sync()["dropped"] == {}
    rp.close()

    rec = Recorder(tmp_path / "inproc.mcap", metadata=meta, chunk_s=0.05)
    rec.event(0.02, "hello", n=1)
    rec.write("/hil/can", 5000, {"dir": "tx", "id": 0x123, "data": "AQI="})
    rec.write("/hil/serial", 7000, {"dir": "rx", "data": "uwIQIA=="})
    Master(_system()).run(0.3, observers=[rec])
    rec.metrics({"verdict": "pass"})
    rec.close()

    child, complete = _mcap(tmp_path / "child.mcap")
    inproc, _ = _mcap(tmp_path / "inproc.mcap")
    assert complete
    # the same topics, schemas, channel metadata, log times and payloads, byte for byte
    assert child == inproc
    wide = [m for m in child if m[0] == "/wide"]
    assert len(wide) == 31 and json.loads(wide[-1][5])["y599"] == 599.3


def test_records_from_many_threads_come_through_complete_and_in_order(tmp_path):
    rp = RecordingProcess(tmp_path / "threads.mcap", chunk_s=0.05)

    def produce(tid):
        for i in range(3000):
            rp.can_frame("rx", rp.mono0_ns + i, tid, i.to_bytes(4, "little"))

    threads = [threading.Thread(target=produce, args=(tid,)) for tid in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    st = rp.sync()
    rp.close()
    seen = {tid: [] for tid in range(4)}
    for m in _messages(tmp_path / "threads.mcap", "/hil/can"):
        seen[m["id"]].append(int.from_bytes(base64.b64decode(m["data"]), "little"))
    dropped = st["dropped"].get("/hil/can", {}).get("count", 0)
    # every frame is in the log (in its thread's order) or counted as dropped
    assert sum(len(v) for v in seen.values()) + dropped == 4 * 3000
    assert all(v == sorted(v) for v in seen.values())


def test_a_stopped_writer_never_blocks_the_producer_and_its_drops_are_counted(tmp_path):
    rp = RecordingProcess(tmp_path / "stall.mcap", chunk_s=0.05, pipe_bytes=4096)
    os.kill(rp.pid, signal.SIGSTOP)  # a writer that does not run (a stalled disk)
    try:
        t_stop = time.monotonic_ns()
        t0 = time.perf_counter()
        for i in range(2000):
            rp.can_frame("tx", rp.mono0_ns + i, 0x10, i.to_bytes(4, "little"))
        elapsed = time.perf_counter() - t0
        t_end = time.monotonic_ns()
    finally:
        os.kill(rp.pid, signal.SIGCONT)
    st = rp.sync()
    rp.close()
    d = st["dropped"]["/hil/can"]
    written = len(_messages(tmp_path / "stall.mcap", "/hil/can"))
    assert d["count"] > 0 and written + d["count"] == 2000
    assert t_stop <= d["first_ns"] <= d["last_ns"] <= t_end
    assert elapsed < 5.0  # (not a timing assertion: a producer that waited would hang here)


def test_a_failing_recorder_is_raised_by_sync_and_what_follows_is_counted(tmp_path):
    rp = RecordingProcess(tmp_path / "bad.mcap")
    rp.post("write", "no-slash", 0, {"x": 1})  # the recorder refuses the topic: its error
    rp.can_frame("tx", rp.mono0_ns, 0x10, b"\x00")
    with pytest.raises(BenchError, match="recorder topic 'no-slash'"):
        rp.sync()
    assert rp.stats()["dropped"]["after_error"]["count"] == 1
    with pytest.raises(BenchError):
        rp.close()
    assert process_gone(rp.pid)


def test_a_recorder_that_cannot_open_its_log_fails_at_once(tmp_path):
    (tmp_path / "log.mcap").mkdir()  # a folder where the log should be
    with pytest.raises(BenchError, match="log.mcap: cannot write"):
        RecordingProcess(tmp_path / "log.mcap")


def test_a_killed_writer_is_one_line_and_its_log_is_marked_partial(tmp_path):
    path = tmp_path / "killed.mcap"
    rp = RecordingProcess(path, chunk_s=0.01)
    obs = rp.observer()
    m = Master(_system())
    obs.start(m)
    for k in range(50):
        obs.tick(k, k * 0.01, m.Y)
    rp.sync()
    os.kill(rp.pid, signal.SIGKILL)
    rp.proc.wait(10)  # reaped: all its threads are gone, and with them the pipe's read end
    for k in range(50, 60):
        obs.tick(k, k * 0.01, m.Y)  # never raises, never waits: counted
    with pytest.raises(RecordingError) as err:
        rp.sync(timeout=10)
    line = str(err.value)
    assert "\n" not in line and f"writer process (pid {rp.pid}) was killed by SIGKILL" in line
    partial = tmp_path / "killed.partial.mcap"
    assert err.value.partial_path == partial and partial.exists() and not path.exists()
    assert rp.stats()["dropped"]["after_error"]["count"] >= 1
    with pytest.raises(RecordingError):
        rp.close()


CHILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_hil_recording import _system
    from bench.cosim.master import Master
    from bench.recording.writer_process import RecordingProcess

    rp = RecordingProcess({path!r}, chunk_s=0.01)
    obs = rp.observer()
    m = Master(_system())
    obs.start(m)
    for k in range(40):
        obs.tick(k, k * 0.01, m.Y)
    rp.sync()
    print(rp.pid, flush=True)
    time.sleep(60)
""")


def test_the_writer_dies_with_a_sigkilled_parent_and_its_log_is_complete(tmp_path):
    path = tmp_path / "orphan.mcap"
    parent = subprocess.Popen([PY, "-c", CHILD.format(tests=str(ROOT / "tests" / "hil"), path=str(path))],
                              stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        writer_pid = int(parent.stdout.readline())
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        assert wait_for(lambda: process_gone(writer_pid), 10), "the writer outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()
    msgs, complete = _mcap(path)
    assert complete  # finalised with its summary, not truncated
    assert [json.loads(m[5])["tick"] for m in msgs if m[0] == "/ref"] == list(range(40))
    kinds = [e["kind"] for e in _messages(path, "/bench/events")]
    assert kinds[-2:] == ["run_aborted", "writer_stop"]
    assert _messages(path, "/bench/events")[-1]["reason"] == "parent_gone"


# -- in a HIL session -----------------------------------------------------------------------------
def _capture_recorders(monkeypatch):
    import bench.hil.session as session

    made = []

    class Captured(RecordingProcess):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(session, "RecordingProcess", Captured)
    return made


def test_a_session_whose_writer_stalls_flies_on_and_reports_the_drops(tmp_path, monkeypatch):
    import bench.hil.session as session
    from bench.hil.loops import pd_roll_system

    made = _capture_recorders(monkeypatch)
    # a 64 KiB pipe holds ~1.5 s of this session: a 2.5 s stall of the writer overflows it
    monkeypatch.setattr(session, "RECORD_PIPE_BYTES", 1 << 16)
    stall = {}

    def factory(bridge):
        def stop_writer():
            pid = made[-1].pid
            time.sleep(0.5)  # the loop is running by then
            os.kill(pid, signal.SIGSTOP)
            stall["from"] = time.monotonic_ns()
            try:
                time.sleep(2.5)
            finally:
                stall["to"] = time.monotonic_ns()
                os.kill(pid, signal.SIGCONT)

        threading.Thread(target=stop_writer, daemon=True).start()
        return pd_roll_system(bridge, rate_hz=100.0)

    case = write_case(tmp_path / "drops.yaml", {"rate_hz": 100, "emulated": {"log": "rig.jsonl"}},
                      duration_s=4.0, name="hil_drops")

    def run():
        return session.run_session(case, arm=False, log=lambda m: None, log_dir=tmp_path,
                                   system_factory=factory)

    out = retry_if_starved(run, tmp_path / "rig.jsonl", lambda o: o.reason == "imu_stale")
    rec = out.recording
    assert out.exit_code == 0 and out.reason is None  # the loop never waited for the writer
    assert rec["dropped"] > 0 and rec["writer_pid"] == made[-1].pid
    by_topic = rec["dropped_by_topic"]
    assert sum(d["count"] for d in by_topic.values()) == rec["dropped"]
    stopped_s, resumed_s = ((stall[k] - made[-1].mono0_ns) * 1e-9 for k in ("from", "to"))
    for d in by_topic.values():  # dropped while the writer was stopped (or draining after it)
        assert stopped_s <= d["first_s"] <= d["last_s"] <= resumed_s + 1.0
    assert any(n.startswith(f"recording: {rec['dropped']} messages dropped") for n in out.notes)
    log = Log(out.record)
    # the log says so itself, and every tick is in it or counted as dropped
    assert log.metrics()["hil"]["recording"]["dropped"] == rec["dropped"]
    _, rows = log.messages("/plant/attitude")
    ticks = [m["tick"] for m in rows]
    assert ticks == sorted(ticks)
    assert len(ticks) + by_topic.get("signals", {}).get("count", 0) == out.timing["periods"]


def test_a_writer_killed_mid_session_ends_it_with_one_line_after_the_zeros(tmp_path, monkeypatch):
    import bench.hil.session as session
    from bench.hil.loops import pd_roll_system

    made = _capture_recorders(monkeypatch)
    killed = {}

    def factory(bridge):
        def kill_writer():
            time.sleep(0.8)
            os.kill(made[0].pid, signal.SIGKILL)
            killed["t"] = time.monotonic()

        threading.Thread(target=kill_writer, daemon=True).start()
        return pd_roll_system(bridge, rate_hz=100.0)

    case = write_case(tmp_path / "kill.yaml", {"rate_hz": 100, "emulated": {"log": "rig.jsonl",
                                                                              "command_delay_s": 0.0}},
                      duration_s=2.0, name="hil_writer_kill")
    t0 = time.monotonic()
    with pytest.raises(RecordingError) as err:
        session.run_session(case, arm=True, log=lambda m: None, log_dir=tmp_path, system_factory=factory)
    assert time.monotonic() - t0 < 60  # (not a timing assertion: a hang would wait for the timeout)
    line = str(err.value)
    assert "\n" not in line and "was killed by SIGKILL" in line and "kill.partial.mcap" in line
    assert err.value.partial_path.exists()
    _assert_zeros_held(tmp_path / "rig.jsonl")  # the session flew to its end, then said so


def _assert_zeros_held(rig_log):
    """The ESC spun, then got a zero and was fed (no command timeout) until the rig stopped at
    least 0.4 s later: the zeros held for failsafe_s (0.5 s) before the session ended.  (The rig
    logs a zero command only after a non-zero one.)"""
    log = read_rig_log(rig_log)
    last_spin = max(i for i, e in enumerate(log) if e["event"] == "cmd" and any(e["cmd"]))
    after = log[last_spin + 1:]
    zero = next(e for e in after if e["event"] == "cmd")
    assert not any(zero["cmd"])
    stop = next(e for e in after if e["event"] == "rig_stop")
    assert not any(e["event"] == "esc_timeout" and e["t"] < stop["t"] for e in after)
    assert stop["t"] - zero["t"] >= 0.4


DISK_FULL = textwrap.dedent("""
    import json, resource, signal, sys
    sys.path.insert(0, {tests!r})
    from bench.hil.loops import pd_roll_system
    from bench.hil.session import run_session
    from bench.errors import BenchError

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # as bench.cli.main does
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))  # the writer process inherits it
    try:
        run_session({case!r}, arm=True, log=lambda m: None, log_dir={folder!r},
                    system_factory=lambda b: pd_roll_system(b, rate_hz=100.0))
    except BenchError as exc:
        print(json.dumps({{"type": type(exc).__name__, "line": str(exc), "partial": str(exc.partial_path)}}))
        sys.exit(exc.exit_code)
""")


def test_a_full_disk_ends_the_session_with_one_line_after_the_zeros(tmp_path):
    case = write_case(tmp_path / "full.yaml", {"rate_hz": 100, "emulated": {"log": "rig.jsonl",
                                                                              "command_delay_s": 0.0}},
                      duration_s=2.0, name="hil_full")
    script = DISK_FULL.format(tests=str(ROOT / "tests" / "hil"), case=str(case), folder=str(tmp_path),
                              limit=50_000)  # the MCAP passes it within a second, the rig log not
    child = subprocess.run([PY, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert child.returncode == 2, child.stderr
    assert "Traceback" not in child.stderr
    err = json.loads(child.stdout)
    assert err["type"] == "RecordingError" and "\n" not in err["line"]
    assert "recording stopped: File too large (EFBIG)" in err["line"]
    assert Path(err["partial"]).name == "full.partial.mcap" and Path(err["partial"]).exists()
    assert not (tmp_path / "full.mcap").exists()
    _assert_zeros_held(tmp_path / "rig.jsonl")
    # the writer process went with it
    assert not any("bench.recording.writer_process" in p.read_text(errors="replace")
                   for p in Path("/proc").glob("[0-9]*/cmdline")
                   if _readable(p) and str(tmp_path) in _cwd(p))


def _readable(p: Path) -> bool:
    try:
        p.read_bytes()
        return True
    except OSError:
        return False


def _cwd(p: Path) -> str:
    try:
        return os.readlink(p.parent / "cwd")
    except OSError:
        return ""
