"""Foxglove's own message types in bench logs: the vehicle's pose and the events.

Usage: ``payloads = frame_transforms(t_ns, phi, theta, psi, x, y, z)`` on the ``/tf`` channel
(:data:`TF_TOPIC`, schema :func:`frame_transform_schema`), ``log_message(t_ns, "step ...")`` on
``/bench/log`` (:data:`LOG_TOPIC`).  The messages are encoded by the ``foxglove-sdk`` package
(Foxglove's own library), with the schemas it publishes (protobuf), so Foxglove's 3D panel shows
the vehicle and its Log panel the events without any configuration.

Frames: ``world`` (Foxglove's z-up view) -> ``ned`` (bench's earth frame: x north, y east, z down;
a half turn about x, one static transform at the start) -> ``base_link`` (the body frame, x
forward, y right, z down, at the vehicle's position, rotated by its attitude).

Decisions
---------
Protobuf, not JSON: the sdk encodes Foxglove's schemas only as protobuf, and those are the
published definitions (``foxglove-schemas-protobuf`` holds the same; the tests decode every
transform with it).  bench's own topics stay JSON; a reader that wants signals skips these two.
Transforms are written at ≤ 50 Hz (ours): enough for a smooth 3D view, a few kB per second.
"""

from __future__ import annotations

import numpy as np
from foxglove.messages import FrameTransform, Log, LogLevel, Quaternion, Timestamp, Vector3

TF_TOPIC = "/tf"
LOG_TOPIC = "/bench/log"
TF_RATE_HZ = 50.0
PARENT, BODY, WORLD = "ned", "base_link", "world"

_LEVELS = {"debug": LogLevel.Debug, "info": LogLevel.Info, "warning": LogLevel.Warning,
           "error": LogLevel.Error, "fatal": LogLevel.Fatal}


def frame_transform_schema() -> tuple[str, str, bytes]:
    """``(name, encoding, data)`` of ``foxglove.FrameTransform`` as the sdk publishes it."""
    s = FrameTransform.get_schema()
    return s.name, s.encoding, bytes(s.data)


def log_schema() -> tuple[str, str, bytes]:
    """``(name, encoding, data)`` of ``foxglove.Log``."""
    s = Log.get_schema()
    return s.name, s.encoding, bytes(s.data)


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(sec=int(t_ns // 1_000_000_000), nsec=int(t_ns % 1_000_000_000))


def quaternions(phi, theta, psi) -> np.ndarray:
    """``(n, 4)`` quaternions ``x, y, z, w`` of ZYX Euler angles [rad] (body in the earth frame)."""
    cr, sr = np.cos(np.asarray(phi) / 2), np.sin(np.asarray(phi) / 2)
    cp, sp = np.cos(np.asarray(theta) / 2), np.sin(np.asarray(theta) / 2)
    cy, sy = np.cos(np.asarray(psi) / 2), np.sin(np.asarray(psi) / 2)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=-1)


def world_transform(t_ns: int = 0) -> bytes:
    """The static ``world -> ned`` transform (a half turn about x: z down becomes z up)."""
    return FrameTransform(timestamp=_stamp(t_ns), parent_frame_id=WORLD, child_frame_id=PARENT,
                          translation=Vector3(x=0.0, y=0.0, z=0.0),
                          rotation=Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)).encode()


def frame_transforms(t_ns, phi, theta, psi, x=None, y=None, z=None) -> list[bytes]:
    """Encoded ``ned -> base_link`` transforms, one per sample.

    Parameters
    ----------
    t_ns : array of int, shape (n,)
        Time of each sample [ns].
    phi, theta, psi : arrays, shape (n,)
        ZYX Euler angles [rad].
    x, y, z : arrays, shape (n,), optional
        Position in the NED frame [m] (the origin when not given, e.g. a rig).
    """
    n = len(t_ns)
    q = quaternions(phi, theta, psi)
    pos = np.zeros((n, 3))
    for i, v in enumerate((x, y, z)):
        if v is not None:
            pos[:, i] = v
    out = []
    for t, (qx, qy, qz, qw), (px, py, pz) in zip(np.asarray(t_ns).tolist(), q.tolist(), pos.tolist()):
        out.append(FrameTransform(timestamp=_stamp(t), parent_frame_id=PARENT, child_frame_id=BODY,
                                  translation=Vector3(x=px, y=py, z=pz),
                                  rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)).encode())
    return out


def log_message(t_ns: int, text: str, *, level: str = "info", name: str = "bench") -> bytes:
    """An encoded ``foxglove.Log`` message (``level``: debug, info, warning, error, fatal)."""
    return Log(timestamp=_stamp(t_ns), level=_LEVELS.get(level, LogLevel.Unknown), message=text,
               name=name).encode()


def event_text(event: dict) -> str:
    """One line for an event of ``/bench/events`` (kind, then its fields)."""
    rest = ", ".join(f"{k}={v}" for k, v in event.items() if k not in ("kind", "tick", "t_ns"))
    return f"{event.get('kind', '?')}" + (f": {rest}" if rest else "")


def event_level(kind: str) -> str:
    return "error" if kind in ("failsafe", "run_aborted", "fault") else (
        "warning" if kind.startswith("saturation") else "info")
