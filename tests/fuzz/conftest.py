"""Fixtures of the fuzz suite (inputs are written under ``tmp_path`` only)."""

import pytest
from fuzz_inputs import ROOT


@pytest.fixture
def case_dir(tmp_path):
    """A folder with the spec table beside where cases are written."""
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    return tmp_path
