"""Input signals for ``bench fmu run --input-file`` in FMPy's CSV convention.

Usage::

    signals = read_input_csv("inputs.csv", archive)     # InputSignals: times, names, values
    table = signals.at(times)                           # one row per tick, one column per input

The file is what ``fmpy simulate --input-file`` reads: a header ``time,<input>,...`` (names may
be quoted), then one row per sample, times non-decreasing; a time given twice is a
discontinuity (the first row is the value before it, the second after).  Values are applied at
every communication point as FMPy's ``Input.apply(t, after_event=True)`` does: continuous
Real/Float inputs linearly interpolated, discrete ones (Integer, Boolean, Enumeration, or
``variability="discrete"``) held from the last sample at or before ``t``; at a discontinuity the
value after it; before the first sample the first value, after the last the last.

Decisions (ours):

- bench's master steps on a fixed grid, so an input event between two communication points
  takes effect at the next one (FMPy shortens the step to hit it);
- only input variables may be columns (FMPy also accepts tunable parameters); an unknown or
  non-input name, a non-finite or non-numeric cell, or times going back are one-line errors
  naming the file and line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.cosim.block import Block, Port
from bench.errors import ConfigError, nearest
from bench.fmi import unit_of

_CONTINUOUS = {"Real", "Float64", "Float32"}
#: more rows than this is not an input file (a recording given by mistake)
MAX_ROWS = 10_000_000


@dataclass
class InputSignals:
    """Samples of FMU inputs: ``times`` (n,), ``values`` (n, len(names)), and for each column
    whether it is interpolated (``continuous``) or held."""

    path: Path
    names: list[str]
    times: np.ndarray
    values: np.ndarray
    continuous: np.ndarray
    units: list[str]

    def at(self, t: np.ndarray) -> np.ndarray:
        """The inputs at the times ``t`` [s]: one row per time (FMPy's rules, module doc)."""
        t = np.asarray(t, dtype=float)
        ts, vs = self.times, self.values
        out = np.empty((t.size, len(self.names)))
        # index of the last sample at or before t, the rightmost of equal times (after the event);
        # a tick within 1e-9 (relative) of a sample time is at it, as FMPy's isclose
        right = np.searchsorted(ts, t + 1e-9 * np.maximum(1.0, np.abs(t)), side="right") - 1
        held = vs[np.clip(right, 0, len(ts) - 1)]
        for j in range(len(self.names)):
            if not self.continuous[j] or len(ts) < 2:
                out[:, j] = held[:, j]
                continue
            # linear between the samples around t; np.interp takes the right value at repeated
            # times only when they are the last of a run, so evaluate segments explicitly
            i0 = np.clip(right, 0, len(ts) - 2)
            t0, t1 = ts[i0], ts[i0 + 1]
            v0, v1 = vs[i0, j], vs[i0 + 1, j]
            w = np.clip(np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0), 0.0, 1.0)
            col = v0 + w * (v1 - v0)
            col = np.where(t <= ts[0], vs[0, j], col)
            col = np.where(t >= ts[-1], vs[-1, j], col)
            col = np.where(right >= 0, col, vs[0, j])
            out[:, j] = col
        return out


def read_input_csv(path, archive) -> InputSignals:
    """Read an FMPy-style input CSV for the FMU ``archive``.

    Raises
    ------
    ConfigError
        Missing file, no header or rows, a column that is not an input of the FMU, a cell that
        is not a finite number, times going back.
    """
    path = Path(path)
    try:
        f = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--input-file {path}: cannot read: {exc.strerror}") from None
    variables = archive.variables
    inputs = [v.name for v in archive.md.modelVariables if v.causality == "input"]
    with f:
        reader = csv.reader(f)
        try:
            header = [h.strip().strip('"') for h in next(reader)]
        except StopIteration:
            raise ConfigError(f"{path}: empty input file (expected a header time,<input>,...)") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}:1: not a CSV header: {exc}") from None
        if not header or header[0] != "time":
            raise ConfigError(f"{path}:1: the first column must be 'time', got {header[0][:40]!r}"
                              if header else f"{path}:1: empty header")
        names = header[1:]
        for name in names:
            v = variables.get(name)
            if v is None or v.causality != "input":
                what = (f"is a {v.causality} variable, not an input" if v is not None
                        else f"is not a variable of the FMU{nearest(name, inputs)}")
                raise ConfigError(f"{path}:1: column {name[:60]!r} {what}; inputs: "
                                  f"{', '.join(inputs) or 'none'}")
            if v.type not in _CONTINUOUS and v.type not in {"Integer", "Enumeration", "Boolean"} \
                    and not v.type.startswith(("Int", "UInt")) or v.shape:
                raise ConfigError(f"{path}:1: input {name!r} is a {v.type}"
                                  f"{' array' if v.shape else ''}; input files carry scalar numbers")
        if len(set(names)) != len(names):
            raise ConfigError(f"{path}:1: a column is given twice")
        rows = []
        try:
            for line, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != len(header):
                    raise ConfigError(f"{path}:{line}: {len(row)} cells, expected {len(header)}")
                try:
                    values = [float(c) for c in row]
                except ValueError:
                    bad = next(c for c in row if not _is_float(c))
                    raise ConfigError(f"{path}:{line}: expected a number, got {bad[:40]!r}") from None
                if not all(math.isfinite(x) for x in values):
                    raise ConfigError(f"{path}:{line}: non-finite value "
                                      f"{next(c for c, x in zip(row, values) if not math.isfinite(x))!r}")
                if rows and values[0] < rows[-1][0]:
                    raise ConfigError(f"{path}:{line}: time {row[0]} is before the previous row's "
                                      f"{rows[-1][0]:g} s (times must not go back)")
                rows.append(values)
                if len(rows) > MAX_ROWS:
                    raise ConfigError(f"{path}: more than {MAX_ROWS} rows: not an input file")
        except (csv.Error, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}:{reader.line_num}: not CSV: {exc}") from None
    if not rows:
        raise ConfigError(f"{path}: no rows after the header")
    table = np.array(rows)
    kinds = [variables[n] for n in names]
    return InputSignals(path, names, table[:, 0], table[:, 1:],
                        np.array([v.type in _CONTINUOUS and v.variability != "discrete" for v in kinds]),
                        [unit_of(v) for v in kinds])


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class InputTable(Block):
    """Plays :class:`InputSignals` into a system: output ``name`` at ``t = k * h`` is the
    input's value at ``t`` (computed for blocks of ticks ahead, so a tick costs one row copy)."""

    stateless = True
    #: ticks computed at once
    CHUNK = 10_000

    def __init__(self, name: str, signals: InputSignals):
        self.outputs = tuple(Port(n, u) for n, u in zip(signals.names, signals.units))
        super().__init__(name)
        self.signals = signals
        self.h, self.first, self.table = None, 0, np.empty((0, len(signals.names)))

    def bind(self, period_s: float) -> list[str]:
        self.h = period_s
        return super().bind(period_s)

    def output(self, t: float) -> None:
        k = round(t / self.h)
        i = k - self.first
        if not 0 <= i < len(self.table):
            self.first, i = k, 0
            self.table = self.signals.at((k + np.arange(self.CHUNK)) * self.h)
        self.y[:] = self.table[i]

    def step(self, t: float, h: float) -> None:
        pass
