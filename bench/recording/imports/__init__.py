"""``bench log import FILE -o OUT.mcap``: PX4 ULog, ArduPilot DataFlash, ROS 2 bags, bench CSV.

Usage: ``result = import_log("flight.ulg", "flight.mcap")``; ``print(result.line())``.

The format is recognised from the file's first bytes (ULog magic, DataFlash's ``A3 95`` head, a
ROS 2 bag folder or its ``metadata.yaml``, a ``.db3`` or ROS 2 ``.mcap`` file, a bench CSV folder with
``log.json``), not from its name.  The shipped mapping of the source (``mappings/px4.yaml``,
``mappings/ardupilot.yaml``) adds the ``/vehicle`` topic with bench's signal names unless
``mapping`` names another file (or ``"none"``).

A truncated or damaged file is imported up to where it became unreadable, and then a one-line
:class:`~bench.errors.DataError` says what was kept (exit 2): the output is still written.
"""

from __future__ import annotations

from pathlib import Path

from bench.errors import DataError
from bench.recording.imports.builder import ImportResult
from bench.recording.imports.mapping import load_mapping, vehicle_topic

_SHIPPED = {"ulog": "px4", "dataflash": "ardupilot"}
ULOG_MAGIC = b"ULog\x01\x12\x35"  # ULog file header (PX4 docs, "ULog File Format")


def detect(path: str | Path) -> str:
    """``ulog``, ``dataflash``, ``ros2`` or ``csv`` (a bench CSV folder); DataError otherwise."""
    p = Path(path)
    if not p.exists():
        raise DataError(f"{p}: file not found")
    if p.is_dir():
        if (p / "log.json").is_file():
            return "csv"
        if (p / "metadata.yaml").is_file():
            return "ros2"
        raise DataError(f"{p}: a folder with no log.json (a `bench log export --csv` folder) and "
                        f"no metadata.yaml (a ROS 2 bag)")
    if p.stat().st_size == 0:
        raise DataError(f"{p}: empty file (0 bytes), expected a ULog, DataFlash or ROS 2 log")
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head[:2] == b"\xa3\x95":
        return "dataflash"
    if p.name == "metadata.yaml" or head.startswith(b"SQLite format 3\x00") or \
            head.startswith(b"\x89MCAP0\r\n"):
        return "ros2"
    raise DataError(f"{p}: not a log bench imports: it starts with {head[:8].hex(' ')}; expected a "
                    f"PX4 ULog (55 4c 6f 67 ...), an ArduPilot DataFlash .bin (a3 95 ...) or a ROS 2 "
                    f"bag (folder, metadata.yaml, .db3 or .mcap)")


def import_log(path: str | Path, output: str | Path, *, mapping: str | None = None) -> ImportResult:
    """Import the log at ``path`` into the bench MCAP ``output`` (see the module docstring).

    Raises
    ------
    DataError
        Unknown or unreadable format; or, after writing ``output``, a truncated source.
    """
    kind = detect(path)
    if Path(output).resolve() == Path(path).resolve():
        raise DataError(f"{output}: import writes a new file; choose an output other than the input")
    if kind == "csv":
        from bench.recording.csvio import import_csv

        n = import_csv(path, output)
        return ImportResult(source=str(path), output=str(output), format="bench-csv", topics=0,
                            messages=n, duration_s=0.0, vehicle_signals=[], vehicle_missing=[],
                            dropouts=0, dropout_s=0.0, log_messages=0, parameters=0)
    if kind == "ulog":
        from bench.recording.imports.ulog import read_ulog as read
    elif kind == "dataflash":
        from bench.recording.imports.dataflash import read_dataflash as read
    else:
        from bench.recording.imports.ros2 import read_ros2 as read
    builder, problem = read(path)
    name = mapping or _SHIPPED.get(kind)
    vehicle, missing, mapping_name = None, [], ""
    if name and name != "none":
        m = load_mapping(name)
        vehicle, missing = vehicle_topic(builder, m)
        mapping_name = m.name
    result = builder.write(output, vehicle=vehicle, missing=missing, mapping_name=mapping_name,
                           problem=problem)
    if problem:
        raise DataError(f"{problem}; wrote {output} ({result.messages} messages, "
                        f"{result.duration_s:.3f} s)")
    return result
