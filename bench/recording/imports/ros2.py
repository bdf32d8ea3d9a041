"""ROS 2 bags (sqlite3 ``.db3`` or MCAP storage; ROS 1 ``.bag`` too) -> bench MCAP, by rosbags.

Usage: ``builder, problem = read_ros2("flight_bag/")`` (then :meth:`ImportBuilder.write`).

Every topic keeps its ROS name under ``/ros2`` (``/imu/data`` -> ``/ros2/imu/data``) and every field
of every message, deserialised by rosbags with the message definitions the bag carries (the
standard ROS 2 Humble types when a bag has none), as nested JSON (``header.stamp.sec``,
``orientation.w``, arrays as lists).  Log time is the bag's receive time since its first message;
the message type is the channel metadata ``ros_type``.  ROS messages state no units (REP 103: SI,
frames ENU/FLU); a mapping (``--mapping``) converts them with ``frame: enu_flu``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.errors import DataError
from bench.recording.imports.builder import ImportBuilder


def _plain(obj):
    """A rosbags message as JSON-able data (dataclass fields in order, arrays as lists)."""
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _plain(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.generic,)):
        return obj.item()
    if isinstance(obj, bytes):
        return list(obj)
    return obj


def read_ros2(path: str | Path) -> tuple[ImportBuilder, str]:
    """The topics of the bag at ``path`` (folder, ``metadata.yaml``, ``.db3`` or ``.mcap``).

    Raises
    ------
    DataError
        Not a readable bag, or no message in it (one line).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    bag = p.parent if p.is_file() and (p.parent / "metadata.yaml").is_file() else p
    b = ImportBuilder("ros2", source=p, format="ros2")
    per_topic: dict[str, tuple[list, list, str]] = {}
    problem = ""
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            try:
                for conn, stamp, raw in reader.messages():
                    msg = reader.deserialize(raw, conn.msgtype)
                    ts, msgs, _ = per_topic.setdefault(conn.topic, ([], [], conn.msgtype))
                    ts.append(int(stamp))
                    msgs.append(_plain(msg))
            except Exception as exc:  # a damaged message or storage page: keep what came before
                problem = f"{p}: bag unreadable after {sum(len(v[0]) for v in per_topic.values())} " \
                          f"messages ({type(exc).__name__}: {exc}); everything before was imported"
    except DataError:
        raise
    except Exception as exc:  # rosbags raises its own errors for a missing/damaged bag
        raise DataError(f"{p}: not a readable ROS bag ({type(exc).__name__}: {exc})") from None
    if not per_topic:
        raise DataError(f"{p}: ROS bag with no messages")
    t0 = min(min(v[0]) for v in per_topic.values())
    for topic, (ts, msgs, msgtype) in per_topic.items():
        name = topic.strip("/")
        b.add_messages(f"/ros2/{name}", name, np.asarray(ts, dtype=np.int64) - t0, msgs,
                       metadata={"ros_type": msgtype, "ros_topic": topic})
    b.metadata["ros2"] = {"time_origin_ns": t0, "topics": {t: v[2] for t, v in per_topic.items()}}
    return b, problem
