"""Small, fast case suites built from the committed cases (absolute paths, short runs)."""

from pathlib import Path

import pytest
import yaml
from cluster_support import dask_cluster_at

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


@pytest.fixture
def dask_cluster(tmp_path):
    """A real Dask scheduler and a worker with two single-threaded processes on 127.0.0.1."""
    with dask_cluster_at(tmp_path) as addr:
        yield addr
