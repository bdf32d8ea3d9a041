"""ArduPilot DataFlash ``.bin`` -> bench MCAP (read by pymavlink's DFReader, ArduPilot's parser).

Usage: ``builder, problem = read_dataflash("00000042.BIN")`` (then :meth:`ImportBuilder.write`).

Every message type becomes ``/ardupilot/<TYPE>`` (``/ardupilot/<TYPE>/<i>`` per instance of a
multi-instance type such as ``IMU`` or ``BARO``, whose instance column the FMTU record marks), every
column kept, with the multipliers pymavlink applies and the units the log's FMTU/UNIT/MULT records
state (channel metadata ``units``).  ``PARM`` values go to the ``parameters`` metadata record
(later changes also as log messages), ``MSG``, ``ERR``, ``EV`` and ``MODE`` to ``log_messages``
and ``/bench/log``.  Log time is ``TimeUS`` since the first stamped message (pymavlink's clock for
types without it).
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from bench.errors import DataError
from bench.recording.imports.builder import ImportBuilder

_SKIP = {"FMT", "FMTU", "UNIT", "MULT"}  # format definitions: used by the reader itself


def read_dataflash(path: str | Path) -> tuple[ImportBuilder, str]:
    """The message types of the DataFlash log at ``path``, and ``''`` or what was unreadable.

    Raises
    ------
    DataError
        Not a DataFlash log, or no message in it (one line).
    """
    from pymavlink import DFReader

    p = Path(path)
    chatter = io.StringIO()  # pymavlink prints skipped-byte notes: kept for the problem line
    try:
        with contextlib.redirect_stdout(chatter):
            reader = DFReader.DFReader_binary(str(p), zero_time_base=True)
            rows: dict[tuple[str, int], list] = {}
            cols: dict[tuple[str, int], list[str]] = {}
            units: dict[tuple[str, int], dict[str, str]] = {}
            instanced: set[str] = set()
            b = ImportBuilder("ardupilot", source=p, format="dataflash")
            t_first = None
            while True:
                m = reader.recv_msg()
                if m is None:
                    break
                typ = m.get_type()
                if typ in _SKIP:
                    continue
                fields = list(m.get_fieldnames())
                values = [getattr(m, f) for f in fields]
                t_us = int(values[fields.index("TimeUS")]) if "TimeUS" in fields else \
                    int(round(m._timestamp * 1e6))
                t_first = t_us if t_first is None else min(t_first, t_us)
                inst_field = m.fmt.instance_field
                inst = int(getattr(m, inst_field)) if inst_field else 0
                if inst_field:
                    instanced.add(typ)
                key = (typ, inst)
                if key not in rows:
                    rows[key], cols[key] = [], fields
                    fmt_units = m.fmt.units or []
                    units[key] = {f: u for f, u in zip(fields, fmt_units) if u}
                rows[key].append((t_us, values))
                _events(b, typ, m, t_us)
            offset, size = getattr(reader, "offset", 0), getattr(reader, "data_len", 0)
    except DataError:
        raise
    except Exception as exc:  # pymavlink raises anything on a damaged format record
        raise DataError(f"{p}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from None
    if not rows:
        raise DataError(f"{p}: DataFlash log with no messages (only format records, or none)")
    for (typ, inst), rs in rows.items():
        t = np.array([r[0] for r in rs], dtype=np.int64) - t_first
        columns = {}
        for j, f in enumerate(cols[(typ, inst)]):
            vals = [r[1][j] for r in rs]
            columns[f] = np.asarray(vals) if not isinstance(vals[0], (str, bytes, list)) else vals
        b.add_columns(typ, np.maximum(t, 0) * 1000, columns, instance=inst, multi=typ in instanced,
                      units=units[(typ, inst)])
    b.logs = [(max(0, (t - t_first) * 1000), lv, tx) for t, lv, tx in b.logs]
    b.logs.sort(key=lambda x: x[0])
    problem = ""
    skipped = [line for line in chatter.getvalue().splitlines() if "Skipped" in line]
    if skipped or (size and offset < size - 3):
        problem = (f"{p}: DataFlash log damaged or truncated ({len(skipped)} unreadable stretches"
                   f"{', the end cut inside a message' if size and offset < size - 3 else ''})")
    return b, problem


def _events(b: ImportBuilder, typ: str, m, t_us: int) -> None:
    """Parameters, text messages, errors, events and mode changes (times still in µs)."""
    if typ == "PARM":
        name, value = str(m.Name), float(m.Value)
        if name in b.parameters and b.parameters[name] != value:
            b.log(t_us, "info", f"parameter {name} = {value:g}")
        b.parameters.setdefault(name, value)
    elif typ == "MSG":
        b.log(t_us, "info", str(m.Message))
    elif typ == "ERR":
        b.log(t_us, "error", f"error subsystem {m.Subsys} code {m.ECode}")
    elif typ == "EV":
        b.log(t_us, "info", f"event {m.Id}")
    elif typ == "MODE":
        b.log(t_us, "info", f"mode {getattr(m, 'Mode', '?')} (reason {getattr(m, 'Rsn', '?')})")
