"""Shared fixtures of the fuzz suite: small valid inputs of every file kind, in ``tmp_path``."""

from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def write_yaml(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def base_case(tmp: Path, **changes) -> dict:
    """``testcases/roll_lqg.yaml`` on the Python plant, absolute paths, no log, 2 s."""
    doc = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
    doc["plant"] = {"python": "quadrotor"}
    doc["controller"] = str(ROOT / doc["controller"])
    doc.update(record=False, duration_s=2.0)
    doc.update(changes)
    return doc


@pytest.fixture
def case_dir(tmp_path):
    """A folder with the spec table beside where cases are written."""
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    return tmp_path
