"""Mapping files: which fields of a foreign log are bench's vehicle signals.

Usage: ``m = load_mapping("px4")`` (a shipped file, ``bench/recording/mappings/px4.yaml``) or
``load_mapping("my_mapping.yaml")``; :func:`vehicle_topic` then builds the ``/vehicle`` topic of
an import, with the signal names of a vehicle record (``phi theta psi p q r``, ``tau_x_cmd`` ..,
``f_t_cmd``, ``m1_cmd`` .., ``acc_x`` .., ``height``, setpoints ``ref_*``, ``battery_v``).

A mapping file::

    source: px4
    clock: [vehicle_angular_velocity, sensor_combined]   # its median rate is /vehicle's (or rate_hz:)
    signals:
      phi:
        unit: rad
        from:                                 # candidates: the first whose topic and fields exist
          - {topic: vehicle_attitude, quaternion: ["q[0]", "q[1]", "q[2]", "q[3]"], angle: roll}
      f_t_cmd:
        unit: "1"
        from:
          - {topic: vehicle_thrust_setpoint, field: "xyz[2]", scale: -1.0}

A candidate reads one ``field`` (times ``scale`` plus ``offset``), or a ``quaternion`` (w, x, y, z
fields) turned into one ZYX Euler ``angle`` (roll, pitch, yaw), after a ``frame`` conversion:
``ned_frd`` (PX4, ArduPilot: the earth frame north-east-down, the body front-right-down, which is
bench's convention) or ``enu_flu`` (ROS REP 103: east-north-up, body front-left-up).

Decisions
---------
The rows are uniformly spaced (identification and diagnosis need uniform sampling) at
``rate_hz``, by default the clock topic's median rate rounded to whole Hz, over the clock topic's
span, from when every mapped signal has had its first sample.  Every signal holds the last value
its own source logged at or before each row (zero-order hold: no interpolation, no value the
source never logged).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
import orjson
from pydantic import BaseModel, ConfigDict, Field, model_validator

from bench.errors import ConfigError
from bench.recording.imports.builder import SourceTopic
from bench.recording.mcapfile import VEHICLE_TOPIC
from bench.yamlio import load_yaml, validate

SHIPPED = Path(__file__).resolve().parent.parent / "mappings"


class Candidate(BaseModel):
    """One way to read a signal from the source."""

    model_config = ConfigDict(extra="forbid")
    topic: str
    instance: int = Field(0, ge=0, le=255)
    field: str | None = None
    quaternion: list[str] | None = Field(None, min_length=4, max_length=4)
    angle: Literal["roll", "pitch", "yaw"] | None = None
    frame: Literal["ned_frd", "enu_flu"] = "ned_frd"
    scale: float = Field(1.0, ge=-1e9, le=1e9)
    offset: float = Field(0.0, ge=-1e9, le=1e9)

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.field is None) == (self.quaternion is None):
            raise ValueError("give exactly one of field: NAME or quaternion: [w, x, y, z]")
        if self.quaternion is not None and self.angle is None:
            raise ValueError("a quaternion candidate needs angle: roll, pitch or yaw")
        return self

    def describe(self) -> str:
        what = self.field if self.field else f"quaternion({', '.join(self.quaternion)}) {self.angle}"
        extra = "" if self.scale == 1 and self.offset == 0 else f" x {self.scale:g} + {self.offset:g}"
        frame = f" from {self.frame}" if self.quaternion and self.frame != "ned_frd" else ""
        inst = f"[{self.instance}]" if self.instance else ""
        return f"{self.topic}{inst}:{what}{frame}{extra}"


class Signal(BaseModel):
    model_config = ConfigDict(extra="forbid")
    unit: str = ""
    description: str = ""
    from_: list[Candidate] = Field(alias="from", min_length=1)


class Mapping(BaseModel):
    """A parsed mapping file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    source: str
    description: str = ""
    clock: list[str] = Field(min_length=1)
    rate_hz: float | None = Field(None, gt=0, le=10000)
    signals: dict[str, Signal]
    name: str = ""


def load_mapping(name_or_path: str | Path) -> Mapping:
    """A shipped mapping by source name (``px4``, ``ardupilot``) or a mapping YAML file."""
    p = Path(name_or_path)
    if not p.suffix and (SHIPPED / f"{p.name}.yaml").is_file():
        p = SHIPPED / f"{p.name}.yaml"
    elif not p.is_file():
        shipped = ", ".join(sorted(f.stem for f in SHIPPED.glob("*.yaml")))
        raise ConfigError(f"{p}: no such mapping file; shipped mappings: {shipped}")
    data = load_yaml(p)
    m = validate(Mapping, data, source=str(p))
    m.name = p.stem if p.parent == SHIPPED else str(p)
    return m


def _euler(q: np.ndarray, frame: str) -> np.ndarray:
    """ZYX Euler angles ``(n, 3)`` [rad] of quaternions ``(n, 4)`` ``w, x, y, z`` (NED/FRD)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    if frame == "enu_flu":  # earth ENU -> NED (swap x, y; flip z); body FLU -> FRD (flip y, z)
        T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        F = np.diag([1.0, -1.0, -1.0])
        R = T @ R @ F
    phi = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    theta = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    psi = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return np.stack([phi, theta, psi], axis=1)


def _read(builder, cand: Candidate) -> tuple[np.ndarray, np.ndarray] | None:
    """``(t_ns, values)`` of one candidate, or ``None`` when the log does not have it."""
    st = builder.find(cand.topic, cand.instance)
    if st is None or not len(st.t_ns):
        return None
    if cand.field is not None:
        v = st.column(cand.field)
        if v is None:
            return None
    else:
        cols = [st.column(f) for f in cand.quaternion]
        if any(c is None for c in cols):
            return None
        v = _euler(np.column_stack(cols), cand.frame)[:, ("roll", "pitch", "yaw").index(cand.angle)]
    return st.t_ns, v * cand.scale + cand.offset


def _median_rate(t_ns: np.ndarray) -> float:
    """The clock's rate [Hz], rounded to a whole number (a logger's nominal rate)."""
    return float(max(1, round(1e9 / float(np.median(np.diff(t_ns))))))


def vehicle_topic(builder, mapping: Mapping) -> tuple[SourceTopic | None, list[str]]:
    """The ``/vehicle`` topic of an import (``None`` without a clock) and the unmapped names."""
    clock = next((builder.find(c) for c in mapping.clock if builder.find(c) is not None), None)
    found: dict[str, tuple[np.ndarray, np.ndarray, Candidate]] = {}
    missing = []
    for name, sig in mapping.signals.items():
        for cand in sig.from_:
            got = _read(builder, cand)
            if got is not None and len(got[0]):
                found[name] = (*got, cand)
                break
        else:
            missing.append(name)
    if clock is None or not found or not len(clock.t_ns):
        return None, list(mapping.signals)
    start = max(int(t[0]) for t, _, _ in found.values())
    ct = clock.t_ns[clock.t_ns >= start]
    if len(ct) < 2:
        return None, list(mapping.signals)
    rate = mapping.rate_hz or _median_rate(ct)
    step = round(1e9 / rate)
    t = np.arange(int(ct[0]), int(ct[-1]) + 1, step, dtype=np.int64)
    columns, units, sources = {}, {}, {}
    for name, (ts, v, cand) in found.items():
        order = np.argsort(ts, kind="stable")
        ts, v = ts[order], v[order]
        idx = np.searchsorted(ts, t, side="right") - 1  # zero-order hold of the source
        columns[name] = v[idx]
        units[name] = mapping.signals[name].unit
        sources[name] = cand.describe()
    meta = {"mapping": mapping.name, "clock": clock.name, "rate_hz": repr(1e9 / step),
            "sources": orjson.dumps(sources).decode(), "hold": "zero-order hold of each source"}
    return (SourceTopic(VEHICLE_TOPIC, "vehicle", 0, t, columns=columns, units=units, metadata=meta),
            missing)
