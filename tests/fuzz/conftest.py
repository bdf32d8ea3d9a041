"""Fixtures of the fuzz suite (inputs are written under ``tmp_path`` only)."""

from pathlib import Path

import pytest
from fuzz_inputs import ROOT


@pytest.fixture
def case_dir(tmp_path):
    """A folder with the spec table beside where cases are written."""
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    return tmp_path


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_worker_elsewhere(tmp_path):
    """A real Dask scheduler and one single-threaded worker process whose working directory and
    environment are not the client's (no BENCH_TRUST, cwd a folder of its own)."""
    import os
    import subprocess
    import sys
    import time

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")
    worker_dir = tmp_path / "worker_home"
    worker_dir.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "BENCH_TRUST"}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], cwd=worker_dir, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs.append(subprocess.Popen([dask, "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                   "--no-dashboard", "--local-directory", str(worker_dir)],
                                  cwd=worker_dir, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL))
    try:
        from distributed import Client

        deadline = time.time() + 90
        while True:
            try:
                with Client(addr, timeout="2s") as c:
                    if c.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            if time.time() > deadline:
                pytest.fail("dask cluster did not start within 90 s")
            time.sleep(0.5)
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
