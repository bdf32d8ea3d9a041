"""Load named signals from a record: a CSV file or a bench MCAP log.

Usage: ``s = load_signals("flight.mcap", ["/plant/attitude:phi"])``; ``s.values(name)`` and
``s.time_of(name)`` [s] give one signal's samples and times.

One reader for every command that takes ``--data FILE`` (identify, diagnose, log compare):

* CSV: one header row; the time column is ``time`` in seconds (``t`` accepted); a signal is a
  column name.
* MCAP: a signal is ``TOPIC:FIELD`` (e.g. ``/plant/attitude:phi``, ``/px4/vehicle_attitude:q[0]``),
  or a bare name of the ``/vehicle`` record an imported flight carries (``phi``, ``tau_x_cmd``);
  decoding is delegated to :func:`bench.recording.reader.read_fields`.

Every problem (missing file, no time column, unknown column with the nearest one, non-numeric
cell with its line, NaN) is one :class:`~bench.errors.DataError` line.

Decisions
---------
A CSV cell must be finite and within ±1e9 (time: ±1e10 s, Unix seconds included): no SI signal a
test stand or a flight log records comes near, and a corrupt cell such as ``1e308`` otherwise
overflows the fits downstream (a hang in LAPACK, or a silent delay of 0).  A record is at most
:data:`MAX_BYTES` of text.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.errors import DataError, nearest

#: largest |value| of a signal cell, and of a time cell [s] (see Decisions)
MAX_ABS = 1e9
MAX_ABS_TIME_S = 1e10
#: largest CSV record read [bytes]
MAX_BYTES = 512 * 1024 * 1024


@dataclass
class Signals:
    """Columns of a record.

    Attributes
    ----------
    source : str
        File name (for messages).
    time : ndarray, shape (n,) or None
        Common time base [s] for CSV records (MCAP signals carry their own).
    columns : dict of str -> (time, values)
        Each signal's time [s] and values, both shape (n,).
    """

    source: str
    columns: dict[str, tuple[np.ndarray, np.ndarray]]

    def __getitem__(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        try:
            return self.columns[name]
        except KeyError:
            raise DataError(f"{self.source}: no signal {name!r}{nearest(name, self.columns)}; "
                            f"available: {', '.join(self.columns)}") from None

    def values(self, name: str) -> np.ndarray:
        """The samples of signal ``name`` (DataError naming the nearest one when absent)."""
        return self[name][1]

    def time_of(self, name: str) -> np.ndarray:
        """The times [s] of signal ``name``'s samples."""
        return self[name][0]


def _short(text: str) -> str:
    return text if len(text) <= 40 else text[:37] + "..."


def read_csv(path: str | Path, *, require_time: bool = True) -> Signals:
    """Read a bench CSV (header row, ``time``/``t`` column in s, numeric cells).

    Parameters
    ----------
    require_time : bool
        Raise when there is no ``time``/``t`` column (for records where time matters).
    """
    p = Path(path)
    if not p.exists():
        raise DataError(f"{p}: file not found")
    try:
        if p.stat().st_size > MAX_BYTES:
            raise DataError(f"{p}: expected a CSV of at most {MAX_BYTES // 2**20} MiB, got "
                            f"{p.stat().st_size / 2**20:.0f} MiB")
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        raise DataError(f"{p}: expected a CSV text file, got binary data") from None
    except csv.Error as exc:  # e.g. a NUL byte or a field over the csv module's limit
        raise DataError(f"{p}: not a CSV file: {str(exc)[:120]}") from None
    except (IsADirectoryError, PermissionError) as exc:
        raise DataError(f"{p}: cannot read: {exc.strerror}") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise DataError(f"{p}: empty file, expected a header row")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise DataError(f"{p}:1: duplicate column {dup!r}")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    data = np.empty((len(body), len(header)))
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise DataError(f"{p}:{i + 2}: expected {len(header)} cells, got {len(row)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise DataError(f"{p}:{i + 2}: column {_short(header[j])!r}: expected a number, "
                                f"got {_short(cell)!r}") from None
    tcol = "time" if "time" in header else ("t" if "t" in header else None)
    limits = np.array([MAX_ABS_TIME_S if h == tcol else MAX_ABS for h in header])
    bad = ~(np.abs(data) <= limits)  # NaN and inf included
    if bad.any():
        i, j = (int(k[0]) for k in np.nonzero(bad))
        what = "a non-finite value" if not np.isfinite(data[i, j]) else "a value"
        raise DataError(f"{p}:{i + 2}: column {_short(header[j])!r}: expected a finite number "
                        f"within ±{limits[j]:g}, got {what} {_short(body[i][j])!r}")
    if tcol is None and require_time:
        raise DataError(f"{p}:1: expected a 'time' column (seconds; 't' also accepted), "
                        f"got columns {', '.join(header)}")
    t = data[:, header.index(tcol)] if tcol else np.arange(len(body), dtype=float)
    if tcol and len(t) > 1 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise DataError(f"{p}:{i + 3}: time must increase strictly, got {t[i + 1]:.9g} after "
                        f"{t[i]:.9g}")
    cols = {h: (t, data[:, j]) for j, h in enumerate(header) if h != tcol}
    return Signals(str(p), cols)


def load_signals(path: str | Path, names: list[str] | None = None, *,
                 require_time: bool = True) -> Signals:
    """Load ``names`` (all columns when ``None``) from a CSV or an MCAP file.

    ``require_time=False`` accepts a CSV table without a time column (e.g. pendulum lengths and
    periods); its rows are then numbered 0, 1, ...

    Raises
    ------
    DataError
        Missing file, unknown signal (with the nearest name), NaN values.
    """
    p = Path(path)
    if p.suffix.lower() == ".mcap":
        from bench.recording.reader import read_fields, vehicle_fields

        # a bare name (phi, tau_x_cmd) is a field of the vehicle record an import wrote (/vehicle)
        vehicle = vehicle_fields(p)
        if not names and not vehicle:
            raise DataError(f"{p}: name the signals to read from an MCAP as TOPIC:FIELD")
        wanted = list(names or vehicle)
        topical = [n if ":" in n or n not in vehicle else vehicle[n] for n in wanted]
        cols = read_fields(p, topical)
        sig = Signals(str(p), {n: cols[a] for n, a in zip(wanted, topical)})
    else:
        sig = read_csv(p, require_time=require_time)
    if names:
        sig = Signals(sig.source, {n: sig[n] for n in names})
    for n, (t, v) in sig.columns.items():
        if v.size and not np.all(np.isfinite(v)):
            i = int(np.flatnonzero(~np.isfinite(v))[0])
            raise DataError(f"{p}: signal {n!r} has a non-finite value at sample {i}")
        for what, x, limit in (("value", v, MAX_ABS), ("time", t, MAX_ABS_TIME_S)):
            if x.size and not np.all(np.abs(x) <= limit):  # e.g. a 1e308 field in an MCAP
                i = int(np.flatnonzero(~(np.abs(x) <= limit))[0])
                raise DataError(f"{p}: signal {n!r}: expected a finite {what} within "
                                f"±{limit:g}, got {x[i]:g} at sample {i}")
    return sig
