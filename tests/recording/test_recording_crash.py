"""Crash safety: SIGKILL mid-run, truncated files, recover, and one-line errors for bad files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.errors import DataError
from bench.recording.reader import Log, read_fields
from bench.recording.recover import recover

HERE = Path(__file__).parent


def _cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {here!r})
    from recording_blocks import roll_loop
    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder

    class Announcing(Recorder):
        # tell the parent after each chunk reached the OS (what SIGKILL must not lose)
        def _write(self, *a):
            super()._write(*a)
            print(self.chunk_count, self.message_count, flush=True)

    rec = Announcing({path!r}, chunk_s=0.2)
    Master(roll_loop(noise=0.01)).run(10000.0, observers=[rec], history=False)
""")


def test_sigkill_mid_run_loses_only_the_chunk_in_memory(tmp_path, capsys):
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(here=str(HERE), path=str(path))],
                             stdout=subprocess.PIPE, text=True)
    lines = []
    try:
        deadline = time.monotonic() + 120
        while len(lines) < 8 and time.monotonic() < deadline:
            line = child.stdout.readline()
            if not line:
                break
            lines.append(line.split())
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL and len(lines) >= 8
    announced_chunks, announced_msgs = int(lines[-1][0]), int(lines[-1][1])

    code, out, err = _cli(["log", "info", str(path), "--json"], capsys)
    assert code == 0
    info = json.loads(out)
    assert info["complete"] is False
    tr = info["truncation"]
    # every chunk the writer had finished is readable; at most one more was written since
    assert announced_chunks <= tr["recovered_chunks"] <= announced_chunks + 1
    assert tr["recovered_messages"] >= announced_msgs
    code, out, err = _cli(["log", "info", str(path)], capsys)
    assert "TRUNCATED" in err and f"recovered {tr['recovered_chunks']} complete chunks" in err

    fixed = tmp_path / "fixed.mcap"
    code, out, err = _cli(["log", "recover", str(path), "-o", str(fixed), "--json"], capsys)
    assert code == 0
    r = json.loads(out)
    assert r["was_complete"] is False and r["chunks"] == tr["recovered_chunks"]
    log = Log(fixed)
    assert log.complete
    # the recovered signals are the run from tick 0 without a gap: whole chunks of 200 ticks
    t, phi = read_fields(fixed, ["/plant/attitude:phi"])["/plant/attitude:phi"]
    ticks = np.rint(t * 1000).astype(int)
    assert ticks[0] == 0 and np.all(np.diff(ticks) == 1)
    assert len(ticks) % 200 == 0 and len(ticks) == 200 * r["chunks"]
    assert log.info().messages == r["messages"]
    # reading the truncated file directly says what to do
    with pytest.raises(DataError, match="truncated MCAP log.*bench log recover"):
        read_fields(path, ["/plant/attitude:phi"])


def test_every_truncation_point_keeps_the_complete_chunks(loop_log, tmp_path):
    data = loop_log.read_bytes()
    full = Log(loop_log).info()
    previous = -1
    for frac in np.linspace(0.05, 0.999, 25):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:int(len(data) * frac)])
        info = Log(cut).info()
        assert not info.complete and info.truncation["unreadable_bytes"] >= 0
        assert info.truncation["readable_bytes"] + info.truncation["unreadable_bytes"] == info.size_bytes
        assert previous <= info.messages <= full.messages
        previous = info.messages
        r = recover(cut, tmp_path / "fixed.mcap")
        again = Log(tmp_path / "fixed.mcap")
        assert again.complete and again.info().messages == r.messages == info.messages
    # a complete file recovers to itself (same messages)
    r = recover(loop_log, tmp_path / "same.mcap")
    assert r.was_complete and r.messages == full.messages


@pytest.mark.parametrize("content, expected", [
    (b"", "empty file (0 bytes), expected an MCAP log"),
    (bytes(range(256)) * 4, "not an MCAP file: it starts with 00 01 02"),
    (b"\x89MCAP1\r\n" + b"\x00" * 64, "MCAP magic with unsupported version"),
    (b"%PDF-1.4\n" + b"x" * 100, "not an MCAP file: it starts with 25 50 44 46"),
])
@pytest.mark.parametrize("command", [["log", "info", "F"], ["log", "plot", "F", "-o", "x.png"],
                                     ["report", "F", "-o", "x.html"], ["log", "export", "F", "--csv", "out"],
                                     ["log", "recover", "F", "-o", "fixed.mcap"]])
def test_bad_files_give_one_clear_line(tmp_path, capsys, content, expected, command, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    code, out, err = _cli([str(bad) if a == "F" else a for a in command], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and str(bad) in lines[0]
    assert "Traceback" not in err


def test_missing_file_and_random_bytes(tmp_path, capsys):
    code, _, err = _cli(["log", "info", str(tmp_path / "nope.mcap")], capsys)
    assert code == 2 and "file not found" in err and len(err.strip().splitlines()) == 1
    rnd = tmp_path / "random.mcap"
    rnd.write_bytes(os.urandom(4096))
    code, _, err = _cli(["log", "info", str(rnd)], capsys)
    assert code == 2 and "not an MCAP file" in err and len(err.strip().splitlines()) == 1
    # the magic followed by garbage is a truncated log with nothing recoverable, not a crash
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + os.urandom(4096))
    code, _, err = _cli(["log", "info", str(junk)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
