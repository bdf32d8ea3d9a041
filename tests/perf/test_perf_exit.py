"""The CLI's exit (issue 18): its last collections are skipped (``gc.freeze`` at exit,
bench/cli.py), and everything a command leaves behind is still complete.

What must survive that: the MCAP log and the result file written whole, the FMU's scratch folder
removed (a ``weakref.finalize`` that runs at exit), the exit code; and a program that calls
:func:`bench.cli.main` itself (a test, a notebook) keeps a normal collector.
"""

import gc
import json
import os
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from bench.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_a_run_process_leaves_a_whole_log_and_result_and_no_scratch_folder(tmp_path):
    tmp, logs = tmp_path / "tmp", tmp_path / "logs"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "BENCH_LOG_DIR": str(logs)}
    case = str(ROOT / "testcases" / "roll_lqg.yaml")
    proc = subprocess.run([sys.executable, "-m", "bench.cli", "run", case],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with open(logs / "roll_lqg.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()  # the footer and summary of a closed file
        assert summary is not None and summary.statistics.message_count > 50_000
        assert sum(1 for _ in reader.iter_messages()) == summary.statistics.message_count
    result = json.loads((logs / "roll_lqg.json").read_text())
    assert result["ok"] is True and result["record"] == str(logs / "roll_lqg.mcap")
    assert [p.name for p in tmp.iterdir()] == []  # the FMU's bench-fmu-* folder is gone


def test_a_failing_run_still_exits_with_its_code(tmp_path):
    env = {**os.environ, "BENCH_LOG_DIR": str(tmp_path / "logs")}
    proc = subprocess.run([sys.executable, "-m", "bench.cli", "run", str(tmp_path / "missing.yaml")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "case file not found" in proc.stderr


def test_calling_main_in_a_process_freezes_nothing_until_that_process_exits(capsys):
    assert main(["--help"]) == 0
    assert main(["--version"]) == 0
    assert gc.get_freeze_count() == 0  # objects are collected as usual while the caller runs
    code = ("import atexit, gc\n"
            "atexit.register(lambda: print('frozen', gc.get_freeze_count() > 0))\n"
            "n = atexit._ncallbacks()\n"
            "from bench.cli import main\n"
            "main(['--help']); main(['--help'])\n"
            "print('hooks added', atexit._ncallbacks() - n)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[-2:] == ["hooks added 1", "frozen True"]  # one hook; it ran at exit (atexit is
    # last in, first out: a handler registered before main() runs after it)
