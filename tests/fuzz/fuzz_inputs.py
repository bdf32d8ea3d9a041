"""Small valid inputs of every bench file kind, the seeds the fuzz tests mutate."""

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def write_yaml(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def base_case(tmp: Path, **changes) -> dict:
    """``testcases/roll_lqg.yaml`` on the Python plant, absolute paths, no log, 2 s."""
    doc = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
    doc["plant"] = {"python": "quadrotor"}
    doc["controller"] = str(ROOT / "testcases" / doc["controller"])
    doc.update(record=False, duration_s=2.0)
    doc.update(changes)
    return doc
