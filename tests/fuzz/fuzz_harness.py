"""Run bench commands on untrusted inputs and check the promise: exit 2, one line, no traceback.

Reusable by every fuzz test in this folder (YAML kinds, CSV, MCAP, FMU zips)::

    from fuzz_harness import BenchPool, assert_clean_error, run_bench

    out = run_bench(["run", "--check", str(case)], cwd=tmp_path)        # one fresh process
    assert_clean_error(out, names=case)

    with BenchPool(cwd=tmp_path) as pool:                               # many inputs, one process
        for path in mutants:
            assert_clean_outcome(pool.run(["run", "--check", str(path)]), names=path)

:func:`run_bench` starts ``bench`` as the user does (a new Python process running
``bench.cli:main``).  :class:`BenchPool` keeps one such process and feeds it one command line after
another over a pipe (start-up costs ~1 s per process on the CI machine, a fuzz budget hundreds of
inputs); an input that does not finish within its timeout kills the process (a hang is a finding)
and the next input starts a fresh one.  Both give an :class:`Outcome`.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

#: per-input time limit [s]: a bad input must be refused quickly, never hang
TIMEOUT_S = 30.0

_ENTRY = "import sys; from bench.cli import main; sys.exit(main())"

# the pool's worker: reads one JSON argv per line, runs bench's main() with stdout/stderr captured,
# answers one JSON line; an exception escaping main() is what a user would see as a traceback
_WORKER = r"""
import io, json, sys, traceback, contextlib
from bench.cli import main
real_out = sys.stdout
for line in sys.stdin:
    argv = json.loads(line)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc()
            code = 1
    real_out.write(json.dumps({"code": code, "stdout": out.getvalue()[-20000:],
                               "stderr": err.getvalue()[-20000:]}) + "\n")
    real_out.flush()
"""


@dataclass
class Outcome:
    """What one bench command did: exit ``code`` (None after a timeout), its output."""

    args: list
    code: int | None
    stdout: str
    stderr: str
    timed_out: bool = False

    def __str__(self) -> str:
        return (f"bench {' '.join(map(str, self.args))[:200]} -> exit {self.code}"
                f"{' (timed out)' if self.timed_out else ''}; stderr: {self.stderr[-600:]!r}")


def _env() -> dict:
    env = dict(os.environ)
    env.pop("BENCH_TRUST", None)  # nothing trusted unless a test says so
    env["COLUMNS"] = "200"  # rich wraps at the terminal width; keep error lines whole
    return env


def run_bench(args, *, cwd, timeout: float = TIMEOUT_S, env: dict | None = None) -> Outcome:
    """Run ``bench ARGS`` in a new process in ``cwd``; a run past ``timeout`` is killed."""
    args = [str(a) for a in args]
    try:
        p = subprocess.run([sys.executable, "-c", _ENTRY, *args], cwd=cwd, capture_output=True,
                           text=True, timeout=timeout, env={**_env(), **(env or {})})
    except subprocess.TimeoutExpired as exc:
        return Outcome(args, None, _text(exc.stdout), _text(exc.stderr), timed_out=True)
    return Outcome(args, p.returncode, p.stdout, p.stderr)


def _text(b) -> str:
    return b.decode(errors="replace") if isinstance(b, bytes) else (b or "")


class BenchPool:
    """One long-lived bench process that runs command lines one after another (see module doc)."""

    def __init__(self, *, cwd, timeout: float = TIMEOUT_S):
        self.cwd, self.timeout = cwd, timeout
        self.proc: subprocess.Popen | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _start(self):
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER], cwd=self.cwd, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=_env(), bufsize=1)

    def run(self, args) -> Outcome:
        """Run ``bench ARGS``; kill the process (and say so) when it passes the timeout."""
        import selectors

        args = [str(a) for a in args]
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.proc.stdin.write(json.dumps(args) + "\n")
        self.proc.stdin.flush()
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        ready = sel.select(self.timeout)
        sel.close()
        line = self.proc.stdout.readline() if ready else ""
        if not line:  # hung (or died): a finding; the next input gets a fresh process
            self.proc.kill()
            err = self.proc.stderr.read() if self.proc.poll() is not None else ""
            self.proc.wait()
            self.proc = None
            return Outcome(args, None, "", err, timed_out=bool(not ready))
        d = json.loads(line)
        return Outcome(args, d["code"], d["stdout"], d["stderr"])

    def close(self):
        if self.proc is not None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None


_MULTI_HEAD = re.compile(r"^bench: error: .+: (\d+) problems(, the first (\d+):)?$")
#: longest line an error may print (bench cuts longer ones: bench.cli.MAX_ERROR_LINE)
MAX_LINE = 500


def problems_of(out: Outcome, *, several_ok: bool = False) -> list[str]:
    """Why ``out`` breaks the error promise (empty: it keeps it).

    The promise: exit 2, no traceback, exactly one stderr line ``bench: error: ...`` of bounded
    length.  With ``several_ok`` a file with several problems may also answer with bench's
    several-problems form: a head line ``bench: error: FILE: N problems`` and N lines
    ``  - FILE:LINE: ...``, one problem each.
    """
    bad = []
    err_lines = [line for line in out.stderr.splitlines() if line.strip()]
    if out.timed_out or out.code is None:
        return [f"hang: no answer within the timeout: {out}"]
    if "Traceback" in out.stderr or "Traceback" in out.stdout:
        bad.append(f"traceback: {out}")
    if out.code != 2:
        bad.append(f"exit code {out.code}, expected 2: {out}")
    head = _MULTI_HEAD.match(err_lines[0]) if err_lines else None
    if several_ok and head and len(err_lines) > 1:
        body = err_lines[1:]
        listed = int(head.group(3) or head.group(1))
        if len(body) != listed or not all(b.startswith("  - ") for b in body):
            bad.append(f"several-problems report malformed: {out}")
        too_long = [b for b in err_lines if len(b) > MAX_LINE]
        if too_long:
            bad.append(f"error line of {len(too_long[0])} characters (an unbounded value?): {out}")
    elif len(err_lines) != 1:
        bad.append(f"{len(err_lines)} stderr lines, expected exactly one: {out}")
    elif not err_lines[0].startswith("bench: error: "):
        bad.append(f"stderr is not a bench error line: {out}")
    elif len(err_lines[0]) > MAX_LINE:
        bad.append(f"error line of {len(err_lines[0])} characters (an unbounded value?): {out}")
    return bad


def assert_clean_error(out: Outcome, *, names=None) -> str:
    """Assert ``out`` is a refusal as promised: exit 2, exactly one stderr line ``bench: error:
    ...`` (naming ``names``, a path or text, when given), no traceback.  Returns the line."""
    bad = problems_of(out)
    assert not bad, bad[0]
    line = out.stderr.strip()
    if names is not None:
        name = str(names)
        assert name in line or Path(name).name in line, f"error does not name {name}: {line}"
    return line


def outcome_problems(out: Outcome, *, ok_codes=(0,), several_ok: bool = True) -> list[str]:
    """Why ``out`` is neither a success (an exit code in ``ok_codes``, no traceback) nor a
    clean refusal (:func:`problems_of`); empty when it is one of them."""
    if out.code in ok_codes and not out.timed_out:
        return [f"traceback: {out}"] if "Traceback" in out.stderr else []
    return problems_of(out, several_ok=several_ok)


def assert_clean_outcome(out: Outcome, *, names=None, ok_codes=(0,)) -> None:
    """Assert ``out`` either succeeded (an exit code in ``ok_codes``, no traceback) or is a clean
    refusal (:func:`assert_clean_error`)."""
    if out.code in ok_codes and not out.timed_out:
        assert "Traceback" not in out.stderr, f"traceback: {out}"
        return
    assert_clean_error(out, names=names)
