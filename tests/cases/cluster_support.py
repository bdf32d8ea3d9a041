"""A real Dask cluster on 127.0.0.1 for the scale-out tests (tests/cases and tests/blocks)."""

import contextlib
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_cluster_at(tmp_path, *, nworkers: int = 2, tls: list | None = None, security=None,
                    worker_cwd=None, env=None):
    """A real Dask scheduler and ``nworkers`` single-threaded worker processes on 127.0.0.1.

    ``tls``: the ``--tls-*`` arguments of scheduler and worker (then the address is
    ``tls://``, and ``security`` is what a client connects with); ``worker_cwd``/``env``: the
    worker's folder and environment (default: this process's).  Yields the address.
    """
    from distributed import Client

    port = _free_port()
    addr = f"{'tls' if tls else 'tcp'}://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")
    opts = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", *(["--protocol", "tls", *tls] if tls else [])],
                              cwd=tmp_path, **opts)]
    procs.append(subprocess.Popen([dask, "worker", addr, "--nworkers", str(nworkers), "--nthreads",
                                   "1", "--no-dashboard", "--local-directory", str(tmp_path),
                                   *(tls or [])], cwd=worker_cwd or Path.cwd(), **opts))
    try:
        deadline = time.time() + 90
        while True:
            try:
                with Client(addr, security=security, timeout="2s") as c:
                    if len(c.scheduler_info()["workers"]) >= nworkers:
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
