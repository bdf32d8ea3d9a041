"""``bench fmu run``'s fast path writes the CSV the per-value path wrote.

The per-value writer is kept here as the reference: the master runs the FMU block, an observer reads
every output in its own FMI type each tick (one get call per variable) and formats each value
on its own.  The command's CSV (batches of ticks in one foreign call, rows formatted a block at a
time in C or in one join) must be the same text, cell for cell, on the bench's FMUs, FMI 2 and 3,
with and without the C stepper, including a run the FMU ends early.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from bench.blocks import fmu_run
from bench.blocks.fmu import FMUBlock
from bench.blocks.fmu_build import ensure_fmu
from bench.blocks.fmu_run import format_rows, run_fmu
from bench.cosim.master import Master, Observer
from bench.cosim.system import System

FMUS = Path(__file__).resolve().parents[2] / "fmus"
SUFFIX = {2: ".fmu", 3: ".fmi3.fmu"}


def per_value_float(x: float) -> str:
    if math.isfinite(x) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


class PerValueRows(Observer):
    """The per-value writer: every output read natively, every value formatted alone."""

    def __init__(self, block, names):
        self.block, self.names, self.rows = block, names, []

    def tick(self, k, t, Y):
        values = self.block.read_native(self.names)
        self.rows.append(",".join([per_value_float(t)] + [per_value_float(float(v)) for v in values]))


def per_value_csv(path, start, h, stop) -> str:
    block = FMUBlock("fmu", path, start=start)
    names = [v.name for v in block.archive.md.modelVariables if v.causality == "output"]
    rows = PerValueRows(block, names)
    Master(System(step_s=h).add(block)).run(stop, history=False, observers=[rows])
    return "\n".join([",".join(["time", *names]), *rows.rows]) + "\n"


CASES = [("quadrotor", {"phi0": 0.1, "q0": -0.4, "mass_kg": 1.9}, 1e-3, 2.0),
         ("lag", {"u": 0.7, "T": 0.05, "y0": -0.3}, 1e-3, 0.5),
         ("feedthrough", {"gain": 3.0, "offset": -0.25}, 1e-2, 1.0),
         ("stop_at", {"stop_time": 0.25}, 1e-2, 1.0)]


@pytest.mark.parametrize("stepper", [True, False], ids=["stepper", "ctypes"])
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name, start, h, stop", CASES, ids=[c[0] for c in CASES])
def test_fast_csv_is_the_per_value_csv(tmp_path, monkeypatch, name, start, h, stop, version, stepper):
    monkeypatch.setattr(FMUBlock, "use_stepper", stepper)
    monkeypatch.setattr(fmu_run, "BLOCK_ROWS", 7)  # many small batches: their seams are covered
    path = ensure_fmu(FMUS / f"{name}{SUFFIX[version]}")
    expected = per_value_csv(path, start, h, stop)
    out = tmp_path / "out.csv"
    summary = run_fmu(path, step_size=h, stop_time=stop, start=start, output=out)
    text = out.read_text()
    assert text == expected
    assert summary["rows"] == len(expected.splitlines()) - 1
    if name == "stop_at":
        assert summary["stopped_by"] == "fmu" and summary["stop_time"] == pytest.approx(0.25)


def test_c_and_python_formatters_write_the_same_text(monkeypatch):
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, 1.0, -3.0, 0.1, 1e15, 1e16, 123456789012345678.0, 5e-324, 2.2250738585072014e-308,
               1.7976931348623157e308, -1e-5, 1e-4, 0.5, 1 / 3, 19 * 0.1, 4.3875225, -9.81]
    table = np.concatenate([rng.standard_normal((200, 6)) * 10.0 ** rng.integers(-20, 20, (200, 6)),
                            np.array(special[:18]).reshape(3, 6),
                            np.round(rng.standard_normal((50, 6)) * 1000)])
    types = ["Float64"] * 6
    if fmu_run._c_rows() is None:  # no C compiler or no Python headers: only the Python path
        if os.environ.get("CI"):
            pytest.fail("the C row writer did not build: CI's machine has gcc and Python.h")
        pytest.skip("no C compiler or Python headers: the C row writer is not built")
    fast = format_rows(table, types)
    monkeypatch.setattr(fmu_run, "_C_ROWS", [None])
    assert format_rows(table, types) == fast
    cells = [c for line in fast.splitlines() for c in line.split(",")]
    assert [float(c) for c in cells] == [x + 0.0 for x in table.ravel().tolist()]  # round trip
    assert "-0" not in cells and "1.0" not in cells and "1" in cells and "1e+16" in cells
    # the column-wise path (a Boolean column forces it) writes the plain columns alike
    mixed = format_rows(np.column_stack([table, table[:, 0] > 0]), types + ["Boolean"])
    assert [line.rsplit(",", 1)[0] for line in mixed.splitlines()] == fast.splitlines()
