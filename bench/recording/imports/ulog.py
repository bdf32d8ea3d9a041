"""PX4 ULog -> bench MCAP (read by pyulog, PX4's own parser).

Usage: ``builder, problem = read_ulog("flight.ulg")`` (then :meth:`ImportBuilder.write`).

Every logged topic and field becomes ``/px4/<topic>`` (``/px4/<topic>/<i>`` for each instance of a
multi-instance topic such as ``sensor_accel``), fields named as pyulog names them (``q[0]``,
``esc[1].esc_rpm``), nested back into arrays.  The info messages go to the ``ulog_info`` metadata
record, the parameters (initial, then each change as a log message) to ``parameters``, logged text
messages to ``log_messages`` and ``/bench/log``, dropouts to ``dropouts``.  ULog states no units:
the channels carry none, and the mapped ``/vehicle`` signals carry the mapping file's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import orjson
from pyulog import ULog

from bench.errors import DataError
from bench.recording.imports.builder import ImportBuilder

_LEVELS = {"EMERGENCY": "fatal", "ALERT": "fatal", "CRITICAL": "fatal", "ERROR": "error",
           "WARNING": "warning", "NOTICE": "info", "INFO": "info", "DEBUG": "debug"}


def read_ulog(path: str | Path) -> tuple[ImportBuilder, str]:
    """The topics of the ULog at ``path``, and ``''`` or what was unreadable (a truncated file).

    Raises
    ------
    DataError
        Not a ULog, or nothing readable in it (one line).
    """
    p = Path(path)
    try:
        ulog = ULog(str(p))
    except Exception as exc:  # pyulog raises anything from struct.error to its own ULogException
        raise DataError(f"{p}: not a readable ULog ({type(exc).__name__}: {exc})") from None
    b = ImportBuilder("px4", source=p, format="ulog")
    data = [d for d in ulog.data_list if len(d.data.get("timestamp", ()))]
    if not data:
        raise DataError(f"{p}: ULog with no logged data (header and definitions only)")
    # the header's timestamp is the time origin; a sample stamped before it (PX4 stamps 0 for
    # "never published") is kept at log time 0
    t0 = int(ulog.start_timestamp)
    counts: dict[str, int] = {}
    for d in data:
        counts[d.name] = counts.get(d.name, 0) + 1
    for d in data:
        ts = d.data["timestamp"].astype(np.int64)
        columns = {f.field_name: d.data[f.field_name] for f in d.field_data if f.field_name in d.data}
        types = {f.field_name: f.type_str for f in d.field_data}
        b.add_columns(d.name, np.maximum(ts - t0, 0) * 1000, columns, instance=d.multi_id,
                      multi=counts[d.name] > 1,
                      metadata={"ulog_types": _json(types), "timestamp_unit": "us since boot"})
    b.metadata["ulog_info"] = {**{k: v for k, v in ulog.msg_info_dict.items()},
                               "start_timestamp_us": ulog.start_timestamp, "time_origin_us": t0}
    b.parameters = dict(ulog.initial_parameters)
    for ts, name, value in ulog.changed_parameters:
        b.log(max(0, (int(ts) - t0) * 1000), "info", f"parameter {name} = {value}")
    for m in ulog.logged_messages:
        b.log(max(0, (int(m.timestamp) - t0) * 1000), _LEVELS.get(m.log_level_str(), "info"), m.message)
    for tag, msgs in getattr(ulog, "logged_messages_tagged", {}).items():
        for m in msgs:
            b.log(max(0, (int(m.timestamp) - t0) * 1000), _LEVELS.get(m.log_level_str(), "info"),
                  f"[{tag}] {m.message}")
    b.logs.sort(key=lambda x: x[0])
    for drop in ulog.dropouts:
        b.dropouts.append((max(0, int(drop.timestamp) - t0) * 1000, drop.duration / 1000.0))
    problem = ""
    cut = _cut_at(p)
    if ulog.file_corruption or cut is not None:
        last = max(int(d.data["timestamp"].max()) for d in data)
        where = f" (its last message, at byte {cut}, is cut off)" if cut is not None else ""
        problem = (f"{p}: the ULog is truncated or corrupt after t = {(last - t0) / 1e6:.3f} s"
                   f"{where}; everything before it was imported")
    return b, problem


def _cut_at(p: Path) -> int | None:
    """Offset of a last message that runs past the end of the file (a killed logger), else None.

    pyulog stops quietly at such a message; only the message framing (size, type) is walked here.
    """
    data = p.read_bytes()
    pos, end = 16, len(data)  # after the file header
    while pos + 3 <= end:
        size = int.from_bytes(data[pos:pos + 2], "little")
        if pos + 3 + size > end:
            return pos
        pos += 3 + size
    return pos if pos < end else None


def _json(obj) -> str:
    return orjson.dumps(obj).decode()
