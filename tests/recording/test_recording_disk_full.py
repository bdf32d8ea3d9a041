"""Disk full and I/O errors while recording: one BenchError line, the part written kept and marked.

Two reproductions: a real file size limit (``RLIMIT_FSIZE`` in a child process: the kernel fails
the write with EFBIG) around a recorded case, and ENOSPC at the file boundary (a file object whose
writes fail past a byte budget, as a full disk does; a truncate frees the space again).
"""

from __future__ import annotations

import errno
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from recording_blocks import roll_loop

from bench.cosim.master import Master
from bench.errors import BenchError
from bench.recording import mcapfile
from bench.recording.mcapfile import RecordingError
from bench.recording.reader import Log
from bench.recording.recorder import Recorder
from bench.recording.recover import recover

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "testcases" / "roll_lqg.yaml"

CHILD = textwrap.dedent("""
    import json, resource, signal, sys
    from bench.cases.runner import run_case
    from bench.cases.schema import load_case
    from bench.errors import BenchError

    case = load_case({case!r}).model_copy(update={{"record": {name!r}}})
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # as bench.cli.main does
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
    try:
        run_case({case!r}, case=case, write_json=False, log_dir={folder!r})
    except BenchError as exc:
        print(json.dumps({{"type": type(exc).__name__, "line": str(exc), "errno": exc.errno,
                          "partial": str(exc.partial_path), "finalised": exc.finalised,
                          "messages": exc.messages, "bench_error": isinstance(exc, BenchError)}}))
        sys.exit(exc.exit_code)
""")


def test_file_size_limit_mid_run(tmp_path, capsys):
    log = tmp_path / "roll_lqg.mcap"
    script = CHILD.format(case=str(CASE), name=log.name, folder=str(log.parent), limit=600_000)
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert child.returncode == 2, child.stderr
    assert "Traceback" not in child.stderr
    err = json.loads(child.stdout)
    assert err["type"] == "RecordingError" and err["bench_error"] and err["errno"] == errno.EFBIG
    line = err["line"]
    assert "\n" not in line and line.startswith(f"{log}: recording stopped: File too large (EFBIG)")
    partial = Path(err["partial"])
    assert partial == tmp_path / "roll_lqg.partial.mcap" and partial.is_file() and not log.exists()
    assert partial.stat().st_size <= 600_000
    # cut back to the last whole chunk; the summary is written when it fits under the limit
    log = Log(partial)
    assert log.complete is err["finalised"]
    assert ("finalised with its summary" in line) is err["finalised"]
    assert log.info().messages == err["messages"] > 0 and log.losses == []
    r = recover(partial, tmp_path / "fixed.mcap")
    assert r.messages == err["messages"] and Log(tmp_path / "fixed.mcap").complete


class _FullDisk:
    """A raw file whose writes fail with ENOSPC past ``budget`` bytes; truncate frees space,
    unless ``stays_full`` (another process takes it at once)."""

    def __init__(self, fh, budget: int, stays_full: bool):
        self._fh, self.budget, self.size, self.stays_full = fh, budget, 0, stays_full

    def write(self, data) -> int:
        room = self.budget - self.size
        if room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        n = self._fh.write(bytes(data[:room]))  # a short write at the edge, as the kernel does
        self.size += n
        return n

    def truncate(self, n: int) -> int:
        if not self.stays_full:
            self.size = n
        return self._fh.truncate(n)

    def seek(self, pos: int) -> int:
        return self._fh.seek(pos)

    def close(self) -> None:
        self._fh.close()


@pytest.fixture
def full_disk(monkeypatch):
    """Make the next ChunkWriter's file fill up at ``budget`` bytes (set on the returned dict)."""
    state = {"budget": None, "stays_full": False}
    real_open = open

    def fake_open(path, mode="r", *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        if "w" in mode and state["budget"] is not None:
            return _FullDisk(fh, state["budget"], state["stays_full"])
        return fh
    monkeypatch.setattr(mcapfile, "open", fake_open, raising=False)
    return state


def _record(path, seconds=3.0):
    rec = Recorder(path, metadata={"case": "loop"}, chunk_s=0.25)
    master = Master(roll_loop(noise=0.01))
    try:
        master.run(seconds, observers=[rec], history=False)
    finally:
        rec.close()
    return rec


def test_disk_full_mid_run_finalises_the_partial_log(tmp_path, full_disk):
    whole = _record(tmp_path / "whole.mcap")
    size = (tmp_path / "whole.mcap").stat().st_size
    full_disk["budget"] = size // 2
    path = tmp_path / "run.mcap"
    with pytest.raises(RecordingError) as caught:
        _record(path)
    exc = caught.value
    assert isinstance(exc, BenchError) and exc.exit_code == 2 and exc.errno == errno.ENOSPC
    assert str(exc).startswith(f"{path}: recording stopped: No space left on device (ENOSPC) after ")
    assert "\n" not in str(exc) and "finalised with its summary" in str(exc)
    assert exc.partial_path == tmp_path / "run.partial.mcap" and not path.exists()
    # the cut freed the failed chunk's space, so the summary fitted: a complete, indexed file
    log = Log(exc.partial_path)
    assert exc.finalised and log.complete
    assert 0 < log.info().messages == exc.messages < whole.message_count
    assert log.metadata["bench"]["case"] == "loop"
    from mcap.reader import make_reader

    with exc.partial_path.open("rb") as fh:
        assert sum(1 for _ in make_reader(fh).iter_messages()) == exc.messages


def test_disk_that_stays_full_leaves_a_truncated_partial_log(tmp_path, full_disk):
    full_disk.update(budget=100_000, stays_full=True)
    with pytest.raises(RecordingError) as caught:
        _record(tmp_path / "run.mcap")
    exc = caught.value
    assert not exc.finalised and f"bench log recover {exc.partial_path} -o FIXED.mcap" in str(exc)
    info = Log(exc.partial_path).info()
    # cut back to whole records: nothing unreadable, only the summary missing
    assert info.truncation["state"] == "truncated" and info.truncation["lost"] == []
    assert info.messages == exc.messages > 0
    r = recover(exc.partial_path, tmp_path / "fixed.mcap")
    assert r.messages == exc.messages and Log(tmp_path / "fixed.mcap").complete


def test_calls_after_the_failure_raise_it_again_or_do_nothing(tmp_path, full_disk):
    full_disk["budget"] = 40_000
    rec = Recorder(tmp_path / "run.mcap", chunk_s=0.25)
    with pytest.raises(RecordingError) as caught:
        Master(roll_loop()).run(3.0, observers=[rec], history=False)
    rec.finish(None)  # what the master and the runner call afterwards: no second error
    rec.close()
    with pytest.raises(RecordingError) as again:
        rec.event(1.0, "step")
    assert again.value is caught.value


def test_disk_full_before_the_header(tmp_path, full_disk):
    full_disk["budget"] = 4
    with pytest.raises(RecordingError, match="recording stopped: No space left on device") as caught:
        Recorder(tmp_path / "run.mcap")
    assert not caught.value.finalised and caught.value.messages == 0
