"""Run one FMU standalone on the bench's master and write its outputs as CSV (``bench fmu run``).

Usage::

    run_fmu("fmus/quadrotor.fmu", step_size=1e-3, stop_time=100, output="out.csv")

The CSV follows the Modelica Reference FMUs' ``<Model>_out.csv``: a header ``time,<output>,...``
with every scalar output variable in model-description order (FMI 3 aliases left out: they are
other names of a listed output), whatever its type; Booleans as ``true``/``false``, Strings as
text, Binary as lowercase hex, Float32 in its shortest float32 form, other numbers in their
shortest round-trip form with an integral value's ``.0`` dropped (``-0`` is written ``0``).
Time is ``k * h`` on the master's integer clock.  The run ends at the stop time or where the FMU
asks to terminate (the row at that time is written when the FMU's outputs there are valid).  A
NaN/Inf numeric output stops the run with an error (exit 2); the rows up to it are written.

Speed: the numeric outputs are the block's ports, read in one bulk call per tick (the C
stepper's get, or one prebuilt call per C type); each tick's row is copied into a preallocated
block of rows, and every full block is formatted at once and written, so memory stays flat
however long the run.  A block is formatted by ``csv_rows.c`` (CPython's own float repr, called
from C: no Python object per cell) when a compiler and the interpreter's headers are there, else
by ``repr`` over the whole block in one join; both give the same text (a test holds them equal).
Columns that need their own format (Boolean, Float32, String, 64-bit integers, Binary) take a
column-wise path that gives the same text for the plain columns.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys

import numpy as np

from bench.blocks.fmu import FMUBlock
from bench.blocks.fmu_build import csv_rows_library
from bench.blocks.fmu_input import InputTable, read_input_csv
from bench.cosim.block import StopSimulation
from bench.cosim.master import Master, Observer
from bench.cosim.system import System
from bench.errors import ConfigError, nearest

#: rows formatted and written at once (memory: rows x columns x 8 bytes, plus their text)
BLOCK_ROWS = 20_000

#: output types whose float64 port value is written by repr (integers up to 32 bits are exact)
_PLAIN = {"Real", "Float64", "Integer", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32",
          "UInt32"}
#: output types read from the FMU in their own type every tick (not ports, or not exact as float64)
_NATIVE = {"String", "Binary", "Int64", "UInt64"}


def format_float(x: float) -> str:
    """Shortest round-trip decimal; ``1`` rather than ``1.0``, ``0`` for ``-0.0``."""
    if x == 0:
        return "0"
    r = repr(float(x))
    return r[:-2] if r.endswith(".0") else r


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
        return format_float(float(str(np.float32(value))))
    return format_float(value)


_C_ROWS: list = []


def _c_rows():
    """``bench_csv_rows`` of ``csv_rows.c`` (same text as the Python path), or ``None``."""
    if not _C_ROWS:
        path = csv_rows_library()
        fn = None
        if path is not None:
            try:
                fn = ctypes.PyDLL(str(path)).bench_csv_rows  # PyDLL: the GIL stays held
                fn.restype = ctypes.c_long
                fn.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_char_p,
                               ctypes.c_long]
            except (OSError, AttributeError):
                fn = None
        _C_ROWS.append(fn)
    return _C_ROWS[0]


def format_rows(rows: np.ndarray, types: list[str], native: dict[int, list] | None = None) -> str:
    """CSV text of ``rows`` (one row per tick, one float64 column per entry of ``types``).

    ``native`` maps a column to its values read in their own FMI type (one per row); those
    columns' ``rows`` entries are ignored.  Every cell is what :func:`format_value` gives.  Rows
    must be finite (the master stops a run at a NaN/Inf output).
    """
    if not len(rows):
        return ""
    native = native or {}
    if not native and all(t in _PLAIN for t in types):
        fast = _c_rows()
        if fast is not None:
            rows = np.ascontiguousarray(rows, dtype=np.float64)
            n, m = rows.shape
            cap = n * (25 * m + 1)  # a repr is at most 24 characters ("-2.2250738585072014e-308")
            buf = ctypes.create_string_buffer(cap)
            size = fast(rows.ctypes.data, n, m, buf, cap)
            if size >= 0:
                return ctypes.string_at(buf, size).decode("ascii")
        # one repr per value and ONE join: an inf column marks the row ends (a finite table has
        # no other "inf"), -0.0 + 0.0 = +0.0 writes -0 as 0
        flat = np.empty((len(rows), rows.shape[1] + 1))
        np.add(rows, 0.0, out=flat[:, :-1])
        flat[:, -1] = np.inf
        text = ",".join(map(repr, flat.ravel().tolist()))
        text = text.replace(",inf,", "\n")[:-4] + "\n"
        return text.replace(".0,", ",").replace(".0\n", "\n")
    rows = rows + 0.0
    columns = []
    for j, kind in enumerate(types):
        col = rows[:, j]
        if j in native:
            cells = [format_value(v, kind) for v in native[j]]
        elif kind in _PLAIN:
            cells = [r[:-2] if r.endswith(".0") else r for r in map(repr, col.tolist())]
        elif kind == "Boolean":
            cells = np.where(col != 0, "true", "false").tolist()
        elif kind == "Float32":
            cells = [format_value(v, kind) for v in col.astype(np.float32).tolist()]
        else:
            raise ValueError(f"a {kind} column must be read natively")
        columns.append(cells)
    return "\n".join(map(",".join, zip(*columns))) + "\n"


class _CSVWriter(Observer):
    """Copies the rows to write into a preallocated block and formats full blocks at once.

    Numeric columns come from the master's buffer ``Y`` (``y_index``: a column's index in
    ``Y``); the other columns (``_NATIVE`` types, or variables that are not output ports) are
    read from the FMU in their own type on the rows written.  Rows are the ticks ``k0 + j *
    every`` and the run's last tick; the time column is ``k * h``, filled in when a block is
    written.  ``stream`` None counts the rows and writes nothing (``--json`` without ``-o``).
    """

    def __init__(self, stream, block: FMUBlock, names: list[str], types: list[str], h: float,
                 y_index: list[int | None], *, k0: int, every: int = 1, block_rows: int = BLOCK_ROWS):
        self.stream, self.block, self.types, self.h = stream, block, ["Float64", *types], h
        self.native_names = [n for n, i in zip(names, y_index) if i is None]
        self.native_columns = [1 + j for j, i in enumerate(y_index) if i is None]
        numeric = [j for j, i in enumerate(y_index) if i is not None]
        self.columns = np.array([1 + j for j in numeric], dtype=np.intp)
        self.from_y = np.array([y_index[j] for j in numeric], dtype=np.intp)
        self.n, self.k0, self.every = block_rows, k0, every
        self.ys = self.ks = None  # allocated on the first row (the width of Y is known then)
        self.table = np.zeros((block_rows, 1 + len(names)))
        self.native: list[list] = [[] for _ in self.native_names]
        self.i = self.written = 0
        self.last_k, self.last_written, self._Y = None, None, None
        if stream is not None:
            stream.write(",".join(["time", *names]) + "\n")

    # -- the master's observer (rows one tick at a time) -------------------------------------------
    def tick(self, k, t, Y) -> None:
        self.last_k, self._Y = k, Y
        if (k - self.k0) % self.every == 0:
            self._add(k, Y)

    def finish(self, result) -> None:
        if self.last_k is not None and self.last_k != self.last_written:
            self._add(self.last_k, self._Y)  # the last tick is always a row (as FMPy records)
        self.flush()

    def _add(self, k, Y) -> None:
        if self.ys is None:
            self.ys, self.ks = np.zeros((self.n, len(Y))), np.zeros(self.n, dtype=np.int64)
        self.ys[self.i] = Y
        self.ks[self.i] = k
        self.last_written = k
        for cells, value in zip(self.native, self.block.read_native(self.native_names)):
            cells.append(value)
        self.i += 1
        if self.i == self.n:
            self.flush()

    def flush(self) -> None:
        if self.i:
            self.write_rows(self.ks[:self.i], self.ys[:self.i])
            self.native = [[] for _ in self.native_names]
        self.i = 0

    # -- rows in batches (every column numeric) ----------------------------------------------------
    def write_batch(self, k_first: int, ys: np.ndarray, *, last: bool = False) -> None:
        """Rows of the consecutive ticks ``k_first, k_first + 1, ...`` (``ys``: one ``Y`` row
        each) that are on the output grid, and the final one when ``last``."""
        ks = k_first + np.arange(len(ys))
        keep = (ks - self.k0) % self.every == 0
        if last and len(ks):
            keep[-1] = True
        if not keep.all():
            ks, ys = ks[keep], ys[keep]
        if len(ks):
            self.last_written = int(ks[-1])
            self.write_rows(ks, ys)

    def write_rows(self, ks: np.ndarray, ys: np.ndarray) -> None:
        """Format and write the rows of ticks ``ks`` (at most ``block_rows``)."""
        n = len(ks)
        self.written += n
        if self.stream is None or not n:
            return
        table = self.table[:n]
        table[:, 0] = ks * self.h  # the master's t = k * h, bit for bit
        table[:, self.columns] = ys[:, self.from_y]
        self.stream.write(format_rows(table, self.types, dict(zip(self.native_columns, self.native))))


def run_fmu(path, *, step_size: float | None = None, stop_time: float | None = None,
            start_time: float | None = None, start: dict | None = None,
            output: str | os.PathLike | None = None, input_file: str | os.PathLike | None = None,
            output_variables: list[str] | None = None, output_interval: float | None = None,
            write: bool = True) -> dict:
    """Simulate the FMU at ``path`` alone and write the CSV to ``output`` (stdout when None).

    Parameters
    ----------
    step_size, stop_time, start_time : float, optional
        Communication step, stop and start time [s]; default to the FMU's default experiment
        (start 0).
    start : dict, optional
        Start values / parameters by name (strings are converted by variable type).
    input_file : path, optional
        Input signals in FMPy's CSV convention (:mod:`bench.blocks.fmu_input`).
    output_variables : list of str, optional
        Columns after ``time`` (default every scalar output); any scalar variable of the FMU.
    output_interval : float, optional
        Time between rows [s], a whole number of steps (default every step); the last tick of
        the run is always a row.
    write : bool
        False: run and count the rows but write no CSV (``--json`` without ``-o``).

    Returns
    -------
    dict
        Summary: ``rows``, ``columns``, ``stop_time``, ``stopped_by`` and ``stop_reason``.
    """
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
    if not (step_size > 0 and math.isfinite(step_size)):
        raise ConfigError(f"--step-size must be a finite number > 0, got {step_size:g}")
    every = _every(output_interval, step_size)
    variables = block.archive.variables
    if output_variables is None:
        # FMI 3 aliases are other names of a listed output: not separate columns (reference CSVs)
        columns = [v for v in md.modelVariables if v.causality == "output" and not v.shape
                   and getattr(v, "alias", None) is None]
    else:
        columns = []
        for name in output_variables:
            v = variables.get(name)
            if v is None:
                raise ConfigError(f"--output-variables: {path} has no variable {name!r}"
                                  f"{nearest(name, variables)}")
            if v.shape or v.type == "Clock":
                raise ConfigError(f"--output-variables: {name!r} is a {v.type}"
                                  f"{' array' if v.shape else ''}; columns are scalar values")
            columns.append(v)
    names, types = [v.name for v in columns], [v.type for v in columns]
    system = System(step_s=step_size).add(block)
    signals = read_input_csv(input_file, block.archive) if input_file is not None else None
    if signals is not None:
        system.add(InputTable("inputs", signals))
        for n in signals.names:
            system.connect(f"inputs.{n}", f"fmu.{n}")
    master = Master(system)  # validates, and its tick grid
    k0, n_ticks = master.tick_range(start_time, stop_time)
    ports = {p.name for p in block.outputs}
    y_index = [master.index(f"fmu.{n}") if n in ports and t not in _NATIVE else None
               for n, t in zip(names, types)]
    stream, close = (sys.stdout, False) if output is None or not write else (None, True)
    if output is not None and write:
        try:
            stream = open(output, "w", newline="", encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"-o {output}: cannot write: {exc.strerror}") from None
    try:
        writer = _CSVWriter(stream if write else None, block, names, types, step_size, y_index,
                            k0=k0, every=every)
        if writer.native_names or signals is not None:  # per-tick work in Python: the master's loop
            result = master.run(stop_time, start_time=start_time, history=False, observers=[writer])
            end = (result.stop_time, result.stopped_by, result.stop_reason)
        else:
            end = _run_alone(block, writer, start_time, k0, n_ticks, step_size)
    finally:
        if close and stream is not None:
            stream.close()
    stop, stopped_by, reason = end
    return {"file": str(path), "output": str(output) if output and write else None,
            "rows": writer.written, "columns": ["time"] + names, "stop_time": stop,
            "stopped_by": stopped_by, "stop_reason": reason}


def _every(interval: float | None, h: float) -> int:
    """The output interval [s] as a whole number of steps ``h``."""
    if interval is None:
        return 1
    ratio = interval / h
    if not (interval > 0 and math.isfinite(ratio)) or abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ConfigError(f"--output-interval: expected a whole multiple of the step {h:g} s, "
                          f"got {interval:g} s")
    return max(1, round(ratio))


def _run_alone(block: FMUBlock, writer: _CSVWriter, start_time: float, k0: int, n_ticks: int,
               h: float) -> tuple[float, str | None, str | None]:
    """The one-block system's run, as the master runs it, in batches of ticks
    (:meth:`FMUBlock.advance`: one foreign call per batch with the C stepper).

    Returns (stop time [s], who stopped the run or None, why).
    """
    y = block.y
    batch = np.empty((writer.n, len(y)))

    def tick(k, last):  # the master's output pass and non-finite check at tick k, then its row
        if block.feedthrough:
            block.output(k * h)
        error = block.nonfinite(k * h)
        if error is not None:
            raise error
        writer.write_batch(k, y[None, :], last=last)

    block.initialize(start_time)
    try:
        tick(k0, last=n_ticks == 0)
        k = 0
        while k < n_ticks:
            done, stop = block.advance(k0 + k, min(writer.n, n_ticks - k), h, batch)
            writer.write_batch(k0 + k + 1, batch[:done], last=stop is None and k + done == n_ticks)
            k += done
            if stop is not None and not isinstance(stop, StopSimulation):
                raise stop  # a NaN output or a failed FMI call, after the rows before it
            if stop is not None:
                if stop.final_outputs_valid:
                    k += 1
                    tick(k0 + k, last=True)
                elif writer.last_written != k0 + k:  # the run ends at tick k: always a row
                    writer.write_batch(k0 + k, y[None, :], last=True)  # y: tick k's outputs
                return (k0 + k) * h, block.name, stop.reason
        return (k0 + k) * h, None, None
    finally:
        block.terminate()
