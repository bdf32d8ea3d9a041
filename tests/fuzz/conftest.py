"""Fixtures of the fuzz suite (inputs are written under ``tmp_path`` only)."""


import pytest
from fuzz_inputs import ROOT


@pytest.fixture
def case_dir(tmp_path):
    """A folder with the spec table beside where cases are written."""
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    return tmp_path



@pytest.fixture(scope="session")
def bench(tmp_path_factory):
    """``bench(args) -> Outcome``: one long-lived bench process for the whole fuzz session
    (:class:`fuzz_harness.BenchPool`; per-input timeout, a fresh process after a hang)."""
    from fuzz_harness import BenchPool

    with BenchPool(cwd=tmp_path_factory.mktemp("bench_cwd")) as pool:
        yield pool.run
