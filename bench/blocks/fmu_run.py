"""Run one FMU standalone on the bench's master and write its outputs as CSV (``bench fmu run``).

The CSV follows the Modelica Reference FMUs' ``<Model>_out.csv``: a header ``time,<output>,...``
with every scalar output variable in model-description order (FMI 3 aliases left out: they are
other names of a listed output), whatever its type; Booleans as
``true``/``false``, Strings as text, Binary as lowercase hex, Float32 in its shortest float32
form, other numbers in their shortest round-trip form (integral values without ``.0``).  Time is
``k * h`` on the master's integer clock.  The run ends at the stop time or where the FMU asks to
terminate (the row at that time is written when the FMU's outputs there are valid).  A NaN/Inf
numeric output stops the run with an error (exit 2); the rows up to it are written.
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys

from bench.cosim.master import Master, Observer
from bench.errors import ConfigError


def format_value(value, var_type: str) -> str:
    """One CSV cell for ``value`` of FMI type ``var_type``."""
    if var_type == "Boolean":
        return "true" if value else "false"
    if var_type == "Binary":
        return bytes(value).hex()
    if var_type == "String":
        return str(value)
    if isinstance(value, int):
        return str(value)
    if var_type == "Float32":
        import numpy as np

        return format_float(float(str(np.float32(value))))
    return format_float(float(value))


def format_float(x: float) -> str:
    """Shortest round-trip decimal; ``1`` rather than ``1.0``."""
    if math.isfinite(x) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


class _CSVRows(Observer):
    """Reads every output in its native type at every tick."""

    def __init__(self, block, names, types):
        self.block, self.names, self.types = block, names, types
        self.rows: list[list[str]] = []

    def tick(self, k, t, Y):
        values = self.block.read_native(self.names)
        self.rows.append([format_float(t)] + [format_value(v, ty) for v, ty in zip(values, self.types)])


def run_fmu(path, *, step_size: float | None = None, stop_time: float | None = None,
            start_time: float | None = None, start: dict | None = None,
            output: str | os.PathLike | None = None) -> dict:
    """Simulate the FMU at ``path`` alone and write the CSV to ``output`` (stdout when None).

    Parameters
    ----------
    step_size, stop_time, start_time : float, optional
        Communication step, stop and start time [s]; default to the FMU's default experiment
        (start 0).
    start : dict, optional
        Start values / parameters by name (strings are converted by variable type).

    Returns
    -------
    dict
        Summary: ``rows``, ``columns``, ``stop_time``, ``stopped_by`` and ``stop_reason``.
    """
    from bench.blocks.fmu import FMUBlock
    from bench.cosim.system import System

    # numeric outputs stay ports so the master's non-finite check applies; the CSV reads every
    # output in its own type
    block = FMUBlock("fmu", path, start=start)
    md = block.archive.md
    de = md.defaultExperiment
    step_size = step_size if step_size is not None else (de.stepSize if de else None)
    stop_time = stop_time if stop_time is not None else (de.stopTime if de else None)
    start_time = start_time if start_time is not None else (
        float(de.startTime) if de and de.startTime is not None else 0.0)
    if step_size is None:
        raise ConfigError(f"{path}: no --step-size given and the FMU has no default stepSize")
    if stop_time is None:
        raise ConfigError(f"{path}: no --stop-time given and the FMU has no default stopTime")
    step_size, stop_time = float(step_size), float(stop_time)
    if not step_size > 0:
        raise ConfigError(f"--step-size must be > 0, got {step_size:g}")
    # FMI 3 aliases are other names of the same output: not separate columns (as the reference CSVs)
    out_vars = [v for v in md.modelVariables if v.causality == "output" and not v.shape
                and getattr(v, "alias", None) is None]
    names = [v.name for v in out_vars]
    types = [v.type for v in out_vars]
    system = System(step_s=step_size)
    system.add(block)
    rows = _CSVRows(block, names, types)
    try:
        result = Master(system).run(stop_time, start_time=start_time, history=False,
                                    observers=[rows])
    finally:
        _write(output, ["time"] + names, rows.rows)
    return {"file": str(path), "output": str(output) if output else None, "rows": len(rows.rows),
            "columns": ["time"] + names, "stop_time": result.stop_time,
            "stopped_by": result.stopped_by, "stop_reason": result.stop_reason}


def _write(output, header, rows) -> None:
    if output is None:
        stream = io.StringIO()
        _csv(stream, header, rows)
        sys.stdout.write(stream.getvalue())
        return
    with open(output, "w", newline="") as f:
        _csv(f, header, rows)


def _csv(stream, header, rows) -> None:
    w = csv.writer(stream, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
