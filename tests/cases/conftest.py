"""Small, fast case suites built from the committed cases (absolute paths, short runs)."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def mini_case(src: str, dst: Path, **changes) -> Path:
    """Copy ``testcases/<src>.yaml`` to ``dst`` with absolute paths and ``changes`` applied."""
    doc = yaml.safe_load((ROOT / "testcases" / f"{src}.yaml").read_text())
    doc["controller"] = str(ROOT / "testcases" / doc["controller"])
    if "fmu" in doc["plant"]:
        doc["plant"]["fmu"] = str(ROOT / "testcases" / doc["plant"]["fmu"])
    for key, value in changes.items():
        doc[key] = value
    doc.setdefault("record", False)
    dst.write_text(yaml.safe_dump(doc, sort_keys=False))
    return dst


@pytest.fixture
def make_case():
    """The :func:`mini_case` helper, for tests that write their own variants."""
    return mini_case


@pytest.fixture
def mini_suite(tmp_path):
    """Two short roll cases on the Python plant (one LQG, one PID)."""
    d = tmp_path / "suite"
    d.mkdir()
    py = {"python": "quadrotor"}
    mini_case("roll_lqg", d / "roll_lqg.yaml", plant=py, duration_s=3.0)
    mini_case("roll_pid", d / "roll_pid.yaml", plant=py, duration_s=3.0, expect="pass")
    return d


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A real Dask scheduler and a worker with two single-threaded processes on 127.0.0.1."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    sched = subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             cwd=tmp_path)
    worker = subprocess.Popen([str(bindir / "dask"), "worker", addr, "--nworkers", "2", "--nthreads", "1",
                               "--no-dashboard", "--local-directory", str(tmp_path)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=Path.cwd())
    try:
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(addr, timeout="2s") as c:
                    if len(c.scheduler_info()["workers"]) >= 2:
                        break
            except OSError:
                pass
            if time.time() > deadline:
                pytest.fail("dask cluster did not start within 60 s")
            time.sleep(0.5)
        yield addr
    finally:
        for p in (worker, sched):
            p.terminate()
        for p in (worker, sched):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
