"""A truth record in memory and on disk: CSV (one header row) plus a JSON sidecar.

    path = write_record(rec, folder)     # folder/<name>.csv and folder/<name>.json
    rec = read_record(path)

Floats are written in their shortest round-trip form (Python's ``repr``), so a record read back
is bit-identical to the one simulated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Record:
    """``columns``: name -> 1-D array (``time`` first); ``meta``: the JSON sidecar's content."""

    name: str
    columns: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)


def write_record(rec: Record, folder) -> Path:
    """Write ``<name>.csv`` and ``<name>.json`` into ``folder`` (created); return the CSV path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = list(rec.columns)
    cols = [np.asarray(rec.columns[n], dtype=float).tolist() for n in names]
    path = folder / f"{rec.name}.csv"
    with path.open("w", newline="") as fh:
        fh.write(",".join(names) + "\n")
        fh.writelines(",".join(map(repr, row)) + "\n" for row in zip(*cols))
    (folder / f"{rec.name}.json").write_text(json.dumps(rec.meta, indent=1, sort_keys=True) + "\n")
    return path


def read_record(path) -> Record:
    """Read a record written by :func:`write_record` (CSV path; the sidecar beside it)."""
    path = Path(path)
    with path.open() as fh:
        names = fh.readline().strip().split(",")
        data = np.loadtxt(fh, delimiter=",", ndmin=2)
    meta_path = path.with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    return Record(name=path.stem, columns={n: data[:, i] for i, n in enumerate(names)}, meta=meta)
