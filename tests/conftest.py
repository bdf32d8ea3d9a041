"""Suite-wide rules: tests write only under temporary folders, and the checkout is left as it was.

* ``BENCH_LOG_DIR`` and ``BENCH_CACHE_DIR`` point into one temporary folder for the whole session
  (subprocesses inherit them), so a run, a regression or a build never writes the user's ``logs/``
  or ``~/.cache/bench``.
* At the end, the suite fails if ``git status --porcelain`` changed or if anything in ``logs/``
  was added, removed or rewritten.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_STATE: dict = {}


def _checkout_state() -> tuple[str, dict]:
    try:
        status = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"], capture_output=True,
                                text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        status = ""
    logs = {str(p.relative_to(ROOT)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted((ROOT / "logs").rglob("*")) if p.is_file()}
    return status, logs


def pytest_configure(config):
    tmp = Path(tempfile.mkdtemp(prefix="bench-tests-"))
    _STATE["tmp"] = tmp
    os.environ["BENCH_LOG_DIR"] = str(tmp / "logs")
    os.environ["BENCH_CACHE_DIR"] = str(tmp / "cache")
    _STATE["before"] = _checkout_state()


def pytest_sessionfinish(session, exitstatus):
    before, after = _STATE.get("before"), _checkout_state()
    if before is not None and after != before:
        status = "".join(sorted(set(after[0].splitlines(True)) ^ set(before[0].splitlines(True))))
        logs = sorted(set(after[1].items()) ^ set(before[1].items()))
        print(f"\nthe test suite changed the checkout (tests must write under tmp_path only):\n"
              f"{status}{''.join(f'  {name}{chr(10)}' for name, _ in logs)}")
        session.exitstatus = 1
    shutil.rmtree(_STATE.get("tmp", ""), ignore_errors=True)
